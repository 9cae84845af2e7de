"""The fused planner tick: one numba call runs every per-tick step of `SwarmPlanner.step`.

When every stage of a planner is a built-in one (the stage list `build_stages` makes, no user stage,
no hook replaced, the accel-limited reference, the compiled kernels), `FusedTick` (fused_tick.py)
replaces the Python composition of the ~20 kernel calls of one tick by one call of `planner_tick`,
which calls the same kernels of the stage files in the same order with the same arguments (no
formula is written here: this file composes, the kernels stay beside their stages). The planner's
scalar state lives in one float64 record `PlanState.rec` (state.py, slots `R_*`) that the stages'
Python code and this tick share; the constants of the stages are in a second record `P`, the arrays
in a table of their addresses and shapes `T` (the slots `P_*`, `A_*` and their accessors:
tick_slots.py).

The 10 Hz slow phases run inside the tick too (the reach pre-filter of the obstacles, the break
detector, the windowed trap detector); Python runs only at events, after the compiled tick, from the
flags `planner_tick` returns (`EV_*`): a new obstacle selection, a formation break or re-form, a
virtual target engaged or a UAV trapped, the paper's force trap detector (no compiled form).

The composed path (`SwarmPlanner.step` calling each stage) stays for every other planner and is the
reference: tests/test_planner_fused.py holds the two to 1e-12 tick by tick.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .attraction import attraction
from .compiled_grid import grid_nearest_over_points
from .compiled_route import route_remaining, route_target
from .compiled_sdf import surface_distance
from .geometry import REACH_MOVE_M, moved_sq, pair_geometry, select_in_reach
from .leader_follower import (
    FIT_REACH_M,
    FIT_SPAN_M,
    fit,
    goal_braking,
    leader_follower_targets,
    leader_speed,
)
from .obstacle_repulsion import obstacle_repulsion
from .position_filter import position_filter
from .reference import reference_accel, reference_integrate, reference_slew, uniform_slew
from .route_follower import MIN_AHEAD_M
from .rows import command, saturate_rows
from .safety_filter import guard, limit_obstacles, limit_pairs
from .single_file import PHASE as SF_PHASE
from .single_file import (
    break_decide,
    narrow_ahead,
    record_crumb,
    single_file_targets,
    trail_pursuit,
)
from .state import (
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
    measure_targets,
)
from .stopping_governor import governed_speed
from .tick_slots import *  # noqa: F403 (the records' slots, the events and the accessors)
from .trap_detection import window_step
from .uav_repulsion import khatib_pair_repulsion
from .vertical_rates import vertical_rate_limit
from .virtual_targets import ACTIVE_GAIN
from .virtual_targets import PHASE as VT_PHASE
from .virtual_targets import virtual_target_force


@njit(cache=True)
def planner_tick(T, P, R, t, pos_in, vel_in):
    """One planner tick (SwarmPlanner.step without its slow monitors) on the arrays of table T, the
    parameter record P and the state record R; returns the events (EV_* bit flags) Python handles.
    Its steps are the functions below, in SwarmPlanner.step's order (linked into one compiled body)."""
    measured(T, P, R, pos_in, vel_in)
    events = targets_and_geometry(T, P, R)
    distances(T, P, R)
    forces(T, P, R, t)
    speed_limits(T, P, R)
    limit_command(T, P, R)
    reference(T, P, R)
    return events | monitors(T, P, R, t)


# the tick's steps: each reads what it needs from T, P and R (what one step leaves for the next is in them);
# compiled on their own, they compile the kernels they call (tick_warm.py does, in a second process)


@njit(cache=True, inline="always")
def _grid(T, P):
    """The obstacles' uniform grid (compiled_grid.py) as the distance kernels take it."""
    return (f1(T, A_G_ORIGIN), P[P_GRID_CELL], int(P[P_GRID_NX]), int(P[P_GRID_NY]), i1(T, A_G_START),
            i1(T, A_G_ITEMS), i1(T, A_G_STAMP))


