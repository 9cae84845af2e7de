"""The fused planner tick's records and its array table, shared by the compiled tick and its builder.

`planner_tick` (planner_tick.py) reads three things that `FusedTick` (fused_tick.py) fills: the
parameter record `P` (float64, one slot `P_*` per switch or stage constant, built once from the stage
objects), the planner's state record `R` (`PlanState.rec`, slots `R_*` in state.py) and the table `T`
of the arrays it reads and writes: one int64 row (address, shape...) per slot `A_*`. A numba call
unboxes each array argument (~0.2 us each) and one tick reads some 70 arrays, so the tick takes the
table and turns a row back into an array with the accessors below (`f1`: slot i as a 1-d float64
array, `i1` int64, `b1` bool, `f2`/`f3` 2-d/3-d, `*_as` a prefix of the buffer in a given shape);
the dtype of a slot is fixed by the accessor the tick reads it with. The events the tick returns
(`EV_*`) are bit flags of what Python does after it.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

# what `planner_tick` returns: bit flags of the events Python handles after it
EV_NONE, EV_SELECTED = 0, 1  # EV_SELECTED: the reach pre-filter selected other obstacles (the Python views follow)
EV_BREAK = 2  # the break detector broke the V or re-formed it (Python records the event)
EV_VT = 4  # a virtual target is engaged or a UAV trapped: VirtualTargets.act with the detector's candidates
EV_VT_MONITOR = 8  # the virtual targets' 10 Hz monitor is due and its detector has no compiled form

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
def pointer(typingctx, addr):
    """The int64 address addr as a void pointer (for `carray`)."""
    sig = types.voidptr(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return sig, codegen


@njit(cache=True, inline="always")
def f1(T, i):
    return carray(pointer(T[i, 0]), (T[i, 1],), np.float64)


@njit(cache=True, inline="always")
def f2(T, i):
    return carray(pointer(T[i, 0]), (T[i, 1], T[i, 2]), np.float64)


@njit(cache=True, inline="always")
def f3(T, i):
    return carray(pointer(T[i, 0]), (T[i, 1], T[i, 2], T[i, 3]), np.float64)


@njit(cache=True, inline="always")
def f2_as(T, i, rows, cols):
    """Slot i's buffer as a (rows, cols) array of its first rows x cols values."""
    return carray(pointer(T[i, 0]), (rows, cols), np.float64)


@njit(cache=True, inline="always")
def f3_as(T, i, rows, cols):
    """Slot i's buffer as a (rows, cols, 3) array of its first values."""
    return carray(pointer(T[i, 0]), (rows, cols, 3), np.float64)


@njit(cache=True, inline="always")
def i1_as(T, i, size):
    """Slot i's int64 buffer's first `size` values."""
    return carray(pointer(T[i, 0]), (size,), np.int64)


@njit(cache=True, inline="always")
def i1(T, i):
    return carray(pointer(T[i, 0]), (T[i, 1],), np.int64)


@njit(cache=True, inline="always")
def b1(T, i):
    return carray(pointer(T[i, 0]), (T[i, 1],), np.bool_)


# what the tick and its builder import (`from swarm_mj.controllers.planning.tick_slots import *`)
__all__ = [name for name in dict(globals()) if name.startswith(("P_", "A_", "EV_"))] + [
    "PARAMS_SIZE", "TABLE_SIZE", "f1", "f2", "f3", "f2_as", "f3_as", "i1", "i1_as", "b1"]
