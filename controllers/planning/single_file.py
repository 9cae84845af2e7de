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

import bisect
import math

import numpy as np
from numba import njit

from controllers.planning import compiled_stages as K
from controllers.planning.apf import einsum
from controllers.planning.geometry import DistanceQueries
from controllers.planning.state import EPS, SLOW_EVERY, PlanState

CRUMBS = 8192  # breadcrumb capacity (the oldest half is dropped when full)
LOOKAHEAD_SAMPLES = 4  # points per follower and direction: slot + (0, 1/3, 2/3, 1) x lookahead
PHASE = 0  # the slow tick (of SLOW_EVERY) on which the break detector runs


class SingleFile:
    def __init__(self, st: PlanState, queries: DistanceQueries) -> None:
        cfg = self.cfg = st.config
        self.queries = queries
        self.crumb = np.zeros((CRUMBS, 3))
        self.crumb_s = np.zeros(CRUMBS)
        self.column = np.zeros((st.n, 3))
        self.break_events: list[tuple[float, str]] = []  # (t, "break"/"reform")
        self.rank_list = st.column_rank.tolist()
        self.heading_list = st.heading_u.tolist()
        self.look = np.linspace(0.0, 1.0, LOOKAHEAD_SAMPLES) * cfg.break_lookahead
        self.blend_step = SLOW_EVERY * st.dt / cfg.break_blend_s
        self.s_prog = np.full(st.n, -math.inf)  # each follower's progress along the trail (m of arc)
        self.lag_max = 0.0  # the worst follower's lag behind its column slot, m (trail pursuit)
        self.pursuit = trail_pursuit if st.compiled else trail_pursuit.py_func
        self._column_targets = self._targets_compiled if st.compiled else self._targets_numpy

    def reset(self, st: PlanState) -> None:
        self.s_prog.fill(-math.inf)
        self.lag_max = 0.0
        self.break_events.clear()
        st.column_blend = 0.0
        self.broken = False
        self.t_blocked = -math.inf
        self.crumb[0] = st.p_ref[0]
        self.crumb_s[0] = 0.0
        self.crumb_list = [self.crumb[0].tolist()]  # the same path as Python floats (column slots)
        self.crumb_s_list = [0.0]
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
        self._column_targets(t, st)
        cfg = self.cfg
        self.lag_max = self.pursuit(self.crumb, self.crumb_s, self.n_crumb, st.pos, st.column_rank, self.s_leader,
                                    cfg.column_trail, cfg.trail_lookahead, self.s_prog, st.slot_v, b, st.targets)

    def _targets_numpy(self, t: float, st: PlanState) -> None:
        b = st.column_blend
        col = self.column_slots(st)
        tgt, tmp, ff = st.targets, st.tmp, st.feed_forward
        np.subtract(col, st.slot_v, out=tgt)
        tgt *= b
        tgt += st.slot_v
        np.matmul(st.select_pred, st.v_ref, out=tmp)
        tmp -= ff
        tmp *= b
        ff += tmp

    def _targets_compiled(self, t: float, st: PlanState) -> None:
        b = st.column_blend
        K.single_file_targets(self.crumb, self.crumb_s, self.n_crumb, self.s_leader, st.column_rank,
                              self.cfg.column_trail, st.heading_u, st.goal, st.slot_v, st.column_pred, st.v_ref,
                              b, self.column, st.targets, st.feed_forward)

    def monitor(self, t: float, st: PlanState) -> None:
        """Every tick: record the leader's path; at the 10 Hz phase: the break detector."""
        self.record_crumb(st)
        if st.tick % SLOW_EVERY == PHASE and st.n > 1:
            self.update_break(t, st)

    def record_crumb(self, st: PlanState) -> None:
        """Append the leader's reference position to its path every `crumb_step` of arc length."""
        k = self.n_crumb - 1
        x = st.p_ref[0].tolist()
        c = self.crumb_list[-1]
        dx, dy, dz = x[0] - c[0], x[1] - c[1], x[2] - c[2]
        ds = math.sqrt(dx * dx + dy * dy + dz * dz)
        if ds < self.cfg.crumb_step:
            return
        if self.n_crumb == CRUMBS:  # drop the oldest half (keeps arc lengths)
            h = CRUMBS // 2
            self.crumb[:h] = self.crumb[h:]
            self.crumb_s[:h] = self.crumb_s[h:]
            del self.crumb_list[:h]
            del self.crumb_s_list[:h]
            self.n_crumb = h
            k = h - 1
        s_new = self.crumb_s_list[k] + ds
        self.crumb[k + 1] = x
        self.crumb_s[k + 1] = s_new
        self.crumb_list.append(x)
        self.crumb_s_list.append(s_new)
        self.n_crumb += 1
        self.s_leader = s_new

    def column_slots(self, st: PlanState) -> np.ndarray:
        """(n, 3) column targets: the leader's path at arc length s_leader - rank * column_trail."""
        if st.n > 16:
            return self._column_slots_np(st)
        # small swarms: the same arithmetic on Python floats (bit for bit: IEEE doubles either way)
        m = self.n_crumb
        cs, cr = self.crumb_s_list, self.crumb_list
        s_lo, c0 = cs[0], cr[0]
        trail, s_l, hu = self.cfg.column_trail, self.s_leader, self.heading_list
        hi_j = max(m - 1, 1)
        rows = []
        for r in self.rank_list[1:]:
            s = s_l - r * trail
            j = min(max(bisect.bisect_left(cs, s, 0, m), 1), hi_j)
            if m >= 2:
                s0 = cs[j - 1]
                f = (s - s0) / max(cs[j] - s0, EPS)
                f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
                p0, p1 = cr[j - 1], cr[j]
                row = [(p1[0] - p0[0]) * f + p0[0], (p1[1] - p0[1]) * f + p0[1], (p1[2] - p0[2]) * f + p0[2]]
            else:
                row = list(c0)
            if s < s_lo:  # behind the recorded path: extend it backwards along the heading
                e = s - s_lo
                row = [c0[0] + e * hu[0], c0[1] + e * hu[1], c0[2] + e * hu[2]]
            rows.append(row)
        col = self.column
        col[1:] = rows
        col[0] = st.goal
        return col

    def _column_slots_np(self, st: PlanState) -> np.ndarray:
        m = self.n_crumb
        cs = self.crumb_s[:m]
        s = self.s_leader - st.column_rank * self.cfg.column_trail  # (n,)
        s_lo = cs[0]
        j = np.clip(np.searchsorted(cs, s), 1, max(m - 1, 1))
        col = self.column
        if m >= 2:
            s0, s1 = cs[j - 1], cs[j]
            f = np.clip((s - s0) / np.maximum(s1 - s0, EPS), 0.0, 1.0)
            p0, p1 = self.crumb[j - 1], self.crumb[j]
            np.subtract(p1, p0, out=col)
            col *= f[:, None]
            col += p0
        else:
            col[:] = self.crumb[0]
        before = s < s_lo  # behind the recorded path: extend it backwards along the heading
        if before.any():
            col[before] = self.crumb[0] + (s[before] - s_lo)[:, None] * st.heading_u
        col[0] = st.goal
        return col

    def update_break(self, t: float, st: PlanState) -> None:
        """Break the V into a column when a follower's slot, or the way ahead of it, is narrow."""
        cfg = self.cfg
        blocked = False
        # near a fitted goal formation (GoalFit) each follower flies to its own goal slot: only the way
        # toward it is looked along, not the leader's velocity (a zero direction: the slot itself)
        v0, hu = (st.v_ref[0], st.heading_u) if getattr(st, "goal_fit_w", 0.0) <= 0.0 else (_ZERO3, _ZERO3)
        if st.obstacles.count and self.queries.compiled:
            blocked = K.narrow_ahead(v0, hu, st.slot_v, st.goal_slots, self.look, cfg.break_clearance,
                                     *self.queries.packed)
        elif st.obstacles.count:
            sp = math.hypot(v0[0], v0[1])
            u_v = np.array([v0[0], v0[1], 0.0]) / sp if sp > 1.0 else hu
            fol = st.slot_v[1:]
            to_goal = st.goal_slots[1:] - fol  # (n-1, 3)
            to_goal[:, 2] = 0.0
            gd = np.sqrt(einsum("nc,nc->n", to_goal, to_goal))
            u_g = to_goal / np.maximum(gd, EPS)[:, None]
            # along the leader's velocity (clipped at the goal slot's distance) and toward the goal slot
            ahead = np.maximum(to_goal @ u_v, 0.0)
            look_v = np.minimum(self.look[None, :], ahead[:, None])  # (n-1, S)
            look_g = np.minimum(self.look[None, :], gd[:, None])
            pts = np.concatenate(
                [fol[:, None, :] + look_v[..., None] * u_v, fol[:, None, :] + look_g[..., None] * u_g[:, None, :]],
                axis=1,
            )
            d = self.queries.min_dist(pts.reshape(-1, 3))
            blocked = bool(d.min() < cfg.break_clearance)
        if getattr(st, "goal_fit_w", 0.0) < 1.0:  # (settling into a fitted goal formation: GoalFit)
            blocked = blocked or bool(st.vt_engaged.any())  # escaping a trap: stay in single file
        blocked = blocked or st.hold_column  # a follower's way to its slot is blocked (ReformGuard)
        blocked = blocked or self.lag_max > cfg.trail_lookahead + cfg.column_trail  # a follower left behind
        if blocked:
            self.t_blocked = t
        want = blocked or (t - self.t_blocked < cfg.break_hold_s)
        if want != self.broken:
            self.broken = want
            self.break_events.append((t, "break" if want else "reform"))
        step = self.blend_step
        st.column_blend = min(1.0, st.column_blend + step) if want else max(0.0, st.column_blend - step)


_ZERO3 = np.zeros(3)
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
