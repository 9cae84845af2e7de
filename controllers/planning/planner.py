"""SwarmPlanner: APF stages composed into one 50 Hz planner for the whole swarm -> `Setpoints`.

The planner is a short composition of stage objects (the way `swarm_mj.controllers.flight.cascade` composes
the flight loop); each stage has its own state and ``reset(st)``, and they share one `PlanState`
(``swarm_mj.controllers.planning.state``: the per-tick arrays, allocated once). The formulas are written out
in docs/apf_math.md; every stage, its switch and every deviation from the paper in docs/planner.md.

One tick (``step``), for every UAV at once (each stage one call of its numba kernel, no Python loop
over UAVs or obstacles except the rare virtual-target placement and release):

1. ``filter``: the measured positions (`PositionFilter`, or raw);
2. ``targets``: V slots and feed-forward (`LeaderFollower`), blended to a column (`SingleFile`);
   the leader's target moved along a precomputed route (`RouteGuidance`, route_guidance.py); then the distances to the targets and goal slots; the obstacle and pair geometry;
3. ``force``: attraction (`AttractiveField`, overwrites), virtual targets (`VirtualTargets`),
   obstacle repulsion (`KhatibRepulsion` / `GeCuiRepulsion`), inter-UAV repulsion with the twist
   (`KhatibPairRepulsion` / `PaperPairRepulsion`), each adding to st.force;
4. v_des = speed_per_force F + feed-forward, saturated at the cruise speed and the ``limit_speed``
   stages (`GoalBraking`, the leader's step-size adjustment);
5. ``limit_command``: velocity limits on v_des (`SafetyFilter`);
6. the reference (`AccelLimitedReference`): slew (or the jerk-limited `JerkLimitedShaper`,
   shaping.py), ``limit_reference`` (`SafetyFilter`), integrate;
7. ``monitor``: slow checks that act from the next tick (`SingleFile` break detector, `ReformGuard`,
   the route progress of `RouteGuidance`, the trap detector of `VirtualTargets`).

Adding a stage: write a class with ``reset(st)`` and any of the hook methods ``targets(t, st)``,
``force(t, st)``, ``limit_speed(t, st, lim)``, ``limit_command(t, st, v)``,
``limit_reference(t, st, v)``, ``monitor(t, st)``; append it to the list `build_stages` returns (the
order of the list is the order within each hook); its arithmetic is a numba kernel in the same file,
called through ``st.kernel(fn)`` (compiled, or interpreted on the engine "numpy"). A different
reference (e.g. jerk-limited) replaces ``self.reference``. The planner never reads simulator state, only what ``step`` receives.

When every stage is a built-in one with compiled kernels (the default planner and most switches; not
the paper's inter-UAV law, the jerk-limited reference or the engine "numpy"), ``step`` runs the tick
as one compiled call (`swarm_mj.controllers.planning.fused_tick.FusedTick`: the same kernels in the same
order, bit for bit) and Python only for the slow monitors; a user's stage (or a replaced hook) keeps
this composition, and ``unfused_reason`` says why a planner runs composed.
"""

from __future__ import annotations

import numpy as np

from . import tick_warm
from .attraction import AttractiveField
from .fused_tick import HOOKS, FusedTick, unfusable
from .geometry import DistanceQueries, ObstacleGeometry, PairGeometry
from .leader_follower import GoalBraking, GoalFit, LeaderFollower
from .obstacle_repulsion import GeCuiRepulsion, KhatibRepulsion
from .obstacles import ObstacleField
from .planner_config import PlannerConfig
from .position_filter import PositionFilter
from .reference import AccelLimitedReference
from .rows import command, saturate_rows
from .route_guidance import ReformGuard, RouteGuidance
from .safety_filter import SafetyFilter
from .shaping import JerkLimitedShaper
from .single_file import SingleFile
from .state import FormationSpec, PlanState
from .stopping_governor import StoppingGovernor
from .trap_detection import ForceTrapDetector, WindowedTrapDetector
from .uav_repulsion import KhatibPairRepulsion, PaperPairRepulsion
from .vertical_rates import VerticalRates
from .virtual_targets import VirtualTargets
from ..protocols import Setpoints

__all__ = ["FormationSpec", "SwarmPlanner", "build_stages"]


def build_stages(st: PlanState, obstacles: ObstacleGeometry, pairs: PairGeometry,
                 queries: DistanceQueries) -> list:
    """The stages the config switches on, in hook order (see the module docstring)."""
    cfg = st.config
    stages: list = [LeaderFollower(st)]
    if st.n > 1 and GoalFit.needed(st):  # goal slots moved off the obstacles (formation.fit_goal_slots)
        stages.append(GoalFit(st))
    if cfg.goal_braking:
        stages.append(GoalBraking(st))
    if cfg.single_file and st.n > 1:
        stages.append(SingleFile(st, queries))
    stages.append(AttractiveField(st))
    if cfg.single_file and cfg.reform_guard and st.n > 1:
        stages.append(ReformGuard(st, queries))
    if cfg.improved and cfg.route:
        stages.append(RouteGuidance(st, queries))  # before VirtualTargets: its monitor feeds the detector
    if cfg.improved and cfg.virtual_targets:
        detector = ForceTrapDetector(st) if cfg.trap_detector == "force" else WindowedTrapDetector(st)
        stages.append(VirtualTargets(st, detector, queries, cfg.vt_mode))
    if st.obstacles.count:
        stages.append(GeCuiRepulsion(st, obstacles) if cfg.improved else KhatibRepulsion(st, obstacles))
    stages.append(PaperPairRepulsion(st, pairs) if cfg.uav_repulsion == "paper" else KhatibPairRepulsion(st, pairs))
    if cfg.vertical_rates:
        stages.append(VerticalRates(st))
    if cfg.governor:
        stages.append(StoppingGovernor(st))
    if cfg.safety_filter:
        stages.append(SafetyFilter(st, obstacles, pairs))
    return stages


