"""Stage: single-file mode, the formation break and re-form in narrow passages (engineered addition).

The paper only says the formation is "temporarily disrupted" in a narrow passage; a pure APF let the
outer UAVs stall on the blocks' faces. Here the V breaks into a column on the leader's recorded path
(breadcrumbs every `crumb_step`), UAV k at arc length s_leader - rank_k x `column_trail`.

Break detector (10 Hz): each follower's V slot plus points (0 .. `break_lookahead`) along the
leader's reference velocity direction (the heading when slow) and toward its own goal slot, never
beyond the goal slot. Blocked: any point nearer than `break_clearance` to a surface, or a virtual
target engaged. The V re-forms `break_hold_s` after the last blocked check; the targets (and the
feed-forward: the column predecessor's reference velocity) blend over `break_blend_s`.

Followers that follow (the trail pursuit, `trail_pursuit`): each follower's progress along the
leader's recorded path is its own projection onto it (never running backwards). A follower whose
column slot runs more than `trail_lookahead` ahead of its progress (it was held back: by a neighbour,
by the safety filter) is not pulled in a straight line toward that slot, which would cut the corners
the leader went round: its target is the trail point `trail_lookahead` ahead of its own progress,
so it turns each corner where the leader turned it. A follower within `trail_lookahead` of its slot
gets the slot, as before. The V does not re-form while any follower lags its slot by more than
`trail_lookahead` + `column_trail`: a follower still behind a gate would otherwise fly straight at it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import compiled_grid
from .compiled_grid import point_min_distance
from .geometry import DistanceQueries
from .rows import EPS
from .state import (
    R_BLEND,
    R_BROKEN,
    R_FIT_W,
    R_HOLD_COLUMN,
    R_LAG_MAX,
    R_N_CRUMB,
    R_S_LEADER,
    R_T_BLOCKED,
    SLOW_EVERY,
    PlanState,
    Slot,
)

CRUMBS = 8192  # breadcrumb capacity (the oldest half is dropped when full)
LOOKAHEAD_SAMPLES = 4  # points per follower and direction: slot + (0, 1/3, 2/3, 1) x lookahead
PHASE = 0  # the slow tick (of SLOW_EVERY) on which the break detector runs
# the break decision's parameter record `SingleFile.break_params`: indices of its slots
B_LAG_LIMIT, B_HOLD_S, B_BLEND_STEP = 0, 1, 2


class SingleFile:
    n_crumb = Slot(R_N_CRUMB, int)  # breadcrumbs recorded
    s_leader = Slot(R_S_LEADER)  # m, the leader's arc length along them
    lag_max = Slot(R_LAG_MAX)  # m, the worst follower's lag behind its column slot (trail pursuit)
    broken = Slot(R_BROKEN, bool)  # the V is broken into the column (the blend moves toward 1)
    t_blocked = Slot(R_T_BLOCKED)  # s, the last check that found the way blocked

    def __init__(self, st: PlanState, queries: DistanceQueries) -> None:
        self.rec = st.rec
        cfg = self.cfg = st.config
        self.queries = queries
        self.crumb = np.zeros((CRUMBS, 3))
        self.crumb_s = np.zeros(CRUMBS)
        self.column = np.zeros((st.n, 3))
        self.break_events: list[tuple[float, str]] = []  # (t, "break"/"reform")
        self.look = np.linspace(0.0, 1.0, LOOKAHEAD_SAMPLES) * cfg.break_lookahead
        self.blend_step = SLOW_EVERY * st.dt / cfg.break_blend_s
        self.s_prog = np.full(st.n, -math.inf)  # each follower's progress along the trail (m of arc)
        self.lag_max = 0.0
        self.pursuit = st.kernel(trail_pursuit)
        self.column_targets = st.kernel(single_file_targets)
        self.narrow_ahead = st.kernel(narrow_ahead)
        self.record = st.kernel(record_crumb)
        self.decide = st.kernel(break_decide)
        self.break_params = np.array([cfg.trail_lookahead + cfg.column_trail, cfg.break_hold_s, self.blend_step])
        self.packed = queries.packed  # (kind, par, grid) of compiled_grid.packed_field: the break detector's
        if self.packed is None and st.obstacles.count:  # distances (the engine "numpy" packs them here)
            self.packed = compiled_grid.packed_field(st.obstacles)

    def reset(self, st: PlanState) -> None:
        self.s_prog.fill(-math.inf)
        self.lag_max = 0.0
        self.break_events.clear()
        st.column_blend = 0.0
        self.broken = False
        self.t_blocked = -math.inf
        self.crumb[0] = st.p_ref[0]
        self.crumb_s[0] = 0.0
        self.n_crumb = 1
        self.s_leader = 0.0

    # -- per tick ---------------------------------------------------------------------------------
    def targets(self, t: float, st: PlanState) -> None:
        """Blend the followers' targets toward the column by st.column_blend; the trail pursuit."""
        b = st.column_blend
        if b <= 0.0:
            if self.lag_max or self.s_prog[1] != -math.inf:
                self.s_prog.fill(-math.inf)
                self.lag_max = 0.0
            return
        cfg = self.cfg
        self.column_targets(self.crumb, self.crumb_s, self.n_crumb, self.s_leader, st.column_rank, cfg.column_trail,
                            st.heading_u, st.goal, st.slot_v, st.column_pred, st.v_ref, b, self.column, st.targets,
                            st.feed_forward)
        self.lag_max = self.pursuit(self.crumb, self.crumb_s, self.n_crumb, st.pos, st.column_rank, self.s_leader,
                                    cfg.column_trail, cfg.trail_lookahead, self.s_prog, st.slot_v, b, st.targets)

    def monitor(self, t: float, st: PlanState) -> None:
        """Every tick: record the leader's path; at the 10 Hz phase: the break detector."""
        self.record_crumb(st)
        if st.tick % SLOW_EVERY == PHASE and st.n > 1:
            self.update_break(t, st)

    def record_crumb(self, st: PlanState) -> None:
        """Append the leader's reference position to its path every `crumb_step` of arc length."""
        m = self.n_crumb
        m_new = self.record(st.p_ref, self.crumb, self.crumb_s, m, self.cfg.crumb_step)
        if m_new != m:
            self.n_crumb = m_new
            self.s_leader = self.crumb_s[m_new - 1]

    def update_break(self, t: float, st: PlanState) -> None:
        """Break the V into a column when a follower's slot, or the way ahead of it, is narrow."""
        blocked = False
        # near a fitted goal formation (GoalFit) each follower flies to its own goal slot: only the way
        # toward it is looked along, not the leader's velocity (a zero direction: the slot itself)
        v0, hu = (st.v_ref[0], st.heading_u) if st.goal_fit_w <= 0.0 else (_ZERO3, _ZERO3)
        if self.packed is not None:
            blocked = self.narrow_ahead(v0, hu, st.slot_v, st.goal_slots, self.look, self.cfg.break_clearance,
                                        *self.packed)
        if self.decide(t, blocked, st.vt_engaged, self.break_params, st.rec):
            self.break_events.append((t, "break" if self.broken else "reform"))


