"""Stages beyond the paper for traps a local field cannot leave: the leader's route, the re-form guard.

`RouteGuidance` (switch `route`, improved only): before the flight, `plan_route` searches the whole
obstacle field for a route from the start to the goal (controllers/planning/route.py: Dijkstra on a
clearance grid inflated by `route_inflation`, keeping `route_prefer` where there is room, then
line-of-sight shortcuts). When the straight line already keeps `route_prefer` the stage does
nothing. When it does not, `plan_climbing_route` (route_climb.py) also weighs climbing over the
obstacles lower than `route_ceiling` (a 2.5D cost with `climb_rate` and `descent_rate`) and its
route replaces the flat one if its cheapest way climbs. Otherwise, every tick, its ``targets`` hook replaces the leader's target (the goal) by the
route point `route_lookahead` m ahead of the leader (`RouteFollower`: pure pursuit, pulled back to
the next waypoint or the route itself when the straight line to it would pass nearer a surface than
`route_inflation`); at the end of the route the target is the goal itself, so the final approach is
the untouched field. The attraction, the repulsions, the formation and the safety filter act as
before: the route only moves the leader's attractor. Its ``monitor`` hook (which must come before
the virtual targets' in the stage list) gives the trap detector the distance still to fly along the
route as the leader's target distance: the distance to a carrot that runs ahead says nothing about
progress.

`ReformGuard` (switch `reform_guard`): the single-file mode re-forms the V once the V slots and the
way ahead of them are clear; a follower still on the far side of a wall (its slot clear, behind the
wall) would then fly straight at the wall toward its slot. The guard keeps the column
(st.hold_column) while any follower's straight segment to its V slot passes nearer a surface than
min(`break_clearance`, the clearance at either end) - `GUARD_TOLERANCE_M`: a segment that only
ends near a surface (a goal slot beside a column) does not count.
"""

from __future__ import annotations

import numpy as np

from .geometry import DistanceQueries
from .route import RouteParams, plan_route
from .route_climb import plan_climbing_route
from .route_follower import RouteFollower
from .state import SLOW_EVERY, PlanState

GUARD_SAMPLES = 8  # points per follower segment (position -> V slot), ends included
GUARD_TOLERANCE_M = 0.05  # m, a segment must dip this far below its ends' clearance to count
GUARD_PHASE = 4  # the slow tick (of SLOW_EVERY) of the guard: just before the break detector's (0)


class RouteGuidance:
    def __init__(self, st: PlanState, queries: DistanceQueries) -> None:
        cfg = st.config
        params = RouteParams(cell=cfg.route_cell, inflation=cfg.route_inflation,
                             prefer=max(cfg.route_prefer, cfg.route_inflation), weight=cfg.route_weight)
        self.route = plan_route(st.obstacles, st.start, st.goal, params, compiled=st.compiled)
        if not self.route.direct:  # over obstacles lower than the ceiling, if that is cheaper (route_climb.py)
            climb = plan_climbing_route(st.obstacles, st.start, st.goal, params, cfg.route_ceiling, cfg.cruise_speed,
                                        cfg.climb_rate, cfg.descent_rate, compiled=st.compiled)
            self.route = climb if climb is not None else self.route
        self.follower = RouteFollower(self.route, st.obstacles, cfg.route_lookahead, cfg.route_inflation,
                                      queries.min_dist, queries.packed)
        self.active = self.follower.active

    def reset(self, st: PlanState) -> None:
        self.follower.reset()

    def targets(self, t: float, st: PlanState) -> None:
        """The leader's target <- the route's carrot (after the formation and single-file targets)."""
        if self.active:
            st.targets[0] = self.follower.target(st.p_ref[0])

    def monitor(self, t: float, st: PlanState) -> None:
        """The leader's target distance <- the distance still to fly along the route (trap detector)."""
        if self.active:
            st.d_target[0] = self.follower.remaining(st.p_ref[0])


class ReformGuard:
    def __init__(self, st: PlanState, queries: DistanceQueries) -> None:
        self.queries = queries
        self.clearance = st.config.break_clearance
        self.frac = np.linspace(0.0, 1.0, GUARD_SAMPLES)[None, :, None]

    def reset(self, st: PlanState) -> None:
        st.hold_column = False

    def monitor(self, t: float, st: PlanState) -> None:
        if st.tick % SLOW_EVERY != GUARD_PHASE or st.obstacles.count == 0 or st.n < 2:
            return
        a, b = st.pos[1:], st.slot_v[1:]
        seg = a[:, None, :] + self.frac * (b - a)[:, None, :]  # (n-1, S, 3)
        d = self.queries.min_dist(seg.reshape(-1, 3)).reshape(len(a), GUARD_SAMPLES)
        ends = np.minimum(d[:, 0], d[:, -1])
        need = np.minimum(self.clearance, ends) - GUARD_TOLERANCE_M
        st.hold_column = bool((d.min(axis=1) < need).any())
