"""Stage: leader-follower formation (paper, sections 3.2 to 3.4).

Targets: follower i's V slot is its parent's measured position + R(psi)(d_i - d_parent), psi the
formation heading (start -> goal, held fixed); the leader's target is the goal. Feed-forward: the
parent's reference velocity predicted to this tick with its reference acceleration (the paper's
follower law x_i' = -grad V_i + x_L'; the paper feeds the leader's velocity, this planner the
parent's *reference* velocity: docs/planner.md, deviation list).

Speed: the paper's leader step-size adjustment. The leader slows while its followers are far from
their targets (worst error `formation_slow_start` .. + `formation_slow_span` maps cruise ->
`leader_min_speed_frac` x cruise), rate limited at `brake_accel` so that a column behind it is never
asked to stop faster than it can.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .formation import formation_slots
from .state import R_LEADER_LIMIT, PlanState, Slot

# the parameter record `LeaderFollower.params`: indices of its slots
P_SLOW_START, P_SLOW_SPAN, P_MIN_FRAC, P_CRUISE, P_BRAKE_DV = 0, 1, 2, 3, 4


class LeaderFollower:
    leader_limit = Slot(R_LEADER_LIMIT)  # m/s, the leader's rate-limited formation speed

    def __init__(self, st: PlanState) -> None:
        self.rec = st.rec
        cfg = self.cfg = st.config
        self.params = np.array([cfg.formation_slow_start, cfg.formation_slow_span, cfg.leader_min_speed_frac,
                                cfg.cruise_speed, cfg.brake_accel * st.dt])
        self.targets_kernel = st.kernel(leader_follower_targets)
        self.speed_kernel = st.kernel(leader_speed)
        self.reset(st)

    def reset(self, st: PlanState) -> None:
        self.leader_limit = self.cfg.cruise_speed
        self.d_fit = np.zeros(st.n)

    def _errors(self, st: PlanState) -> np.ndarray:
        """The followers' distances to their targets as the leader's slow-down sees them: none near a fitted
        goal formation (GoalFit engaged, the leader within its reach of the goal). There each follower flies
        to its own goal slot, up to 10 m ahead of it; slowing the leader for that distance let the followers
        overtake it and close the way to its goal (the Crazyflie on goal_near_obstacles: the leader held at
        0.9 m/s, then 2 m short behind UAV2 and UAV3 with a virtual target for 14 s)."""
        if st.goal_fit_w <= 0.0:
            return st.d_target
        self.d_fit.fill(0.0)
        return self.d_fit

    def targets(self, t: float, st: PlanState) -> None:
        """V slots from the parents' measured positions; targets = the V slots; the feed-forward."""
        self.targets_kernel(st.parent_idx, st.pos, st.slot_offset, st.out.acc_sp, st.v_ref, st.dt,
                            st.slot_v, st.feed_forward, st.targets)

    def limit_speed(self, t: float, st: PlanState, lim: np.ndarray) -> None:
        """The leader's step-size adjustment: lim[0] <= its formation speed."""
        if st.n > 1:
            self.leader_limit = self.speed_kernel(self._errors(st), self.params, self.leader_limit, lim)


@njit(cache=True)
def leader_follower_targets(parent_idx, pos, slot_offset, acc_sp, v_ref, dt, slot_v, ff, targets):
    """V slots = parent's position + R(psi)(d_i - d_parent) (row 0: the goal), targets = the V slots, and
    the feed-forward: the parent's reference velocity predicted to this tick (the leader: none)."""
    for c in range(3):
        slot_v[0, c] = slot_offset[0, c]
        ff[0, c] = 0.0
        targets[0, c] = slot_offset[0, c]
    for i in range(1, pos.shape[0]):
        p = parent_idx[i]
        for c in range(3):
            slot_v[i, c] = pos[p, c] + slot_offset[i, c]
            ff[i, c] = v_ref[p, c] + acc_sp[p, c] * dt
            targets[i, c] = slot_v[i, c]


@njit(cache=True)
def leader_speed(d_target, P, leader_limit, lim):
    """The leader's formation speed from the worst follower error, rate limited at brake_accel (a column
    behind the leader must not be asked to stop faster); lim[0] <= it. Returns it."""
    e_max = -math.inf
    for i in range(1, d_target.shape[0]):
        e_max = max(e_max, d_target[i])
    frac = 1.0 - (e_max - P[P_SLOW_START]) / P[P_SLOW_SPAN]
    want = P[P_CRUISE] * min(1.0, max(P[P_MIN_FRAC], frac))
    leader_limit = max(want, leader_limit - P[P_BRAKE_DV])
    if leader_limit < lim[0]:
        lim[0] = leader_limit
    return leader_limit


