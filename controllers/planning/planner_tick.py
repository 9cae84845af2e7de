"""The fused planner tick: one numba call runs every per-tick step of `SwarmPlanner.step`.

When every stage of a planner is a built-in one (the stage list `build_stages` makes, no user stage,
no hook replaced, the accel-limited reference, the compiled kernels), `FusedTick` replaces the
Python composition of the ~20 kernel calls of one tick by one call of `planner_tick`, which calls
the same kernels of the stage files in the same order with the same arguments (no formula is
written here: this file composes, the kernels stay beside their stages). The planner's scalar state
lives in one float64 record `PlanState.rec` (state.py, slots `R_*`) that the stages' Python code and
this tick share; the constants of the stages go into a second record `params` (slots `P_*`) built
from the stage objects when the tick is built.

The arrays are reached through a table of their addresses and shapes (`table`, one row per slot
`A_*`): a numba call unboxes each array argument (~0.2 us each), and one tick reads some 70 arrays.
`FusedTick` keeps every array of the table referenced and rebuilds the table at a reset (the
obstacle selection's arrays are views of buffers sized for every obstacle: a new selection moves none).

The 10 Hz slow phases run inside the tick too (the reach pre-filter of the obstacles, the break
detector, the windowed trap detector); Python runs only at events, after the compiled tick, from the
flags `planner_tick` returns: a new obstacle selection (`EV_SELECTED`: the geometry's Python views
follow), a formation break or re-form (`EV_BREAK`: the event recorded), a virtual target engaged or
a UAV trapped (`EV_VT`: `VirtualTargets.act`, the NumPy placement and release), the paper's force
trap detector (`EV_VT_MONITOR`, no compiled form); and the re-form guard (NumPy, off by default) at
its phase.

The composed path (`SwarmPlanner.step` calling each stage) stays for every other planner and is the
reference: tests/test_planner_fused.py holds the two to 1e-12 tick by tick.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from controllers.planning import safety_filter as sf_mod
from controllers.planning import stopping_governor as gov_mod
from controllers.planning.attraction import AttractiveField, attraction
from controllers.planning.compiled_route import route_remaining, route_target
from controllers.planning.compiled_sdf import surface_distance
from controllers.planning.geometry import (
    REACH_MOVE_M,
    ObstacleGeometry,
    PairGeometry,
    moved_sq,
    pair_geometry,
    select_in_reach,
)
from controllers.planning.compiled_grid import grid_nearest_over_points
from controllers.planning.leader_follower import (
    FIT_REACH_M,
    FIT_SPAN_M,
    GoalBraking,
    GoalFit,
    LeaderFollower,
    fit,
    goal_braking,
    leader_follower_targets,
    leader_speed,
)
from controllers.planning.obstacle_repulsion import GeCuiRepulsion, KhatibRepulsion, obstacle_repulsion
from controllers.planning.position_filter import PositionFilter, position_filter
from controllers.planning.reference import (
    AccelLimitedReference,
    reference_accel,
    reference_integrate,
    reference_slew,
    uniform_slew,
)
from controllers.planning.route_follower import MIN_AHEAD_M
from controllers.planning.route_guidance import ReformGuard, RouteGuidance
from controllers.planning.rows import command, saturate_rows
from controllers.planning.safety_filter import SafetyFilter, guard, limit_obstacles, limit_pairs
from controllers.planning.single_file import PHASE as SF_PHASE
from controllers.planning.single_file import (
    SingleFile,
    break_decide,
    narrow_ahead,
    record_crumb,
    single_file_targets,
    trail_pursuit,
)
from controllers.planning.trap_detection import WindowedTrapDetector, window_step
from controllers.planning.state import (
    R_BLEND,
    R_DMIN,
    R_FIT_W,
    R_GUARD_COUNT,
    R_IN_REACH,
    R_K,
    R_LAG_MAX,
    R_LEADER_LIMIT,
    R_MIN_DIST2,
    R_N_CRUMB,
    R_NEAR,
    R_PRIMED,
    R_REFILTER,
    R_S_LEADER,
    R_TICK,
    R_VT_ANY,
    SLOW_EVERY,
    PlanState,
    measure_targets,
)
from controllers.planning.stopping_governor import StoppingGovernor, governed_speed
from controllers.planning.uav_repulsion import KhatibPairRepulsion, khatib_pair_repulsion
from controllers.planning.vertical_rates import VerticalRates, vertical_rate_limit
from controllers.planning.virtual_targets import ACTIVE_GAIN
from controllers.planning.virtual_targets import PHASE as VT_PHASE
from controllers.planning.virtual_targets import VirtualTargets, virtual_target_force

# what `planner_tick` returns: bit flags of the events Python handles after it
EV_NONE, EV_SELECTED = 0, 1  # EV_SELECTED: the reach pre-filter selected other obstacles (the Python views follow)
EV_BREAK = 2  # the break detector broke the V or re-formed it (Python records the event)
EV_VT = 4  # a virtual target is engaged or a UAV trapped: VirtualTargets.act with the detector's candidates
EV_VT_MONITOR = 8  # the virtual targets' 10 Hz monitor is due and its detector has no compiled form

# the built-in stages in the order `build_stages` lists them (the fused tick composes them in this order)
STAGE_ORDER = (LeaderFollower, GoalFit, GoalBraking, SingleFile, AttractiveField, ReformGuard, RouteGuidance,
               VirtualTargets, (KhatibRepulsion, GeCuiRepulsion), KhatibPairRepulsion, VerticalRates, StoppingGovernor,
               SafetyFilter)
HOOKS = ("targets", "force", "limit_speed", "limit_command", "limit_reference", "monitor")

# the parameter record: switches (0/1) and the stages' constants
(P_N, P_DT, P_HAS_PF, P_HAS_FIT, P_HAS_BRAKING, P_HAS_SF, P_HAS_ROUTE, P_HAS_VT, P_HAS_REP, P_HAS_GOV,
 P_HAS_SAFETY, P_OBSTACLES, P_SPF, P_CRUISE, P_TWO_A_GOAL, P_TRAIL, P_LOOKAHEAD, P_CRUMB_STEP, P_ROUTE_AHEAD,
 P_ROUTE_NEED, P_GRID_CELL, P_GRID_NX, P_GRID_NY, P_VT_TAU, P_VT_GAIN_K, P_VT_LAW_FORCE, P_VT_SATURATE, P_VT_CAP,
 P_VT_REPLACE, P_REP_REACH, P_FILTER_REACH, P_PAIR_INFLUENCE2, P_GOV_HOLD, P_GOV_PAIR_HOLD, P_GOV_A, P_GOV_TR,
 P_OBS_STOP, P_TWO_A, P_OBS_RT, P_OBS_RT2, P_OBS_REACH, P_PAIR_STOP, P_FOUR_A, P_PAIR_RT, P_PAIR_RT2,
 P_TRACK_GAIN, P_BODY_STOP, P_GUARD_ON, P_OVERRIDE, P_BRAKE_FIRST, P_LEASH, P_Z_MIN, P_Z_REACH, P_BRAKE_ACCEL,
 P_INV_DT, P_FF_ALPHA, P_HAS_PAIR, P_BREAK_CLEARANCE, P_VT_WINDOW, P_HAS_VRATES, P_CLIMB, P_DESCENT) = range(62)
PARAMS_SIZE = 62

# the array table: one row (address, shape...) per slot; the dtype of each slot is fixed by its accessor
(A_POS, A_P_REF, A_V_REF, A_A_REF, A_FORCE, A_FF, A_V_DES, A_LIM, A_SLOT_V, A_SLOT_ERROR, A_TO_TARGET,
 A_TO_GOAL_SLOT, A_NORMS, A_D_TARGET, A_D_GOAL_SLOT, A_TARGETS, A_PAIR_DIFF, A_PAIR_DIST2, A_TMP, A_PARENT_IDX,
 A_SLOT_OFFSET, A_GOAL_SLOTS, A_GOAL, A_HEADING_U, A_COLUMN_RANK, A_COLUMN_PRED, A_VT_ENGAGED, A_ACC_SP,
 A_POS_SP, A_VEL_SP, A_VT_ACTIVE, A_VT_POS, A_PF_VEL_PREV, A_PF_INNOVATION, A_PF_PARAMS, A_PF_STATE, A_LF_PARAMS,
 A_D_FIT, A_ATT_PARAMS, A_CRUMB, A_CRUMB_S, A_COLUMN, A_S_PROG, A_RT_W, A_RT_SEG, A_RT_LEN, A_RT_S, A_RT_PROG,
 A_RT_FRAC, A_RT_CARROT, A_RT_BUF, A_KIND, A_PAR, A_G_ORIGIN, A_G_START, A_G_ITEMS, A_G_STAMP, A_VT_T_RELEASE,
 A_VT_GAIN, A_VT_F_VIR, A_X_FILTERED, A_COLS, A_DIST, A_NORMAL, A_BUF_A, A_REP_PARAMS, A_PAIR_PARAMS,
 A_GOV_NO_DIST, A_GOV_NO_NORMAL, A_SF_PAIR_L, A_SF_PAIR_VMAX, A_SF_APPROACH, A_SF_CLOSING, A_SF_W, A_SF_LAG,
 A_SF_GUARD_BUF, A_SF_A_CLOSING, A_SF_NO_DIST, A_SF_NO_NORMAL, A_REF_V_OLD, A_REF_DV_LIM, A_REF_V_SLEW,
 A_REF_ACC_F, A_REACH_D, A_SF_LOOK, A_SF_BREAK_PARAMS, A_TRAP_D_HIST, A_TRAP_V_HIST, A_TRAP_V_SUM, A_TRAP_COUNT,
 A_TRAP_PARAMS, A_TRAP_MASK) = range(92)
TABLE_SIZE = 92


@intrinsic
def _pointer(typingctx, addr):
    """The int64 address addr as a void pointer (for `carray`)."""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@njit(cache=True, inline="always")
def _f1(T, i):
    return carray(_pointer(T[i, 0]), (T[i, 1],), np.float64)


@njit(cache=True, inline="always")
def _f2(T, i):
    return carray(_pointer(T[i, 0]), (T[i, 1], T[i, 2]), np.float64)


@njit(cache=True, inline="always")
def _f3(T, i):
    return carray(_pointer(T[i, 0]), (T[i, 1], T[i, 2], T[i, 3]), np.float64)


@njit(cache=True, inline="always")
def _f2_as(T, i, rows, cols):
    """Slot i's buffer as a (rows, cols) array of its first rows x cols values."""
    return carray(_pointer(T[i, 0]), (rows, cols), np.float64)


