"""`FusedTick`: a planner's tick as one call of the compiled `planner_tick`, and when a planner can run it.

`unfusable(planner)` says why a planner must keep the composed path (`SwarmPlanner.step` calling each
stage): a stage that is not a built-in one or is out of `build_stages` order, a replaced hook or
part, the jerk-limited reference, interpreted kernels. For every other planner `FusedTick` builds,
from the stage objects, the parameter record (`P_*`: the switches and the stages' constants) and the
table of the addresses and shapes of every array the tick reads (`A_*`, tick_slots.py), keeps those
arrays referenced and rebuilds the table at a reset (the obstacle selection's arrays are views of
buffers sized for every obstacle: a new selection moves none). Its `step` calls `planner_tick` and
then does, in Python, what the returned events ask: the geometry's Python views of a new obstacle
selection (`EV_SELECTED`), the break or re-form recorded (`EV_BREAK`), `VirtualTargets.act` with the
detector's candidates (`EV_VT`), the paper's force trap detector (`EV_VT_MONITOR`); and the re-form
guard (NumPy, off by default) at its phase.
"""

from __future__ import annotations

import numpy as np

from . import safety_filter as sf_mod
from . import stopping_governor as gov_mod
from . import tick_warm
from .attraction import AttractiveField
from .geometry import REACH_MOVE_M, ObstacleGeometry, PairGeometry
from .leader_follower import GoalBraking, GoalFit, LeaderFollower
from .obstacle_repulsion import GeCuiRepulsion, KhatibRepulsion
from .planner_tick import planner_tick
from .position_filter import PositionFilter
from .reference import AccelLimitedReference
from .route_guidance import ReformGuard, RouteGuidance
from .safety_filter import SafetyFilter
from .single_file import SingleFile
from .state import PlanState
from .stopping_governor import StoppingGovernor
from .tick_slots import *  # noqa: F403 (the records' slots and the events)
from .trap_detection import WindowedTrapDetector
from .uav_repulsion import KhatibPairRepulsion
from .vertical_rates import VerticalRates
from .virtual_targets import VirtualTargets

# the built-in stages in the order `build_stages` lists them (the fused tick composes them in this order)
STAGE_ORDER = (LeaderFollower, GoalFit, GoalBraking, SingleFile, AttractiveField, ReformGuard, RouteGuidance,
               VirtualTargets, (KhatibRepulsion, GeCuiRepulsion), KhatibPairRepulsion, VerticalRates, StoppingGovernor,
               SafetyFilter)
# the hooks a stage may define (SwarmPlanner composes them in this order)
HOOKS = ("targets", "force", "limit_speed", "limit_command", "limit_reference", "monitor")


def unfusable(planner) -> str:
    """Why `planner` must run the composed path ("" if the fused tick can run it)."""
    st = planner.st
    if not st.compiled:
        return "the kernels are interpreted (engine numpy)"
    last = -1
    for s in planner.stages:
        k = next((i for i, c in enumerate(STAGE_ORDER) if type(s) in (c if isinstance(c, tuple) else (c,))), None)
        if k is None:
            return f"stage {type(s).__name__} has no fused form (not a built-in stage with compiled kernels)"
        if k <= last:
            return f"stage {type(s).__name__} out of the built-in order"
        last = k
        if any(h in vars(s) for h in HOOKS):
            return f"a hook of stage {type(s).__name__} was replaced"
    parts = {"reference": (planner.reference, AccelLimitedReference),
             "obstacle_geometry": (planner.obstacle_geometry, ObstacleGeometry),
             "pair_geometry": (planner.pair_geometry, PairGeometry)}
    if planner.position_filter is not None:
        parts["position_filter"] = (planner.position_filter, PositionFilter)
    for name, (obj, cls) in parts.items():
        if type(obj) is not cls or vars(obj).keys() & {"apply", "update", "advance", "_moved", "_filter"}:
            return f"the {name} was replaced"
    if planner.reference.shaper is not None:
        return "the jerk-limited reference (shaping.py) is not compiled"
    if vars(st).keys() & {"measure_targets"}:
        return "PlanState.measure_targets was replaced"
    route = planner.stage(RouteGuidance)
    if route is not None and route.active and route.follower.packed is None:
        return "the route follower has no compiled distance queries"
    vt = planner.stage(VirtualTargets)
    if vt is not None and "force" in vars(vt):
        return "the virtual targets' force was replaced"
    return ""


_NO_ARRAY = np.zeros(0)


