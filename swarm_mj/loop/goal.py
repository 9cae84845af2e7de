"""The contract's "reached", judged by the simulator (not by the planner under test).

The leader within `tolerance` of the goal and every follower within it of its slot at the goal, on
the true positions at the planner rate. `within_goal` is the one body of the test: `GoalCheck`
(the callable `Simulation.run(reached=...)` takes) calls it from Python, and the compiled loop
(`swarm_mj.loop.engine.run_ticks`) calls it between planner ticks.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def within_goal(pos, slots, tol2):
    """True when every row of pos (n, 3) is within sqrt(tol2) of the same row of slots (a NaN never is)."""
    for i in range(pos.shape[0]):
        d0, d1, d2 = pos[i, 0] - slots[i, 0], pos[i, 1] - slots[i, 1], pos[i, 2] - slots[i, 2]
        if not d0 * d0 + d1 * d1 + d2 * d2 <= tol2:
            return False
    return True


class GoalCheck:
    """reached(pos) -> bool for goal slots (n, 3) m and a tolerance, m."""

    def __init__(self, goal_slots: np.ndarray, tolerance: float) -> None:
        self.slots = np.ascontiguousarray(goal_slots, dtype=float).copy()
        self.tol2 = float(tolerance) * float(tolerance)

    def __call__(self, pos: np.ndarray) -> bool:
        if pos.shape != self.slots.shape:
            raise ValueError(f"positions of shape {pos.shape} for {self.slots.shape[0]} goal slots")
        return bool(within_goal(pos, self.slots, self.tol2))