@njit(cache=True, inline="always")
def _f3_as(T, i, rows, cols):
    """Slot i's buffer as a (rows, cols, 3) array of its first values."""
    return carray(_pointer(T[i, 0]), (rows, cols, 3), np.float64)


@njit(cache=True, inline="always")
def _i1_as(T, i, size):
    """Slot i's int64 buffer's first `size` values."""
    return carray(_pointer(T[i, 0]), (size,), np.int64)


@njit(cache=True, inline="always")
def _i1(T, i):
    return carray(_pointer(T[i, 0]), (T[i, 1],), np.int64)


@njit(cache=True, inline="always")
def _b1(T, i):
    return carray(_pointer(T[i, 0]), (T[i, 1],), np.bool_)


@njit(cache=True)
def planner_tick(T, P, R, t, pos_in, vel_in):
    """One planner tick (SwarmPlanner.step without its slow monitors) on the arrays of table T, the
    parameter record P and the state record R; returns the events (EV_* bit flags) Python handles."""
    n = int(P[P_N])
    dt = P[P_DT]
    tick = int(R[R_TICK])
    p_ref = _f2(T, A_P_REF)
    has_obstacles = P[P_OBSTACLES] > 0.0
    events = EV_NONE
    v_ref, force, ff, v_des, lim = _f2(T, A_V_REF), _f2(T, A_FORCE), _f2(T, A_FF), _f2(T, A_V_DES), _f1(T, A_LIM)
    slot_v, targets, pos = _f2(T, A_SLOT_V), _f2(T, A_TARGETS), _f2(T, A_POS)
    acc_sp, pos_sp, vel_sp = _f2(T, A_ACC_SP), _f2(T, A_POS_SP), _f2(T, A_VEL_SP)
    d_target, d_goal_slot, to_goal_slot = _f1(T, A_D_TARGET), _f1(T, A_D_GOAL_SLOT), _f2(T, A_TO_GOAL_SLOT)
    pair_diff, pair_dist2 = _f3(T, A_PAIR_DIFF), _f2(T, A_PAIR_DIST2)
    # 1. the measured positions (PositionFilter.apply), into st.pos
    if P[P_HAS_PF] > 0.0:
        if R[R_PRIMED] == 0.0:
            pos[:] = pos_in
            _f2(T, A_PF_VEL_PREV)[:] = vel_in
            R[R_PRIMED] = 1.0
        else:
            position_filter(pos, _f2(T, A_PF_VEL_PREV), _f2(T, A_PF_INNOVATION), pos_in, vel_in, _f1(T, A_PF_PARAMS),
                            _f1(T, A_PF_STATE))
    else:
        pos[:] = pos_in
    # 2. targets: LeaderFollower, GoalFit, SingleFile, RouteGuidance
    leader_follower_targets(_i1(T, A_PARENT_IDX), pos, _f2(T, A_SLOT_OFFSET), acc_sp, v_ref, dt, slot_v, ff, targets)
    if P[P_HAS_FIT] > 0.0:
        R[R_FIT_W] = fit(pos, _f1(T, A_GOAL), _f2(T, A_GOAL_SLOTS), FIT_REACH_M, FIT_SPAN_M, slot_v, targets, ff)
    if P[P_HAS_SF] > 0.0:
        b = R[R_BLEND]
        s_prog = _f1(T, A_S_PROG)
        if b <= 0.0:
            if R[R_LAG_MAX] != 0.0 or s_prog[1] != -math.inf:
                s_prog[:] = -math.inf
                R[R_LAG_MAX] = 0.0
        else:
            crumb, crumb_s, m = _f2(T, A_CRUMB), _f1(T, A_CRUMB_S), int(R[R_N_CRUMB])
            rank = _f1(T, A_COLUMN_RANK)
            single_file_targets(crumb, crumb_s, m, R[R_S_LEADER], rank, P[P_TRAIL], _f1(T, A_HEADING_U),
                                _f1(T, A_GOAL), slot_v, _i1(T, A_COLUMN_PRED), v_ref, b, _f2(T, A_COLUMN), targets,
                                ff)
            R[R_LAG_MAX] = trail_pursuit(crumb, crumb_s, m, pos, rank, R[R_S_LEADER], P[P_TRAIL], P[P_LOOKAHEAD],
                                         s_prog, slot_v, b, targets)
    grid = (_f1(T, A_G_ORIGIN), P[P_GRID_CELL], int(P[P_GRID_NX]), int(P[P_GRID_NY]), _i1(T, A_G_START),
            _i1(T, A_G_ITEMS), _i1(T, A_G_STAMP))
    kind, par = _i1(T, A_KIND), _f2(T, A_PAR)
    if P[P_HAS_ROUTE] > 0.0:
        carrot = _f1(T, A_RT_CARROT)
        route_target(p_ref[0], _f2(T, A_RT_W), _f2(T, A_RT_SEG), _f1(T, A_RT_LEN), _f1(T, A_RT_S), _f1(T, A_RT_PROG),
                     P[P_ROUTE_AHEAD], P[P_ROUTE_NEED], MIN_AHEAD_M, _f1(T, A_RT_FRAC), kind, par, grid, carrot)
        for c in range(3):
            targets[0, c] = carrot[c]
    # measure_targets (PlanState), the obstacle and pair geometry
    measure_targets(pos, slot_v, targets, _f2(T, A_GOAL_SLOTS), p_ref, _f2(T, A_SLOT_ERROR), _f2(T, A_TO_TARGET),
                    to_goal_slot, _f2(T, A_NORMS))
    if has_obstacles:  # ObstacleGeometry.update: the reach pre-filter (_filter), when due
        x_filtered = _f2(T, A_X_FILTERED)
        if R[R_REFILTER] > 0.0 or tick % SLOW_EVERY == 0 or moved_sq(p_ref, x_filtered) > REACH_MOVE_M**2:
            reach_d = _f1(T, A_REACH_D)
            grid_nearest_over_points(p_ref, P[P_FILTER_REACH], kind, par, grid, reach_d)
            k = select_in_reach(reach_d, P[P_FILTER_REACH], _i1(T, A_COLS), int(R[R_K]))
            if k >= 0:
                R[R_K] = k
                events |= EV_SELECTED
            x_filtered[:] = p_ref
            R[R_REFILTER] = 0.0
    k = int(R[R_K])
    dist, normal, buf_a = _f2_as(T, A_DIST, n, k), _f3_as(T, A_NORMAL, n, k), _f2_as(T, A_BUF_A, n, k)
    has_dist = has_obstacles and k > 0
    near = False
    if has_dist:
        R[R_DMIN] = surface_distance(p_ref, kind, par, _i1_as(T, A_COLS, k), dist, normal)
        near = R[R_DMIN] < P[P_REP_REACH]
    R[R_NEAR] = 1.0 if near else 0.0
    if n > 1:
        R[R_MIN_DIST2] = pair_geometry(pos, pair_diff, pair_dist2)
    # 3. forces: attraction, virtual targets, obstacle repulsion, pair repulsion
    attraction(_f2(T, A_TO_TARGET), _f1(T, A_ATT_PARAMS), force)
    if P[P_HAS_VT] > 0.0 and R[R_VT_ANY] > 0.0:
        any_vt = virtual_target_force(t, _b1(T, A_VT_ENGAGED), _f1(T, A_VT_T_RELEASE), P[P_VT_TAU], ACTIVE_GAIN,
                                      _f1(T, A_VT_GAIN), _b1(T, A_VT_ACTIVE), p_ref, _f2(T, A_VT_POS),
                                      P[P_VT_GAIN_K], P[P_VT_LAW_FORCE] > 0.0, P[P_VT_SATURATE] > 0.0, P[P_VT_CAP],
                                      P[P_VT_REPLACE] > 0.0, _f2(T, A_VT_F_VIR), force, ff)
        R[R_VT_ANY] = 1.0 if any_vt else 0.0
    if P[P_HAS_REP] > 0.0 and near:
        obstacle_repulsion(dist, normal, _f1(T, A_REP_PARAMS), d_goal_slot, to_goal_slot, force)
    if P[P_HAS_PAIR] > 0.0 and n > 1 and R[R_MIN_DIST2] < P[P_PAIR_INFLUENCE2]:
        khatib_pair_repulsion(pair_diff, pair_dist2, _f1(T, A_PAIR_PARAMS), force)
    # 4. v_des and the speed limits: LeaderFollower, GoalBraking, VerticalRates, StoppingGovernor
    command(force, P[P_SPF], ff, P[P_CRUISE], v_des, lim)
    if n > 1:
        errors = d_target
        if R[R_FIT_W] > 0.0:
            errors = _f1(T, A_D_FIT)
            errors[:] = 0.0
        R[R_LEADER_LIMIT] = leader_speed(errors, _f1(T, A_LF_PARAMS), R[R_LEADER_LIMIT], lim)
    if P[P_HAS_BRAKING] > 0.0:
        goal_braking(d_goal_slot, P[P_TWO_A_GOAL], lim)
    if P[P_HAS_VRATES] > 0.0:
        vertical_rate_limit(v_des, P[P_CLIMB], P[P_DESCENT], lim)
    if P[P_HAS_GOV] > 0.0:
        if has_dist:
            governed_speed(v_des, v_ref, p_ref, dist, normal, pair_diff, P[P_GOV_HOLD], P[P_GOV_PAIR_HOLD], P[P_GOV_A],
                           P[P_GOV_TR], lim)
        else:
            governed_speed(v_des, v_ref, p_ref, _f2(T, A_GOV_NO_DIST), _f3(T, A_GOV_NO_NORMAL), pair_diff,
                           P[P_GOV_HOLD], P[P_GOV_PAIR_HOLD], P[P_GOV_A], P[P_GOV_TR], lim)
    saturate_rows(v_des, lim)
    # 5. limit_command: SafetyFilter
    safety = P[P_HAS_SAFETY] > 0.0
    in_reach = safety and has_dist and (near or R[R_DMIN] < P[P_OBS_REACH])
    if safety:
        R[R_IN_REACH] = 1.0 if in_reach else 0.0
        if in_reach:
            limit_obstacles(v_des, dist, normal, P[P_OBS_STOP], P[P_TWO_A], P[P_OBS_RT], P[P_OBS_RT2], buf_a)
        if n > 1:
            _pairs(T, P, v_des, pos, p_ref, pair_diff, pair_dist2)
        if P[P_GUARD_ON] > 0.0:
            if in_reach:
                g_dist, g_normal = dist, normal
            else:
                g_dist, g_normal = _f2(T, A_SF_NO_DIST), _f3(T, A_SF_NO_NORMAL)
            if guard(v_des, pos, p_ref, g_dist, g_normal, P[P_OBS_STOP], P[P_BODY_STOP], P[P_TWO_A], P[P_OBS_RT],
                     P[P_OBS_RT2], pair_diff, pair_dist2, P[P_PAIR_STOP], P[P_FOUR_A], P[P_PAIR_RT], P[P_PAIR_RT2],
                     P[P_TRACK_GAIN], _f2(T, A_SF_LAG), _f2(T, A_SF_GUARD_BUF), _f2(T, A_SF_PAIR_VMAX),
                     _f2(T, A_SF_A_CLOSING)):
                R[R_GUARD_COUNT] += 1.0
    # 6. the reference (AccelLimitedReference.advance, the slew) with limit_reference (SafetyFilter)
    v_old, dv_lim, v_slew, da = _f2(T, A_REF_V_OLD), _f1(T, A_REF_DV_LIM), _f2(T, A_REF_V_SLEW), _f2(T, A_TMP)
    if P[P_BRAKE_FIRST] > 0.0:
        reference_slew(v_ref, v_des, v_old, dv_lim, da)
    else:
        uniform_slew(v_ref, v_des, v_old, dv_lim, da)
    v_slew[:] = v_ref
    if safety:
        if P[P_OVERRIDE] > 0.0:
            if n > 1:
                _pairs(T, P, v_ref, pos, p_ref, pair_diff, pair_dist2)
            if in_reach:
                limit_obstacles(v_ref, dist, normal, P[P_OBS_STOP], P[P_TWO_A], P[P_OBS_RT], P[P_OBS_RT2],
                                buf_a)
        elif in_reach and R[R_DMIN] < P[P_OBS_STOP]:
            limit_obstacles(v_ref, dist, normal, P[P_OBS_STOP], P[P_TWO_A], P[P_OBS_RT], P[P_OBS_RT2], buf_a)
    reference_integrate(p_ref, v_ref, v_old, pos, dt, P[P_LEASH], P[P_Z_MIN], P[P_Z_REACH], P[P_BRAKE_ACCEL], True,
                        da, pos_sp, vel_sp, acc_sp)
    reference_accel(v_ref, v_slew, v_old, dv_lim, P[P_INV_DT], P[P_FF_ALPHA], _f2(T, A_REF_ACC_F), acc_sp,
                    _f2(T, A_A_REF))
    R[R_TICK] = tick + 1
    # 7. the monitors of every tick: SingleFile's breadcrumbs, RouteGuidance's distance to fly
    if P[P_HAS_SF] > 0.0:
        crumb_s = _f1(T, A_CRUMB_S)
        m = int(R[R_N_CRUMB])
        m_new = record_crumb(p_ref, _f2(T, A_CRUMB), crumb_s, m, P[P_CRUMB_STEP])
        if m_new != m:
            R[R_N_CRUMB] = m_new
            R[R_S_LEADER] = crumb_s[m_new - 1]
        if n > 1 and (tick + 1) % SLOW_EVERY == SF_PHASE:  # SingleFile.update_break
            if R[R_FIT_W] <= 0.0:
                v0, hu = v_ref[0], _f1(T, A_HEADING_U)
            else:  # near a fitted goal formation: only the way toward each goal slot (single_file.py)
                v0, hu = np.zeros(3), np.zeros(3)
            blocked = False
            if has_obstacles:
                blocked = narrow_ahead(v0, hu, slot_v, _f2(T, A_GOAL_SLOTS), _f1(T, A_SF_LOOK), P[P_BREAK_CLEARANCE],
                                       kind, par, grid)
            if break_decide(t, blocked, _b1(T, A_VT_ENGAGED), _f1(T, A_SF_BREAK_PARAMS), R):
                events |= EV_BREAK
    if P[P_HAS_ROUTE] > 0.0:
        d_target[0] = route_remaining(p_ref[0], _f2(T, A_RT_W), _f2(T, A_RT_SEG), _f1(T, A_RT_LEN), _f1(T, A_RT_S),
                                      _f1(T, A_RT_PROG)[0], _f1(T, A_RT_BUF))
    if P[P_HAS_VT] > 0.0 and (tick + 1) % SLOW_EVERY == VT_PHASE:  # VirtualTargets.monitor: the detector
        if P[P_VT_WINDOW] > 0.0:
            mask, engaged = _b1(T, A_TRAP_MASK), _b1(T, A_VT_ENGAGED)
            window_step(d_target, v_des, _f2(T, A_TRAP_D_HIST), _f3(T, A_TRAP_V_HIST), _f2(T, A_TRAP_V_SUM),
                        _i1(T, A_TRAP_COUNT), _f1(T, A_TRAP_PARAMS), R, mask)
            for i in range(n):  # VirtualTargets.act has work: a release to check or a UAV trapped
                if engaged[i] or (mask[i] and (i == 0 or R[R_BLEND] <= 0.0)):
                    events |= EV_VT
                    break
        else:
            events |= EV_VT_MONITOR
    return events


@njit(cache=True, inline="always")
def _pairs(T, P, V, pos, p_ref, pair_diff, pair_dist2):
    """SafetyFilter.limit_pairs on V."""
    limit_pairs(V, pos, p_ref, pair_diff, pair_dist2, P[P_PAIR_STOP], P[P_FOUR_A], P[P_PAIR_RT], P[P_PAIR_RT2],
                P[P_TRACK_GAIN], _f2(T, A_SF_PAIR_L), _f2(T, A_SF_PAIR_VMAX), _f2(T, A_SF_W), _f2(T, A_SF_APPROACH),
                _f2(T, A_SF_CLOSING))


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
_NO_INT = np.zeros(0, dtype=np.int64)


class FusedTick:
    """`step(t, pos, vel)`: one tick of `planner` (a SwarmPlanner that `unfusable` accepts) through
    `planner_tick`, then the slow monitors due at this tick in Python; returns st.out."""

    def __init__(self, planner) -> None:
        self.planner = planner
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
        state["table"], state["_keep"] = None, []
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
        self.after(t, planner_tick(self.table, self.params, st.rec, t, pos, vel))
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
