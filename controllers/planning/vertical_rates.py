"""Stage: the climb and descent rates the airframe holds, on the commanded velocity (engineered).

The route may climb over low obstacles (route_climb.py) on an altitude profile no steeper than
climb_rate / cruise up and descent_rate / cruise down, but the field's own forces (the 3D inter-UAV
repulsion, a virtual target above or below, the attraction to a slot at another height) ask for
vertical speeds of their own. This stage keeps every UAV's commanded vertical speed within
[-descent_rate, climb_rate], the rates of the airframe (models/<name>.toml [flight]; a scenario's
[planner] climb_rate / descent_rate may lower them, never raise them), by lowering that UAV's speed
limit so that the saturated command keeps its direction:

    v_z > climb:    |v| <= climb |v| / v_z        -v_z > descent:    |v| <= descent |v| / (-v_z)

A direction-preserving scaling only lowers every approach speed, so it composes with the safety filter
and the stopping governor in any order. Hook ``limit_speed``; one numba kernel (`vertical_rate_limit`).
The paper and adapted variants leave it off (the paper's point mass has no vertical rate).
"""

from __future__ import annotations

import math

from numba import njit

from .state import PlanState


class VerticalRates:
    def __init__(self, st: PlanState) -> None:
        cfg = st.config
        self.climb, self.descent = cfg.climb_rate, cfg.descent_rate
        self.kernel = st.kernel(vertical_rate_limit)

    def reset(self, st: PlanState) -> None:
        pass

    def limit_speed(self, t: float, st: PlanState, lim) -> None:
        self.kernel(st.v_des, self.climb, self.descent, lim)


@njit(cache=True)
def vertical_rate_limit(v_des, climb, descent, lim):
    """lim[i] <= the speed at which v_des[i], saturated in its own direction, climbs at `climb` or
    descends at `descent` (m/s), for every UAV whose command asks for more."""
    for i in range(v_des.shape[0]):
        vz = v_des[i, 2]
        rate = climb if vz > 0.0 else descent
        if abs(vz) > rate:
            speed = math.sqrt(v_des[i, 0] ** 2 + v_des[i, 1] ** 2 + vz * vz)
            lim[i] = min(lim[i], rate * speed / abs(vz))
