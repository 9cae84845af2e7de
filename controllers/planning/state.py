"""The planner's shared state: the swarm's mission geometry and every per-tick array the stages share.

One `PlanState` is built per planner; the stages (listed in ``controllers/planning/planner.py``)
read and write its arrays in place. Everything is allocated here, once, and reused every tick
(the hot path allocates almost nothing). The names follow docs/apf_math.md:

- ``p_ref``, ``v_ref`` (n, 3): the kinematic reference (the paper's point mass), where the forces act;
- ``pos`` (n, 3): this tick's (filtered) measured positions;
- ``targets`` (n, 3): each UAV's attraction target (V slot or column slot; the leader's: the goal);
- ``force`` (n, 3): the APF resultant F of this tick; ``feed_forward`` (n, 3): the parent's velocity;
- ``v_des`` (n, 3): the commanded velocity derived from ``force``;
- ``to_target``, ``to_goal_slot`` (n, 3) and their norms ``d_target``, ``d_goal_slot`` (n,);
- obstacle geometry ``dist`` (n, k), ``normal`` (n, k, 3) at ``p_ref`` (None without obstacles in reach);
- pair geometry ``pair_diff`` (n, n, 3) = x_i - x_j and ``pair_dist2`` (n, n) from ``pos``.

The scalars the stages keep from tick to tick (the tick counter, the single-file blend, the leader's
speed limit, ...) live in one float64 record ``rec`` (slots ``R_*``; `Slot` makes each an attribute),
which the fused tick (planner_tick.py) reads and writes in place.

``kernel(fn)`` is how every stage calls its kernel: the compiled numba function, or on the engine
"numpy" (``compiled=False``) the same function's interpreted ``py_func`` (one body either way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .formation import (
    column_order,
    formation_heading,
    formation_slots,
    relative_offsets,
    validate_topology,
)
from .obstacles import ObstacleField
from .planner_config import PlannerConfig
from ..protocols import Setpoints

SLOW_EVERY = 5  # ticks between runs of the slow monitors (break detector, trap detector): 10 Hz at 50 Hz

# The state record `PlanState.rec` (float64): every scalar the stages keep from tick to tick, one slot each,
# so that the fused tick (planner_tick.py) reads and writes the same state the stages' Python code does.
(R_TICK, R_BLEND, R_HOLD_COLUMN, R_DMIN, R_FIT_W, R_LEADER_LIMIT, R_PRIMED, R_REFILTER, R_NEAR, R_MIN_DIST2,
 R_VT_ANY, R_IN_REACH, R_GUARD_COUNT, R_N_CRUMB, R_S_LEADER, R_LAG_MAX, R_K, R_BROKEN, R_T_BLOCKED,
 R_TRAP_HEAD) = range(20)
RECORD_SIZE = 20


class Slot:
    """A scalar attribute kept in slot `index` of the owner's state record ``self.rec`` (PlanState.rec),
    read back as `cast` (float, int or bool)."""

    __slots__ = ("index", "cast")

    def __init__(self, index: int, cast=float) -> None:
        self.index, self.cast = index, cast

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return self.cast(obj.rec[self.index])

    def __set__(self, obj, value) -> None:
        obj.rec[self.index] = value


@dataclass(frozen=True)
class FormationSpec:
    """The swarm's mission: formation geometry, topology, start and goal."""

    offsets: np.ndarray  # (n, 3) m, formation frame (x to goal, y left, z up); row 0 = leader = 0
    parents: np.ndarray  # (n,) int, 1-based parent UAV number, 0 for the leader
    start: np.ndarray  # (3,) m, leader start
    goal: np.ndarray  # (3,) m, leader goal
    goal_tolerance: float  # m
    goal_slots: np.ndarray | None = None  # (n, 3) m, the goal formation if fitted (formation.fit_goal_slots)