@njit(cache=True, inline="always")
def _selection(T, P, R):
    """(k, dist, normal, buf_a, has_dist): the selected obstacles' distance arrays as the geometry left them."""
    n, k = int(P[P_N]), int(R[R_K])
    has_dist = P[P_OBSTACLES] > 0.0 and k > 0
    return k, f2_as(T, A_DIST, n, k), f3_as(T, A_NORMAL, n, k), f2_as(T, A_BUF_A, n, k), has_dist


@njit(cache=True)
def measured(T, P, R, pos_in, vel_in):
    """1. the measured positions (PositionFilter.apply), into st.pos."""
    pos = f2(T, A_POS)
    if P[P_HAS_PF] > 0.0:
        if R[R_PRIMED] == 0.0:
            pos[:] = pos_in
            f2(T, A_PF_VEL_PREV)[:] = vel_in
            R[R_PRIMED] = 1.0
        else:
            position_filter(pos, f2(T, A_PF_VEL_PREV), f2(T, A_PF_INNOVATION), pos_in, vel_in, f1(T, A_PF_PARAMS),
                            f1(T, A_PF_STATE))
    else:
        pos[:] = pos_in


@njit(cache=True)
def targets_and_geometry(T, P, R):
    """2. targets (LeaderFollower, GoalFit, SingleFile, RouteGuidance), measure_targets and the reach
    pre-filter of the obstacles when due; returns EV_SELECTED when it selected other obstacles."""
    tick, events = int(R[R_TICK]), EV_NONE
    p_ref, v_ref, ff, slot_v = f2(T, A_P_REF), f2(T, A_V_REF), f2(T, A_FF), f2(T, A_SLOT_V)
    targets, pos = f2(T, A_TARGETS), f2(T, A_POS)
    leader_follower_targets(i1(T, A_PARENT_IDX), pos, f2(T, A_SLOT_OFFSET), f2(T, A_ACC_SP), v_ref, P[P_DT], slot_v,
                            ff, targets)
    if P[P_HAS_FIT] > 0.0:
        R[R_FIT_W] = fit(pos, f1(T, A_GOAL), f2(T, A_GOAL_SLOTS), FIT_REACH_M, FIT_SPAN_M, slot_v, targets, ff)
    if P[P_HAS_SF] > 0.0:
        b = R[R_BLEND]
        s_prog = f1(T, A_S_PROG)
        if b <= 0.0:
            if R[R_LAG_MAX] != 0.0 or s_prog[1] != -math.inf:
                s_prog[:] = -math.inf
                R[R_LAG_MAX] = 0.0
        else:
            crumb, crumb_s, m = f2(T, A_CRUMB), f1(T, A_CRUMB_S), int(R[R_N_CRUMB])
            rank = f1(T, A_COLUMN_RANK)
            single_file_targets(crumb, crumb_s, m, R[R_S_LEADER], rank, P[P_TRAIL], f1(T, A_HEADING_U),
                                f1(T, A_GOAL), slot_v, i1(T, A_COLUMN_PRED), v_ref, b, f2(T, A_COLUMN), targets,
                                ff)
            R[R_LAG_MAX] = trail_pursuit(crumb, crumb_s, m, pos, rank, R[R_S_LEADER], P[P_TRAIL], P[P_LOOKAHEAD],
                                         s_prog, slot_v, b, targets)
    grid = _grid(T, P)
    kind, par = i1(T, A_KIND), f2(T, A_PAR)
    if P[P_HAS_ROUTE] > 0.0:
        carrot = f1(T, A_RT_CARROT)
        route_target(p_ref[0], f2(T, A_RT_W), f2(T, A_RT_SEG), f1(T, A_RT_LEN), f1(T, A_RT_S), f1(T, A_RT_PROG),
                     P[P_ROUTE_AHEAD], P[P_ROUTE_NEED], MIN_AHEAD_M, f1(T, A_RT_FRAC), kind, par, grid, carrot)
        for c in range(3):
            targets[0, c] = carrot[c]
    # measure_targets (PlanState), the obstacle and pair geometry
    measure_targets(pos, slot_v, targets, f2(T, A_GOAL_SLOTS), p_ref, f2(T, A_SLOT_ERROR), f2(T, A_TO_TARGET),
                    f2(T, A_TO_GOAL_SLOT), f2(T, A_NORMS))
    if P[P_OBSTACLES] > 0.0:  # ObstacleGeometry.update: the reach pre-filter (_filter), when due
        x_filtered = f2(T, A_X_FILTERED)
        if R[R_REFILTER] > 0.0 or tick % SLOW_EVERY == 0 or moved_sq(p_ref, x_filtered) > REACH_MOVE_M**2:
            reach_d = f1(T, A_REACH_D)
            grid_nearest_over_points(p_ref, P[P_FILTER_REACH], kind, par, grid, reach_d)
            k = select_in_reach(reach_d, P[P_FILTER_REACH], i1(T, A_COLS), int(R[R_K]))
            if k >= 0:
                R[R_K] = k
                events |= EV_SELECTED
            x_filtered[:] = p_ref
            R[R_REFILTER] = 0.0
    return events


