"""Stage: the stopping-distance speed governor of the `adapted` variant (docs/planner.md, section 10).

The paper's point mass stops wherever its field says; a vehicle needs room to brake. This stage keeps
the field's direction and limits only the speed: with u the unit direction of this tick's commanded
velocity, rho_k the surface distance of obstacle k from the reference point and n_k its outward
normal, the approach speed toward k is |v| c_k, c_k = max(-n_k . u, 0) (0 for an obstacle behind or
beside the motion). The speed is limited so that the vehicle can stop `governor_hold` from every
obstacle ahead, braking at `brake_accel` after a reaction time `reaction_time`:

    |v| c_k <= v_stop(rho_k) = sqrt(2 a (rho_k - hold) + (a t_r)^2) - a t_r    (0 once rho_k <= hold)

so |v| <= min_k v_stop(rho_k) / c_k. The same holds for every other UAV j at centre distance l_ij, e_ij = (x_j - x_i) / l_ij, on the
closing speed |v| u . e_ij - v_j . e_ij (v_j: j's reference velocity of the last tick), hold
`governor_pair_hold`, half the braking each (both brake): the
paper's inter-UAV law (eta_uav cos l, at most 10 force units) cannot hold two UAVs apart that the
obstacle field (up to its 1500 cap) pushes together. The pair term holds for the measured positions and
for the reference positions alike: a vehicle far off its reference (a follower whose cascade climbed 1.8 m
at rotor saturation, random_forest seed 10) must not let the references converge. Nothing else of the paper's method changes: the UAV creeps
into the field's own equilibrium, where the resultant vanishes and the paper's |F_total| < 0.1
detector places the virtual target. Hook ``limit_speed`` (before the saturation of v_des); one
numba kernel (`governed_speed`), its ``.py_func`` the NumPy engine's path.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .state import PlanState


class StoppingGovernor:
    def __init__(self, st: PlanState) -> None:
        cfg = st.config
        self.hold, self.a, self.t_r = cfg.governor_hold, cfg.brake_accel, cfg.reaction_time
        self.pair_hold = cfg.governor_pair_hold
        self.kernel = governed_speed if st.compiled else governed_speed.py_func

    def reset(self, st: PlanState) -> None:
        pass

    def limit_speed(self, t: float, st: PlanState, lim) -> None:
        dist, normal = (st.dist, st.normal) if st.dist is not None else (_NO_DIST, _NO_NORMAL)
        self.kernel(st.v_des, st.v_ref, st.p_ref, dist, normal, st.pair_diff, self.hold,
                    self.pair_hold, self.a, self.t_r, lim)


_NO_DIST, _NO_NORMAL = np.zeros((1, 0)), np.zeros((1, 0, 3))


@njit(cache=True)
def _pair_limit(vx, vy, vz, sp, dx, dy, dz, v_ref_j, pair_hold, a, at):
    """The speed limit toward one other UAV at d = x_i - x_j (module docstring; inf if not closing)."""
    l = max(math.sqrt(dx * dx + dy * dy + dz * dz), 1e-9)
    ex, ey, ez = -dx / l, -dy / l, -dz / l  # toward j
    c = (ex * vx + ey * vy + ez * vz) / sp
    if c <= 1e-6:
        return math.inf
    room = max(l - pair_hold, 0.0)
    v_stop = math.sqrt(a * room + at * at) - at  # each brakes half of the closing: 2 (a / 2) room
    away = v_ref_j[0] * ex + v_ref_j[1] * ey + v_ref_j[2] * ez  # j's own speed away from i
    return max(v_stop + away, 0.0) / c


@njit(cache=True)
def governed_speed(v_des, v_ref, p_ref, dist, normal, pair_diff, hold, pair_hold, a, t_r, lim):
    """lim[i] = min(lim[i], min_k v_stop(rho_ik) / c_ik, min_j (v_stop(l_ij) + v_j . e_ij) / c_ij) (module docstring);
    v_des (n, 3), dist (n, k) (k = 0: no obstacle in reach), pair_diff (n, n, 3) = x_i - x_j of the measured
    positions; the pair term holds for the measured and for the reference positions p_ref (n, 3) alike."""
    at = a * t_r
    n = v_des.shape[0]
    for i in range(n):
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
        for j in range(n):
            if j == i:
                continue
            lim[i] = min(lim[i], _pair_limit(vx, vy, vz, sp, pair_diff[i, j, 0], pair_diff[i, j, 1], pair_diff[i, j, 2],
                                             v_ref[j], pair_hold, a, at))
            lim[i] = min(lim[i], _pair_limit(vx, vy, vz, sp, p_ref[i, 0] - p_ref[j, 0], p_ref[i, 1] - p_ref[j, 1],
                                             p_ref[i, 2] - p_ref[j, 2], v_ref[j], pair_hold, a, at))