_ZERO3 = np.zeros(3)


@njit(cache=True)
def break_decide(t, blocked, vt_engaged, P, R):
    """The break detector's decision on the state record R (state.py): blocked (the way ahead is narrow),
    or a virtual target engaged (unless settling into a fitted goal formation, GoalFit), or the re-form
    guard holds the column, or a follower lags its slot by more than P[B_LAG_LIMIT]; the V stays broken
    P[B_HOLD_S] after the last blocked check; the blend moves P[B_BLEND_STEP] toward the decision.
    Returns True when the decision changed (a break or a re-form)."""
    if R[R_FIT_W] < 1.0:
        blocked = blocked or vt_engaged.any()  # escaping a trap: stay in single file
    blocked = blocked or R[R_HOLD_COLUMN] > 0.0  # a follower's way to its slot is blocked (ReformGuard)
    blocked = blocked or R[R_LAG_MAX] > P[B_LAG_LIMIT]  # a follower left behind
    if blocked:
        R[R_T_BLOCKED] = t
    want = blocked or (t - R[R_T_BLOCKED] < P[B_HOLD_S])
    changed = want != (R[R_BROKEN] > 0.0)
    R[R_BROKEN] = 1.0 if want else 0.0
    step = P[B_BLEND_STEP]
    R[R_BLEND] = min(1.0, R[R_BLEND] + step) if want else max(0.0, R[R_BLEND] - step)
    return changed