@njit(cache=True)
def distances(T, P, R):
    """The obstacle and pair geometry: the selected obstacles' distances and normals, the pairs'."""
    n, p_ref = int(P[P_N]), f2(T, A_P_REF)
    k, dist, normal, _, has_dist = _selection(T, P, R)
    near = False
    if has_dist:
        R[R_DMIN] = surface_distance(p_ref, i1(T, A_KIND), f2(T, A_PAR), i1_as(T, A_COLS, k), dist, normal)
        near = R[R_DMIN] < P[P_REP_REACH]
    R[R_NEAR] = 1.0 if near else 0.0
    if n > 1:
        R[R_MIN_DIST2] = pair_geometry(f2(T, A_POS), f3(T, A_PAIR_DIFF), f2(T, A_PAIR_DIST2))


@njit(cache=True)
def forces(T, P, R, t):
    """3. forces: attraction, virtual targets, obstacle repulsion, pair repulsion."""
    n, p_ref, force, ff = int(P[P_N]), f2(T, A_P_REF), f2(T, A_FORCE), f2(T, A_FF)
    pair_diff, pair_dist2 = f3(T, A_PAIR_DIFF), f2(T, A_PAIR_DIST2)
    _, dist, normal, _, _ = _selection(T, P, R)
    near = R[R_NEAR] > 0.0
    attraction(f2(T, A_TO_TARGET), f1(T, A_ATT_PARAMS), force)
    if P[P_HAS_VT] > 0.0 and R[R_VT_ANY] > 0.0:
        any_vt = virtual_target_force(t, b1(T, A_VT_ENGAGED), f1(T, A_VT_T_RELEASE), P[P_VT_TAU], ACTIVE_GAIN,
                                      f1(T, A_VT_GAIN), b1(T, A_VT_ACTIVE), p_ref, f2(T, A_VT_POS),
                                      P[P_VT_GAIN_K], P[P_VT_LAW_FORCE] > 0.0, P[P_VT_SATURATE] > 0.0, P[P_VT_CAP],
                                      P[P_VT_REPLACE] > 0.0, f2(T, A_VT_F_VIR), force, ff)
        R[R_VT_ANY] = 1.0 if any_vt else 0.0
    if P[P_HAS_REP] > 0.0 and near:
        obstacle_repulsion(dist, normal, f1(T, A_REP_PARAMS), f1(T, A_D_GOAL_SLOT), f2(T, A_TO_GOAL_SLOT), force)
    if P[P_HAS_PAIR] > 0.0 and n > 1 and R[R_MIN_DIST2] < P[P_PAIR_INFLUENCE2]:
        khatib_pair_repulsion(pair_diff, pair_dist2, f1(T, A_PAIR_PARAMS), force)