class GoalBraking:
    """Engineered addition: |v_des| <= sqrt(2 brake_accel d_goal_slot), so each UAV can stop at its goal slot."""

    def __init__(self, st: PlanState) -> None:
        self.two_a = 2.0 * st.config.brake_accel
        self.kernel = st.kernel(goal_braking)

    def reset(self, st: PlanState) -> None:
        pass

    def limit_speed(self, t: float, st: PlanState, lim: np.ndarray) -> None:
        self.kernel(st.d_goal_slot, self.two_a, lim)


@njit(cache=True)
def goal_braking(d_goal_slot, two_a, lim):
    """lim <= sqrt(2 brake_accel d_goal_slot)."""
    for i in range(lim.shape[0]):
        lim[i] = min(lim[i], math.sqrt(d_goal_slot[i] * two_a))


FIT_REACH_M = 10.0  # m, the leader's distance to the goal where the followers start to take the fitted slots
FIT_SPAN_M = 4.0  # m, ... fully taken this much nearer
GOAL_NEAR_M = 1.5  # m, a follower's goal slot this near a surface: the followers take their goal slots near the goal


class GoalFit:
    """A goal formation fitted among the obstacles (formation.fit_goal_slots; improved, single file).

    The goal slots that lay against an obstacle were moved to free places before the flight (the
    scenario's layout: the simulator judges "reached" on the same slots). The stage is built when a
    slot was moved or a follower's goal slot lies within GOAL_NEAR_M of a surface (a slot hanging on
    a parent still in the column, behind the obstacle, kept the column blocked). Near the goal every
    follower's V slot blends from its parent-relative place to its own goal slot:
    w = clip((FIT_REACH_M - d) / FIT_SPAN_M, 0, 1), d the leader's horizontal distance to the goal,
    slot_i <- slot_i + w (goal_slot_i - slot_i), and the parent's feed-forward fades by (1 - w). The
    break detector sees these slots, so once they keep their clearance the column re-forms into the
    fitted formation (a slot that hangs on a parent still in the column would keep it blocked); a
    follower's virtual target no longer breaks the V once w = 1 (st.goal_fit_w): it may lead a
    follower round an obstacle to its slot, but flipping the formation back to the column stalled it.
    """

    def __init__(self, st: PlanState) -> None:
        self.fit = st.kernel(fit)

    @staticmethod
    def needed(st: PlanState) -> bool:
        """The improved planner with single file (the stage settles a column into the goal formation):
        goal slots moved, or a follower's goal slot within GOAL_NEAR_M of a surface. The traditional
        planner keeps the paper's parent-relative slots (its GNRON equilibrium short of the slots)."""
        if not (st.config.improved and st.config.single_file):
            return False
        if not np.array_equal(st.goal_slots, formation_slots(st.goal, st.offsets, st.yaw)):
            return True
        return bool(st.obstacles.count) and float(st.obstacles.min_distance(st.goal_slots[1:]).min()) < GOAL_NEAR_M

    def reset(self, st: PlanState) -> None:
        st.goal_fit_w = 0.0

    def targets(self, t: float, st: PlanState) -> None:
        st.goal_fit_w = self.fit(st.pos, st.goal, st.goal_slots, FIT_REACH_M, FIT_SPAN_M, st.slot_v, st.targets,
                                 st.feed_forward)


@njit(cache=True)
def fit(pos, goal, goal_slots, reach, span, slot_v, targets, ff):
    """GoalFit.targets: the followers' V slots blended toward their fitted goal slots, in place."""
    d = math.hypot(pos[0, 0] - goal[0], pos[0, 1] - goal[1])
    w = min(max((reach - d) / span, 0.0), 1.0)
    if w <= 0.0:
        return w
    for i in range(1, pos.shape[0]):
        for c in range(3):
            slot_v[i, c] += w * (goal_slots[i, c] - slot_v[i, c])
            targets[i, c] = slot_v[i, c]
            ff[i, c] *= 1.0 - w
    return w