@njit(cache=True)
def record_crumb(p_ref, crumb, crumb_s, m, step):
    """The leader's reference position p_ref[0] appended to its path (crumb, crumb_s[:m]) once it is
    `step` of arc length from the last crumb (the oldest half dropped when full, arc lengths kept);
    returns the new crumb count (m if nothing was appended)."""
    k = m - 1
    dx, dy, dz = p_ref[0, 0] - crumb[k, 0], p_ref[0, 1] - crumb[k, 1], p_ref[0, 2] - crumb[k, 2]
    ds = math.sqrt(dx * dx + dy * dy + dz * dz)
    if ds < step:
        return m
    if m == CRUMBS:  # drop the oldest half (keeps arc lengths)
        h = CRUMBS // 2
        crumb[:h] = crumb[h:]
        crumb_s[:h] = crumb_s[h:]
        m = h
        k = h - 1
    crumb_s[k + 1] = crumb_s[k] + ds
    for c in range(3):
        crumb[k + 1, c] = p_ref[0, c]
    return m + 1
TRAIL_SEARCH_BACK = 1.0  # m of arc behind a follower's progress searched for its projection
TRAIL_SEARCH_AHEAD = 4.0  # m ahead (a follower flies at most ~0.12 m per tick)
TRAIL_FIRST_BACK = 10.0  # m behind its column slot searched at the first column tick


@njit(cache=True)
def trail_pursuit(crumb, crumb_s, m, pos, rank, s_leader, trail, lookahead, s_prog, slot_v, b, targets):
    """SingleFile's trail pursuit (module docstring): progress, and the targets of lagging followers.

    s_prog (n,) is updated in place (-inf: not yet projected); a follower whose column slot is more
    than `lookahead` ahead of its progress gets the trail point `lookahead` ahead of it, blended by b
    like the column slots. Returns the largest lag (column slot - progress) over the followers, m.
    """
    worst = 0.0
    if m < 2:
        return worst
    for i in range(1, pos.shape[0]):
        s_slot = s_leader - rank[i] * trail
        if s_prog[i] == -math.inf:
            lo, hi = s_slot - TRAIL_FIRST_BACK, s_slot + lookahead
        else:
            lo, hi = s_prog[i] - TRAIL_SEARCH_BACK, s_prog[i] + TRAIL_SEARCH_AHEAD
        j = max(np.searchsorted(crumb_s[:m], lo) - 1, 0)
        best, s_best = math.inf, crumb_s[0]
        while j < m - 1 and crumb_s[j] <= hi:
            ax, ay, az = crumb[j, 0], crumb[j, 1], crumb[j, 2]
            ex, ey, ez = crumb[j + 1, 0] - ax, crumb[j + 1, 1] - ay, crumb[j + 1, 2] - az
            L2 = ex * ex + ey * ey + ez * ez
            f = ((pos[i, 0] - ax) * ex + (pos[i, 1] - ay) * ey + (pos[i, 2] - az) * ez) / max(L2, 1e-12)
            f = min(max(f, 0.0), 1.0)
            dx, dy, dz = ax + f * ex - pos[i, 0], ay + f * ey - pos[i, 1], az + f * ez - pos[i, 2]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 < best:
                best = d2
                s_best = crumb_s[j] + f * (crumb_s[j + 1] - crumb_s[j])
            j += 1
        if best < math.inf:
            s_prog[i] = max(s_prog[i], s_best)
        lag = s_slot - s_prog[i]
        worst = max(worst, lag)
        if lag > lookahead:
            s_t = s_prog[i] + lookahead
            k = min(max(np.searchsorted(crumb_s[:m], s_t), 1), m - 1)
            s0 = crumb_s[k - 1]
            f = min(max((s_t - s0) / max(crumb_s[k] - s0, 1e-9), 0.0), 1.0)
            for c in range(3):
                p = (crumb[k, c] - crumb[k - 1, c]) * f + crumb[k - 1, c]
                targets[i, c] = (p - slot_v[i, c]) * b + slot_v[i, c]
    return worst