class FusedTick:
    """`step(t, pos, vel)`: one tick of `planner` (a SwarmPlanner that `unfusable` accepts) through
    `planner_tick`, then the slow monitors due at this tick in Python; returns st.out."""

    def __init__(self, planner, helper=None) -> None:
        """helper: the process compiling part of the tick (tick_warm.start), stopped after the first tick."""
        self.planner = planner
        self.helper = helper
        st: PlanState = planner.st
        self.st = st
        self.sf = planner.stage(SingleFile)
        self.guard_stage = planner.stage(ReformGuard)
        self.vt = planner.stage(VirtualTargets)
        self.geometry = planner.obstacle_geometry
        # st.pos: a fixed array the tick fills (the filtered positions, or a copy of the measured ones)
        pf = planner.position_filter
        self.pos = pf.filtered if pf is not None else np.zeros((st.n, 3))
        self.params = self._params()
        self.refresh()

    def __getstate__(self) -> dict:
        """A copy (copy.deepcopy, pickle) holds its own arrays: its table is rebuilt at its first tick."""
        state = dict(self.__dict__)
        state["table"], state["_keep"], state["helper"] = None, [], None
        return state

    def _params(self) -> np.ndarray:
        pl, st = self.planner, self.st
        cfg = st.config
        P = np.zeros(PARAMS_SIZE)
        P[P_N], P[P_DT] = st.n, st.dt
        P[P_HAS_PF] = pl.position_filter is not None
        P[P_OBSTACLES] = st.obstacles.count > 0
        P[P_SPF], P[P_CRUISE] = cfg.speed_per_force, cfg.cruise_speed
        P[P_HAS_FIT] = pl.stage(GoalFit) is not None
        braking = pl.stage(GoalBraking)
        if braking is not None:
            P[P_HAS_BRAKING], P[P_TWO_A_GOAL] = 1.0, braking.two_a
        if self.sf is not None:
            P[P_HAS_SF], P[P_TRAIL], P[P_LOOKAHEAD] = 1.0, cfg.column_trail, cfg.trail_lookahead
            P[P_CRUMB_STEP], P[P_BREAK_CLEARANCE] = cfg.crumb_step, cfg.break_clearance
        route = pl.stage(RouteGuidance)
        if route is not None and route.active:
            P[P_HAS_ROUTE] = 1.0
            P[P_ROUTE_AHEAD], P[P_ROUTE_NEED] = route.follower.lookahead, route.follower.need
        if self.geometry.field.count:
            grid = self.geometry.grid if self.geometry.grid is not None else pl.queries.packed[2]
            P[P_GRID_CELL], P[P_GRID_NX], P[P_GRID_NY] = grid[1], grid[2], grid[3]
            P[P_REP_REACH] = self.geometry.repulsion_reach
            P[P_FILTER_REACH] = self.geometry.reach_keep + REACH_MOVE_M
        vt = self.vt
        if vt is not None:
            P[P_HAS_VT], P[P_VT_TAU], P[P_VT_GAIN_K] = 1.0, vt.cfg.vt_decay_tau, vt.gain_k
            P[P_VT_LAW_FORCE], P[P_VT_SATURATE], P[P_VT_CAP], P[P_VT_REPLACE] = (vt.law_force, vt.saturate, vt.cap,
                                                                                 vt.replace)
            P[P_VT_WINDOW] = type(vt.detector) is WindowedTrapDetector and "candidates" not in vars(vt.detector)
        P[P_HAS_REP] = pl.stage(KhatibRepulsion) is not None
        pair = pl.stage(KhatibPairRepulsion)
        if pair is not None:
            P[P_HAS_PAIR], P[P_PAIR_INFLUENCE2] = 1.0, pair.influence2
        vr = pl.stage(VerticalRates)
        if vr is not None:
            P[P_HAS_VRATES], P[P_CLIMB], P[P_DESCENT] = 1.0, vr.climb, vr.descent
        gov = pl.stage(StoppingGovernor)
        if gov is not None:
            P[P_HAS_GOV], P[P_GOV_HOLD], P[P_GOV_PAIR_HOLD], P[P_GOV_A], P[P_GOV_TR] = (1.0, gov.hold, gov.pair_hold,
                                                                                       gov.a, gov.t_r)
        sf = pl.stage(SafetyFilter)
        if sf is not None:
            P[P_HAS_SAFETY] = 1.0
            P[P_OBS_STOP], P[P_TWO_A], P[P_OBS_RT], P[P_OBS_RT2] = sf.obs_stop, 2.0 * sf.a, sf.obs_rt, sf.obs_rt2
            P[P_OBS_REACH], P[P_PAIR_STOP], P[P_FOUR_A] = sf.obs_reach, sf.pair_stop, 4.0 * sf.a
            P[P_PAIR_RT], P[P_PAIR_RT2], P[P_TRACK_GAIN] = sf.pair_rt, sf.pair_rt2, sf.track_gain
            P[P_BODY_STOP], P[P_GUARD_ON], P[P_OVERRIDE] = sf.body_stop, sf.guard_on, sf.override
        ref = pl.reference
        P[P_BRAKE_FIRST] = cfg.brake_first
        P[P_LEASH] = -1.0 if ref.leash is None else ref.leash
        P[P_Z_MIN], P[P_Z_REACH], P[P_BRAKE_ACCEL] = cfg.z_min, ref.z_reach, cfg.brake_accel
        P[P_INV_DT], P[P_FF_ALPHA] = ref.inv_dt, ref.ff_alpha
        return P

    def _arrays(self) -> dict[int, np.ndarray]:
        """Every array of the table, by slot (placeholders where a stage is absent)."""
        pl, st = self.planner, self.st
        out = st.out
        n = st.n
        a = {A_POS: self.pos, A_P_REF: st.p_ref, A_V_REF: st.v_ref, A_A_REF: st.a_ref, A_FORCE: st.force,
             A_FF: st.feed_forward, A_V_DES: st.v_des, A_LIM: st.speed_limit, A_SLOT_V: st.slot_v,
             A_SLOT_ERROR: st.slot_error, A_TO_TARGET: st.to_target, A_TO_GOAL_SLOT: st.to_goal_slot,
             A_NORMS: st.norms, A_D_TARGET: st.d_target, A_D_GOAL_SLOT: st.d_goal_slot, A_TARGETS: st.targets,
             A_PAIR_DIFF: st.pair_diff, A_PAIR_DIST2: st.pair_dist2, A_TMP: st.tmp, A_PARENT_IDX: st.parent_idx,
             A_SLOT_OFFSET: st.slot_offset, A_GOAL_SLOTS: st.goal_slots, A_GOAL: st.goal, A_HEADING_U: st.heading_u,
             A_COLUMN_RANK: st.column_rank, A_COLUMN_PRED: st.column_pred, A_VT_ENGAGED: st.vt_engaged,
             A_ACC_SP: out.acc_sp, A_POS_SP: out.pos_sp, A_VEL_SP: out.vel_sp, A_VT_ACTIVE: out.vt_active,
             A_VT_POS: out.virtual_target}
        pf = pl.position_filter
        if pf is not None:
            a |= {A_PF_VEL_PREV: pf.vel_prev, A_PF_INNOVATION: pf.innovation, A_PF_PARAMS: pf.params,
                  A_PF_STATE: pf.state}
        lf = pl.stages[0]
        a |= {A_LF_PARAMS: lf.params, A_D_FIT: lf.d_fit, A_ATT_PARAMS: pl.stage(AttractiveField).params}
        if self.sf is not None:
            a |= {A_CRUMB: self.sf.crumb, A_CRUMB_S: self.sf.crumb_s, A_COLUMN: self.sf.column,
                  A_S_PROG: self.sf.s_prog, A_SF_LOOK: self.sf.look, A_SF_BREAK_PARAMS: self.sf.break_params}
        route = pl.stage(RouteGuidance)
        if route is not None and route.active:
            f = route.follower
            a |= {A_RT_W: f._w, A_RT_SEG: f._seg, A_RT_LEN: f._len, A_RT_S: f._s, A_RT_PROG: f._prog,
                  A_RT_FRAC: f._frac_flat, A_RT_CARROT: f._carrot, A_RT_BUF: f._buf}
        geo = self.geometry
        if geo.field.count:
            grid = geo.grid if geo.grid is not None else pl.queries.packed[2]
            a |= {A_KIND: geo.kind, A_PAR: geo.par, A_G_ORIGIN: grid[0], A_G_START: grid[4], A_G_ITEMS: grid[5],
                  A_G_STAMP: grid[6], A_X_FILTERED: geo.x_filtered, A_COLS: geo.kernel.cols_all,
                  A_DIST: geo.kernel.dist_all, A_NORMAL: geo.kernel.normal_all, A_BUF_A: geo.buf_a_all,
                  A_REACH_D: geo.reach_d}
        else:
            a |= {A_PAR: np.zeros((0, 8))}
        vt = self.vt
        if vt is not None:
            a |= {A_VT_T_RELEASE: vt.t_release, A_VT_GAIN: vt.gain, A_VT_F_VIR: vt.f_vir}
            d = vt.detector
            if isinstance(d, WindowedTrapDetector):
                a |= {A_TRAP_D_HIST: d.d_hist, A_TRAP_V_HIST: d.v_hist, A_TRAP_V_SUM: d.v_sum, A_TRAP_COUNT: d.count,
                      A_TRAP_PARAMS: d.params, A_TRAP_MASK: d.mask}
        rep = pl.stage(KhatibRepulsion)
        if rep is not None:
            a[A_REP_PARAMS] = rep.params
        pair = pl.stage(KhatibPairRepulsion)
        if pair is not None:
            a[A_PAIR_PARAMS] = pair.params
        a |= {A_GOV_NO_DIST: gov_mod._NO_DIST, A_GOV_NO_NORMAL: gov_mod._NO_NORMAL,
              A_SF_NO_DIST: sf_mod._NO_DIST, A_SF_NO_NORMAL: sf_mod._NO_NORMAL}
        sf = pl.stage(SafetyFilter)
        if sf is not None:
            a |= {A_SF_PAIR_L: sf.pair_l, A_SF_PAIR_VMAX: sf.pair_vmax, A_SF_APPROACH: sf.approach,
                  A_SF_CLOSING: sf.closing, A_SF_W: sf.w, A_SF_LAG: sf.lag, A_SF_GUARD_BUF: sf.guard_buf,
                  A_SF_A_CLOSING: sf.a_closing if sf.a_closing is not None else st.a_ref}
        ref = pl.reference
        a |= {A_REF_V_OLD: ref.v_old, A_REF_DV_LIM: ref.dv_lim, A_REF_V_SLEW: ref.v_slew, A_REF_ACC_F: ref.acc_f}
        return a

    def refresh(self) -> None:
        """The table of addresses and shapes, from the arrays as the stages hold them now; the arrays
        kept referenced (a slot without an array: an empty placeholder, never read)."""
        arrays = self._arrays()
        self._keep = []
        T = np.zeros((TABLE_SIZE, 4), dtype=np.int64)
        for i in range(TABLE_SIZE):
            arr = arrays.get(i)
            if arr is None:
                arr = _NO_ARRAY
            if not (arr.flags.c_contiguous and arr.flags.writeable and arr.dtype in _DTYPES):
                raise TypeError(f"fused planner tick: array slot {i} is not a writable C-contiguous "
                                f"float64/int64/bool array ({arr.dtype}, {arr.flags.c_contiguous})")
            self._keep.append(arr)
            T[i, 0] = arr.ctypes.data
            T[i, 1:1 + arr.ndim] = arr.shape
        self.table = T
        self.st.pos = self.pos
        self._selected()

    def _selected(self) -> None:
        """st.dist, st.normal and the geometry's views of the selected obstacles, as the composed tick keeps them."""
        st, geo = self.st, self.geometry
        k = geo.kernel.k if geo.field.count else 0
        if k != geo.kernel.dist.shape[1]:
            geo.selected(st)
        st.dist, st.normal = (geo.kernel.dist, geo.kernel.normal) if k else (None, None)

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray):
        st = self.st
        if self.table is None:  # a copy's first tick
            self.refresh()
        ev = planner_tick(self.table, self.params, st.rec, t, pos, vel)
        if self.helper is not None:  # the tick is compiled (or loaded): the helper has nothing left to do
            tick_warm.stop(self.helper)
            self.helper = None
        self.after(t, ev)
        return st.out

    @property
    def coasts(self) -> bool:
        """Whether a compiled loop may run `planner_tick` on this tick's arrays itself (after a first
        `step`, which builds the table), calling `after` with the events it returns: no Python runs
        every tick."""
        return self.guard_stage is None

    def after(self, t: float, ev: int) -> None:
        """What Python does after `planner_tick` (here, or inside the simulator's compiled loop) returned ev."""
        if ev:
            self.events(t, ev)
        if self.guard_stage is not None:  # the re-form guard (NumPy) at its phase
            self.guard_stage.monitor(t, self.st)

    def events(self, t: float, ev: int) -> None:
        """What Python does after a tick that returned the events ev (the monitors' order)."""
        st = self.st
        if ev & EV_SELECTED:
            self._selected()
        if ev & EV_BREAK:
            self.sf.break_events.append((t, "break" if self.sf.broken else "reform"))
        if ev & EV_VT:
            self.vt.act(t, st, self.vt.detector.mask.copy())
        if ev & EV_VT_MONITOR:
            self.vt.monitor(t, st)


_DTYPES = (np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_))