@njit(cache=True)
def speed_limits(T, P, R):
    """4. v_des and the speed limits: LeaderFollower, GoalBraking, VerticalRates, StoppingGovernor."""
    n, v_des, lim, v_ref, p_ref = int(P[P_N]), f2(T, A_V_DES), f1(T, A_LIM), f2(T, A_V_REF), f2(T, A_P_REF)
    pair_diff = f3(T, A_PAIR_DIFF)
    _, dist, normal, _, has_dist = _selection(T, P, R)
    command(f2(T, A_FORCE), P[P_SPF], f2(T, A_FF), P[P_CRUISE], v_des, lim)
    if n > 1:
        errors = f1(T, A_D_TARGET)
        if R[R_FIT_W] > 0.0:
            errors = f1(T, A_D_FIT)
            errors[:] = 0.0
        R[R_LEADER_LIMIT] = leader_speed(errors, f1(T, A_LF_PARAMS), R[R_LEADER_LIMIT], lim)
    if P[P_HAS_BRAKING] > 0.0:
        goal_braking(f1(T, A_D_GOAL_SLOT), P[P_TWO_A_GOAL], lim)
    if P[P_HAS_VRATES] > 0.0:
        vertical_rate_limit(v_des, P[P_CLIMB], P[P_DESCENT], lim)
    if P[P_HAS_GOV] > 0.0:
        if has_dist:
            governed_speed(v_des, v_ref, p_ref, dist, normal, pair_diff, P[P_GOV_HOLD], P[P_GOV_PAIR_HOLD], P[P_GOV_A],
                           P[P_GOV_TR], lim)
        else:
            governed_speed(v_des, v_ref, p_ref, f2(T, A_GOV_NO_DIST), f3(T, A_GOV_NO_NORMAL), pair_diff,
                           P[P_GOV_HOLD], P[P_GOV_PAIR_HOLD], P[P_GOV_A], P[P_GOV_TR], lim)
    saturate_rows(v_des, lim)


@njit(cache=True)
def limit_command(T, P, R):
    """5. limit_command: SafetyFilter on v_des (and R_IN_REACH, which the reference's limit reads)."""
    if P[P_HAS_SAFETY] <= 0.0:
        return
    n, v_des, pos, p_ref = int(P[P_N]), f2(T, A_V_DES), f2(T, A_POS), f2(T, A_P_REF)
    pair_diff, pair_dist2 = f3(T, A_PAIR_DIFF), f2(T, A_PAIR_DIST2)
    _, dist, normal, buf_a, has_dist = _selection(T, P, R)
    in_reach = has_dist and (R[R_NEAR] > 0.0 or R[R_DMIN] < P[P_OBS_REACH])
    R[R_IN_REACH] = 1.0 if in_reach else 0.0
    if in_reach:
        limit_obstacles(v_des, dist, normal, P[P_OBS_STOP], P[P_TWO_A], P[P_OBS_RT], P[P_OBS_RT2], buf_a)
    if n > 1:
        _pairs(T, P, v_des, pos, p_ref, pair_diff, pair_dist2)
    if P[P_GUARD_ON] > 0.0:
        if in_reach:
            g_dist, g_normal = dist, normal
        else:
            g_dist, g_normal = f2(T, A_SF_NO_DIST), f3(T, A_SF_NO_NORMAL)
        if guard(v_des, pos, p_ref, g_dist, g_normal, P[P_OBS_STOP], P[P_BODY_STOP], P[P_TWO_A], P[P_OBS_RT],
                 P[P_OBS_RT2], pair_diff, pair_dist2, P[P_PAIR_STOP], P[P_FOUR_A], P[P_PAIR_RT], P[P_PAIR_RT2],
                 P[P_TRACK_GAIN], f2(T, A_SF_LAG), f2(T, A_SF_GUARD_BUF), f2(T, A_SF_PAIR_VMAX),
                 f2(T, A_SF_A_CLOSING)):
            R[R_GUARD_COUNT] += 1.0


