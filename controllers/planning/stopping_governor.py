"""Stage: the stopping-distance speed governor of the `adapted` variant (docs/planner.md, section 10).

The paper's point mass stops wherever its field says; a vehicle needs room to brake. This stage keeps
the field's direction and limits only the speed: with u the unit direction of this tick's commanded
velocity, rho_k the surface distance of obstacle k from the reference point and n_k its outward
normal, the approach speed toward k is |v| c_k, c_k = max(-n_k . u, 0) (0 for an obstacle behind or
beside the motion). The speed is limited so that the vehicle can stop `governor_hold` from every
obstacle ahead, braking at `brake_accel` after a reaction time `reaction_time`:

    |v| c_k <= v_stop(rho_k) = sqrt(2 a (rho_k - hold) + (a t_r)^2) - a t_r    (0 once rho_k <= hold)

so |v| <= min_k v_stop(rho_k) / c_k. Nothing else of the paper's method changes: the UAV creeps
into the field's own equilibrium, where the resultant vanishes and the paper's |F_total| < 0.1
detector places the virtual target. Hook ``limit_speed`` (before the saturation of v_des); one
numba kernel (`governed_speed`), its ``.py_func`` the NumPy engine's path.
"""

from __future__ import annotations

import math

from numba import njit

from controllers.planning.state import PlanState


class StoppingGovernor:
    def __init__(self, st: PlanState) -> None:
        cfg = st.config
        self.hold, self.a, self.t_r = cfg.governor_hold, cfg.brake_accel, cfg.reaction_time
        self.kernel = governed_speed if st.compiled else governed_speed.py_func

    def reset(self, st: PlanState) -> None:
        pass

    def limit_speed(self, t: float, st: PlanState, lim) -> None:
        if st.dist is not None:
            self.kernel(st.v_des, st.dist, st.normal, self.hold, self.a, self.t_r, lim)


@njit(cache=True)
def governed_speed(v_des, dist, normal, hold, a, t_r, lim):
    """lim[i] = min(lim[i], min_k v_stop(dist[i, k]) / c_ik) (module docstring); v_des (n, 3), dist (n, k)."""
    at = a * t_r
    for i in range(v_des.shape[0]):
        vx, vy, vz = v_des[i, 0], v_des[i, 1], v_des[i, 2]
        sp = math.sqrt(vx * vx + vy * vy + vz * vz)
        if sp < 1e-9:
            continue
        for k in range(dist.shape[1]):
            c = -(normal[i, k, 0] * vx + normal[i, k, 1] * vy + normal[i, k, 2] * vz) / sp
            if c <= 1e-6:
                continue
            room = max(dist[i, k] - hold, 0.0)
            v_stop = math.sqrt(2.0 * a * room + at * at) - at
            lim[i] = min(lim[i], v_stop / c)