class PlanState:
    """Mission geometry (fixed) and the per-tick arrays of one planner (reused every tick)."""

    tick = Slot(R_TICK, int)
    column_blend = Slot(R_BLEND)  # 0 = V formation, 1 = column (SingleFile)
    hold_column = Slot(R_HOLD_COLUMN, bool)  # the re-form guard (route_guidance.ReformGuard) keeps the column
    dmin = Slot(R_DMIN)  # the least surface distance of this tick's obstacle geometry
    goal_fit_w = Slot(R_FIT_W)  # the fitted goal formation's blend weight (leader_follower.GoalFit)

    def __init__(self, config: PlannerConfig, formation: FormationSpec, obstacles: ObstacleField,
                 dt: float, compiled: bool = False) -> None:
        if not dt > 0.0:
            raise ValueError(f"planner dt must be > 0, got {dt!r}")
        offsets = np.asarray(formation.offsets, dtype=float)
        parents = np.asarray(formation.parents)
        validate_topology(offsets, parents)
        self.rec = np.zeros(RECORD_SIZE)  # the state record (the Slot attributes of PlanState and the stages)
        self.config = config
        self.compiled = compiled  # the stages' kernels compiled (numba), else interpreted (their py_func)
        self._measure = self.kernel(measure_targets)
        self.formation = formation
        self.obstacles = obstacles
        self.dt = float(dt)
        self.n = n = offsets.shape[0]
        self.offsets = offsets
        self.start = np.asarray(formation.start, dtype=float).reshape(3)
        self.goal = np.asarray(formation.goal, dtype=float).reshape(3)
        self.yaw = formation_heading(self.start, self.goal)
        self.heading_u = np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])
        self.parent_idx = np.maximum(parents.astype(int) - 1, 0)  # (n,) 0-based, leader -> 0
        self.rel_world = relative_offsets(offsets, parents, self.yaw)  # (n, 3)
        self.goal_slots = formation_slots(self.goal, offsets, self.yaw)  # (n, 3)
        if formation.goal_slots is not None:  # a goal formation fitted among the obstacles
            self.goal_slots = np.array(formation.goal_slots, dtype=float).reshape(n, 3)
        self.start_slots = formation_slots(self.start, offsets, self.yaw)
        idx = np.arange(n)
        self.is_follower = idx > 0
        self.leader_only = idx == 0
        self.offdiag = ~np.eye(n, dtype=bool)
        # 0/1 selection matrices (a matmul with them copies rows exactly; row 0, the leader, is 0)
        self.select_parent = np.zeros((n, n))
        self.select_parent[idx[1:], self.parent_idx[1:]] = 1.0  # follower i <- its parent
        order = column_order(offsets)  # single-file order and each UAV's predecessor in it
        self.column_rank = np.empty(n)
        self.column_rank[order] = np.arange(n)
        self.column_pred = np.zeros(n, dtype=int)
        self.column_pred[order[1:]] = order[:-1]
        self.select_pred = np.zeros((n, n))
        self.select_pred[idx[1:], self.column_pred[1:]] = 1.0  # follower i <- its column predecessor
        self.slot_offset = self.rel_world.copy()  # V slot = parent position + this; row 0: the goal
        self.slot_offset[0] = self.goal

        self.out = Setpoints.zeros(n)
        self.out.yaw_sp[:] = self.yaw
        self.p_ref = np.zeros((n, 3))
        self.v_ref = np.zeros((n, 3))
        self.a_ref = np.zeros((n, 3))  # m/s^2, the reference's own acceleration last tick (before the feed-forward's low-pass)
        self.pos = np.zeros((n, 3))  # replaced by the filtered positions every tick
        self.force = np.zeros((n, 3))
        self.feed_forward = np.zeros((n, 3))
        self.v_des = np.zeros((n, 3))
        self.speed_limit = np.zeros(n)
        self.slot_v = np.zeros((n, 3))  # V slots
        self.slot_error = np.zeros((n, 3))  # pos - V slot
        self.to_target = np.zeros((n, 3))  # target - p_ref
        self.to_goal_slot = np.zeros((n, 3))  # own goal slot - p_ref
        self.norms = np.zeros((3, n))  # their norms: formation error, target distance, goal-slot distance
        self.d_target, self.d_goal_slot = self.norms[1], self.norms[2]
        self.targets = np.zeros((n, 3))
        self.out.slots = self.targets  # views: the output shows the targets and the V error
        self.out.formation_error = self.norms[0]
        # obstacle geometry (ObstacleGeometry) and pair geometry (PairGeometry) of this tick
        self.dist: np.ndarray | None = None
        self.normal: np.ndarray | None = None
        self.dmin = math.inf
        self.pair_diff = np.zeros((n, n, 3))
        self.pair_dist2 = np.zeros((n, n))
        self.tmp = np.zeros((n, 3))  # scratch rows
        # cross-stage flags: the single-file blend (SingleFile) and engaged virtual targets
        self.column_blend = 0.0
        self.vt_engaged = np.zeros(n, dtype=bool)
        self.hold_column = False
        self.goal_fit_w = 0.0
        self.tick = 0

    def reset(self, pos: np.ndarray) -> None:
        """At rest on positions pos (n, 3)."""
        self.p_ref[:] = pos
        self.v_ref[:] = 0.0
        self.out.pos_sp[:] = pos
        self.out.vel_sp[:] = 0.0
        self.out.acc_sp[:] = 0.0
        self.a_ref[:] = 0.0
        self.dist = self.normal = None
        self.dmin = math.inf
        self.column_blend = 0.0
        self.vt_engaged[:] = False
        self.hold_column = False
        self.tick = 0

    def kernel(self, fn):
        """The stage kernel fn as this planner runs it: compiled, or interpreted (``fn.py_func``)."""
        return fn if self.compiled else fn.py_func

    def measure_targets(self) -> None:
        """Formation error (to the V slot), distance to the current target and to the own goal slot."""
        self._measure(self.pos, self.slot_v, self.targets, self.goal_slots, self.p_ref, self.slot_error,
                      self.to_target, self.to_goal_slot, self.norms)

    def check(self, arr: np.ndarray, name: str) -> np.ndarray:
        a = np.asarray(arr, dtype=float)
        if a.shape != (self.n, 3):
            raise ValueError(f"SwarmPlanner: {name} must have shape ({self.n}, 3), got {a.shape}")
        return a


@njit(cache=True)
def measure_targets(pos, slot_v, targets, goal_slots, p_ref, slot_error, to_target, to_goal_slot, norms):
    """The three difference rows and their norms (norms (3, n); the leader has no formation error)."""
    for i in range(pos.shape[0]):
        a = b = g = 0.0
        for c in range(3):
            slot_error[i, c] = pos[i, c] - slot_v[i, c]
            to_target[i, c] = targets[i, c] - p_ref[i, c]
            to_goal_slot[i, c] = goal_slots[i, c] - p_ref[i, c]
            a += slot_error[i, c] * slot_error[i, c]
            b += to_target[i, c] * to_target[i, c]
            g += to_goal_slot[i, c] * to_goal_slot[i, c]
        norms[0, i] = math.sqrt(a) if i > 0 else 0.0
        norms[1, i] = math.sqrt(b)
        norms[2, i] = math.sqrt(g)