class SwarmPlanner:
    """Leader-follower APF planner (traditional or improved; paper or engineered) producing setpoints."""

    def __init__(self, config: PlannerConfig, formation: FormationSpec, obstacles: ObstacleField,
                 dt: float, compiled: bool = True, fused: bool = True) -> None:
        """compiled: the stages' numba kernels (default), else the same kernels interpreted (their py_func);
        fused: one compiled call per tick (fused_tick.py) when every stage is built in, else (or False)
        the composition of the stages in Python (`step`)."""
        self.config = config
        self.compiled = bool(compiled)
        self.fuse = bool(fused)
        self.fused = None  # the FusedTick, when the tick runs fused (`_bind`)
        # a first run: a second process compiles part of the fused tick meanwhile (tick_warm.py)
        self._helper = tick_warm.start() if self.fuse and self.compiled else None
        self.st = st = PlanState(config, formation, obstacles, dt, compiled=self.compiled)
        self.n, self.dt, self.goal_slots = st.n, st.dt, st.goal_slots
        self.out = st.out
        self.queries = DistanceQueries(obstacles, compiled=self.compiled)
        self.obstacle_geometry = ObstacleGeometry(st, self.queries.packed)
        self.pair_geometry = PairGeometry(st)
        self._has_obstacles = obstacles.count > 0
        self._command = st.kernel(command)
        self._saturate = st.kernel(saturate_rows)
        self.position_filter = PositionFilter(st) if config.position_filter else None
        self.stages = build_stages(st, self.obstacle_geometry, self.pair_geometry, self.queries)
        shaper = None
        if config.jerk_limit:
            shaper = JerkLimitedShaper(st.n, st.dt, self._accel_limits(config, st.n), config.jerk_max,
                                       max(config.jerk_settle_tau, st.dt))
        self.reference = AccelLimitedReference(st, shaper)
        self._bind()
        self.reset(st.start_slots)  # at rest on the start slots
        self._reset_done = False

    @staticmethod
    def _accel_limits(cfg: PlannerConfig, n: int) -> np.ndarray:
        """(n,) m/s^2: accel_max for the leader, x follower_accel_ratio for the followers."""
        return np.where(np.arange(n) > 0, cfg.accel_max * cfg.follower_accel_ratio, cfg.accel_max)

    def _bind(self) -> None:
        """Per-hook lists of bound methods (only the stages that define the hook); the fused tick when every
        stage is built in (call again after changing `stages` or a stage's hook)."""
        for hook in HOOKS:
            setattr(self, f"_{hook}", [getattr(s, hook) for s in self.stages if hasattr(s, hook)])
        self.fused = None
        self.unfused_reason = unfusable(self) if self.fuse else "fused=False"
        if not self.unfused_reason:
            self.fused = FusedTick(self, self._helper)
        else:
            tick_warm.stop(self._helper)
        self._helper = None

    def stage(self, cls: type):
        """The first stage that is an instance of cls, or None."""
        return next((s for s in self.stages if isinstance(s, cls)), None)

    # diagnostics the runner and the tests read
    @property
    def vt_events(self) -> list[tuple[float, int, str]]:
        vt = self.stage(VirtualTargets)
        return vt.events if vt is not None else []

    @property
    def break_events(self) -> list[tuple[float, str]]:
        sf = self.stage(SingleFile)
        return sf.break_events if sf is not None else []

    def reset(self, pos: np.ndarray) -> None:
        """Start a flight from measured positions pos (n, 3) m, at rest."""
        st = self.st
        pos = st.check(pos, "pos")
        st.reset(pos)
        for part in (self.position_filter, self.obstacle_geometry, self.pair_geometry, self.reference,
                     *self.stages):
            if part is not None:
                part.reset(st)
        if self.fused is not None:
            self.fused.refresh()
        self._reset_done = True

    def fused_tick(self):
        """The fused tick (`fused_tick.FusedTick`) a compiled simulation loop may run itself after this
        planner's first `step` of a flight, or None (the composed path, or Python every tick; a subclass's
        or an instance's own `step` is called every tick)."""
        f = self.fused
        if type(self).step is not SwarmPlanner.step or "step" in vars(self):
            return None
        return f if f is not None and f.coasts else None

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> Setpoints:
        """One planner tick from measured states pos (n, 3) m and vel (n, 3) m/s; returns `out`."""
        st = self.st
        if pos.shape != (st.n, 3) or vel.shape != (st.n, 3):
            st.check(pos, "pos")
            st.check(vel, "vel")
        if not self._reset_done:
            self.reset(pos)
        if self.fused is not None:
            return self.fused.step(t, pos, vel)
        cfg = self.config
        st.pos = self.position_filter.apply(pos, vel) if self.position_filter is not None else pos
        for f in self._targets:
            f(t, st)
        st.measure_targets()
        if self._has_obstacles:
            self.obstacle_geometry.update(st)
        self.pair_geometry.update(st)
        for f in self._force:
            f(t, st)
        v_des, lim = st.v_des, st.speed_limit
        self._command(st.force, cfg.speed_per_force, st.feed_forward, cfg.cruise_speed, v_des, lim)
        for f in self._limit_speed:
            f(t, st, lim)
        self._saturate(v_des, lim)
        for f in self._limit_command:
            f(t, st, v_des)
        self.reference.advance(t, st, self._limit_reference)
        st.tick += 1
        for f in self._monitor:
            f(t, st)
        return st.out