@njit(cache=True)
def single_file_targets(crumb, crumb_s, m, s_leader, rank, trail, heading_u, goal, slot_v, pred, v_ref, b,
                        col, targets, ff):
    """The column slots col: the leader's recorded path (crumb, crumb_s[:m]) at arc length s_leader -
    rank x trail, extended backwards along the heading behind its start (the leader: the goal); the
    targets blended from the V slots toward them by b, and the feed-forward toward the column
    predecessor's reference velocity."""
    s_lo = crumb_s[0]
    for i in range(1, slot_v.shape[0]):
        s = s_leader - rank[i] * trail
        j = min(max(np.searchsorted(crumb_s[:m], s), 1), max(m - 1, 1))
        if m >= 2:
            s0 = crumb_s[j - 1]
            f = min(max((s - s0) / max(crumb_s[j] - s0, EPS), 0.0), 1.0)
            for c in range(3):
                col[i, c] = (crumb[j, c] - crumb[j - 1, c]) * f + crumb[j - 1, c]
        else:
            for c in range(3):
                col[i, c] = crumb[0, c]
        if s < s_lo:
            for c in range(3):
                col[i, c] = crumb[0, c] + (s - s_lo) * heading_u[c]
    for c in range(3):
        col[0, c] = goal[c]
    for i in range(slot_v.shape[0]):
        for c in range(3):
            targets[i, c] = (col[i, c] - slot_v[i, c]) * b + slot_v[i, c]
            v_pred = v_ref[pred[i], c] if i > 0 else 0.0
            ff[i, c] += (v_pred - ff[i, c]) * b


@njit(cache=True)
def narrow_ahead(v0, heading_u, slot_v, goal_slots, look, clearance, kind, par, grid):
    """The break detector's test: is any follower's V slot, or a point `look` ahead of it along the
    leader's horizontal velocity v0 (the heading when slower than 1 m/s; never beyond the goal slot's
    distance) or toward its own goal slot, nearer than `clearance` to a surface?"""
    sp = math.hypot(v0[0], v0[1])
    if sp > 1.0:
        ux, uy = v0[0] / sp, v0[1] / sp
    else:
        ux, uy = heading_u[0], heading_u[1]
    for i in range(1, slot_v.shape[0]):
        fx, fy, fz = slot_v[i, 0], slot_v[i, 1], slot_v[i, 2]
        tx, ty = goal_slots[i, 0] - fx, goal_slots[i, 1] - fy
        gd = math.sqrt(tx * tx + ty * ty)
        gx, gy = tx / max(gd, EPS), ty / max(gd, EPS)
        ahead = max(tx * ux + ty * uy, 0.0)
        for s in range(look.shape[0]):
            lv = min(look[s], ahead)
            lg = min(look[s], gd)
            for px, py in ((fx + lv * ux, fy + lv * uy), (fx + lg * gx, fy + lg * gy)):
                if point_min_distance(px, py, fz, kind, par, grid) < clearance:
                    return True
    return False