@njit(cache=True)
def reference(T, P, R):
    """6. the reference (AccelLimitedReference.advance, the slew) with limit_reference (SafetyFilter);
    the tick counted."""
    n, dt, tick, p_ref, pos = int(P[P_N]), P[P_DT], int(R[R_TICK]), f2(T, A_P_REF), f2(T, A_POS)
    v_ref, v_des, acc_sp = f2(T, A_V_REF), f2(T, A_V_DES), f2(T, A_ACC_SP)
    pair_diff, pair_dist2 = f3(T, A_PAIR_DIFF), f2(T, A_PAIR_DIST2)
    _, dist, normal, buf_a, has_dist = _selection(T, P, R)
    safety = P[P_HAS_SAFETY] > 0.0
    in_reach = safety and has_dist and R[R_IN_REACH] > 0.0
    v_old, dv_lim, v_slew, da = f2(T, A_REF_V_OLD), f1(T, A_REF_DV_LIM), f2(T, A_REF_V_SLEW), f2(T, A_TMP)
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
                        da, f2(T, A_POS_SP), f2(T, A_VEL_SP), acc_sp)
    reference_accel(v_ref, v_slew, v_old, dv_lim, P[P_INV_DT], P[P_FF_ALPHA], f2(T, A_REF_ACC_F), acc_sp,
                    f2(T, A_A_REF))
    R[R_TICK] = tick + 1


@njit(cache=True)
def monitors(T, P, R, t):
    """7. the monitors of every tick: SingleFile's breadcrumbs and break detector, RouteGuidance's distance
    to fly, the virtual targets' windowed trap detector; returns EV_BREAK, EV_VT, EV_VT_MONITOR."""
    n, tick, events = int(P[P_N]), int(R[R_TICK]) - 1, EV_NONE
    p_ref, v_ref, v_des, slot_v = f2(T, A_P_REF), f2(T, A_V_REF), f2(T, A_V_DES), f2(T, A_SLOT_V)
    d_target = f1(T, A_D_TARGET)
    if P[P_HAS_SF] > 0.0:
        crumb_s = f1(T, A_CRUMB_S)
        m = int(R[R_N_CRUMB])
        m_new = record_crumb(p_ref, f2(T, A_CRUMB), crumb_s, m, P[P_CRUMB_STEP])
        if m_new != m:
            R[R_N_CRUMB] = m_new
            R[R_S_LEADER] = crumb_s[m_new - 1]
        if n > 1 and (tick + 1) % SLOW_EVERY == SF_PHASE:  # SingleFile.update_break
            if R[R_FIT_W] <= 0.0:
                v0, hu = v_ref[0], f1(T, A_HEADING_U)
            else:  # near a fitted goal formation: only the way toward each goal slot (single_file.py)
                v0, hu = np.zeros(3), np.zeros(3)
            blocked = False
            if P[P_OBSTACLES] > 0.0:
                blocked = narrow_ahead(v0, hu, slot_v, f2(T, A_GOAL_SLOTS), f1(T, A_SF_LOOK), P[P_BREAK_CLEARANCE],
                                       i1(T, A_KIND), f2(T, A_PAR), _grid(T, P))
            if break_decide(t, blocked, b1(T, A_VT_ENGAGED), f1(T, A_SF_BREAK_PARAMS), R):
                events |= EV_BREAK
    if P[P_HAS_ROUTE] > 0.0:
        d_target[0] = route_remaining(p_ref[0], f2(T, A_RT_W), f2(T, A_RT_SEG), f1(T, A_RT_LEN), f1(T, A_RT_S),
                                      f1(T, A_RT_PROG)[0], f1(T, A_RT_BUF))
    if P[P_HAS_VT] > 0.0 and (tick + 1) % SLOW_EVERY == VT_PHASE:  # VirtualTargets.monitor: the detector
        if P[P_VT_WINDOW] > 0.0:
            mask, engaged = b1(T, A_TRAP_MASK), b1(T, A_VT_ENGAGED)
            window_step(d_target, v_des, f2(T, A_TRAP_D_HIST), f3(T, A_TRAP_V_HIST), f2(T, A_TRAP_V_SUM),
                        i1(T, A_TRAP_COUNT), f1(T, A_TRAP_PARAMS), R, mask)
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
                P[P_TRACK_GAIN], f2(T, A_SF_PAIR_L), f2(T, A_SF_PAIR_VMAX), f2(T, A_SF_W), f2(T, A_SF_APPROACH),
                f2(T, A_SF_CLOSING))

