"""What each UAV observes in the environments, and the spaces that hold it (docs/envs.md).

Per UAV i, four parts (world frame, SI units, float32):

    own         (13,)   position (3) m, velocity (3) m/s, attitude quaternion wxyz (4), body rates (3) rad/s
    goal        (3,)    its goal slot minus its position, m
    obstacles   (K, 4)  the K nearest obstacle surface points minus its position (3) m, and 1 (valid)
                        or 0 (none within `sensing_range_m`: the row is zeros), nearest first
    neighbours  (M, 7)  per neighbour of the information topology (its parent, then its children in
                        index order): relative position (3) m, relative velocity (3) m/s, 1 (valid);
                        zeros past its own count (M = the largest count in the swarm)

The flat form concatenates own, goal, obstacles, neighbours (row-major) into one vector per UAV.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from numba import njit

from swarm_mj.controllers.planning.compiled_sdf import pack, sdf_one
from swarm_mj.controllers.planning.obstacles import ObstacleField

PARTS = ("own", "goal", "obstacles", "neighbours")
OWN, GOAL, OBSTACLE_COLS, NEIGHBOUR_COLS = 13, 3, 4, 7
# The spaces' bounds per column, far outside any flight (the world is 2 km wide, a UAV beyond 40 m/s has
# diverged); an observation is clipped into them (a diverged state's NaN reads 0) so it is always in its space.
LENGTH_M, SPEED_MPS, RATE_RADPS = 1e4, 1e3, 1e4
_BOUNDS = {"own": [LENGTH_M] * 3 + [SPEED_MPS] * 3 + [1.0] * 4 + [RATE_RADPS] * 3, "goal": [LENGTH_M] * 3,
           "obstacles": [LENGTH_M] * 3 + [1.0], "neighbours": [LENGTH_M] * 3 + [SPEED_MPS] * 3 + [1.0]}
_LOW_ZERO = {"obstacles": 3, "neighbours": 6}  # the validity column is 0 or 1


def neighbour_table(parents: np.ndarray) -> np.ndarray:
    """(n, M) indices of each UAV's neighbours (parent, then children), -1 past its count.
    parents: (n,) 1-based parent numbers, 0 for the leader (the scenario's `swarm.parents`)."""
    n = len(parents)
    lists = [([int(parents[i]) - 1] if parents[i] > 0 else []) + [j for j in range(n) if parents[j] == i + 1]
             for i in range(n)]
    m = max(1, max(len(x) for x in lists))
    table = np.full((n, m), -1, np.int64)
    for i, x in enumerate(lists):
        table[i, :len(x)] = x
    return table


class Observer:
    """Builds every UAV's observation from the true state, once per environment step."""

    def __init__(self, field: ObstacleField, goal_slots: np.ndarray, parents: np.ndarray, n_obstacles: int = 3,
                 sensing_range_m: float = 10.0) -> None:
        self.field, self.goal_slots = field, np.asarray(goal_slots, float)
        self.n = len(self.goal_slots)
        self.k, self.range = int(n_obstacles), float(sensing_range_m)
        self.table = neighbour_table(np.asarray(parents, int))
        self.m = self.table.shape[1]
        self.clearance = np.full(self.n, np.inf)  # m, each UAV's nearest obstacle surface (for the reward)
        self._kind, self._par = pack(field)

    @property
    def sizes(self) -> dict[str, tuple[int, ...]]:
        return {"own": (OWN,), "goal": (GOAL,), "obstacles": (self.k, OBSTACLE_COLS),
                "neighbours": (self.m, NEIGHBOUR_COLS)}

    @property
    def flat_size(self) -> int:
        return sum(int(np.prod(s)) for s in self.sizes.values())

    def bounds(self, part: str, lead: tuple[int, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) float32 arrays of one part, with leading axes `lead`."""
        high = np.broadcast_to(np.asarray(_BOUNDS[part], np.float32), lead + self.sizes[part]).copy()
        low = -high
        if part in _LOW_ZERO:
            low[..., _LOW_ZERO[part]] = 0.0
        return low, high

    def _box(self, lead: tuple[int, ...], flat: bool) -> spaces.Space:
        parts = {k: spaces.Box(*self.bounds(k, lead), dtype=np.float32) for k in PARTS}
        if not flat:
            return spaces.Dict(parts)
        low = np.concatenate([parts[k].low.reshape(*lead, -1) for k in PARTS], axis=-1)
        high = np.concatenate([parts[k].high.reshape(*lead, -1) for k in PARTS], axis=-1)
        return spaces.Box(low, high, dtype=np.float32)

    def agent_space(self, flat: bool) -> spaces.Space:
        """One UAV's observation space (a Dict of the four parts, or their flat Box)."""
        return self._box((), flat)

    def swarm_space(self, flat: bool) -> spaces.Space:
        """The whole swarm's: each part with a leading UAV axis (flat: (n, D))."""
        return self._box((self.n,), flat)

    def observe(self, pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, omega: np.ndarray) -> dict[str, np.ndarray]:
        """The four parts for all UAVs (new float32 arrays, each with a leading UAV axis); also
        refreshes `clearance`."""
        n = self.n
        parts = {k: np.empty((n, *s), np.float32) for k, s in self.sizes.items()}
        observe_kernel(pos, vel, quat, omega, self.goal_slots, self._kind, self._par, self.table, self.range,
                       parts["own"], parts["goal"], parts["obstacles"], parts["neighbours"], self.clearance)
        return parts

    def flatten(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        """(n, D) float32: own, goal, obstacles, neighbours concatenated per UAV."""
        return np.concatenate([parts[k].reshape(self.n, -1) for k in PARTS], axis=1)


@njit(cache=True, inline="always")
def _clip(x, bound):
    """x within [-bound, bound]; NaN (a diverged state) reads 0."""
    if x != x:
        return 0.0
    return min(max(x, -bound), bound)


@njit(cache=True)
def observe_kernel(pos, vel, quat, omega, goal_slots, kind, par, table, sensing_range, own, goal, obstacles,
                   neighbours, clearance):
    """Every UAV's four parts into own (n, 13), goal (n, 3), obstacles (n, K, 4), neighbours (n, M, 7),
    its nearest obstacle surface distance into clearance (n,). Distances and normals: the planner's
    compiled signed distance (`compiled_sdf.sdf_one`); the K nearest in order, the first on a tie."""
    n, k_all, k_obs = pos.shape[0], kind.shape[0], obstacles.shape[1]
    dist = np.empty(k_all)
    nrm = np.empty((k_all, 3))
    used = np.zeros(k_all, np.bool_)
    for i in range(n):
        for c in range(3):
            own[i, c] = _clip(pos[i, c], LENGTH_M)
            own[i, 3 + c] = _clip(vel[i, c], SPEED_MPS)
            own[i, 10 + c] = _clip(omega[i, c], RATE_RADPS)
            goal[i, c] = _clip(goal_slots[i, c] - pos[i, c], LENGTH_M)
        for c in range(4):
            own[i, 6 + c] = _clip(quat[i, c], 1.0)
        best = math.inf
        for j in range(k_all):
            d, nx, ny, nz = sdf_one(pos[i, 0], pos[i, 1], pos[i, 2], kind[j], par[j])
            dist[j], nrm[j, 0], nrm[j, 1], nrm[j, 2] = d, nx, ny, nz
            best = min(best, d)
            used[j] = False
        clearance[i] = best
        for r in range(k_obs):
            jb, db = -1, math.inf
            for j in range(k_all):
                if not used[j] and dist[j] < db:
                    jb, db = j, dist[j]
            if jb >= 0 and db <= sensing_range:  # the surface point minus the position: -d * normal
                used[jb] = True
                for c in range(3):
                    obstacles[i, r, c] = _clip(-db * nrm[jb, c], LENGTH_M)
                obstacles[i, r, 3] = 1.0
            else:
                for c in range(4):
                    obstacles[i, r, c] = 0.0
        for r in range(table.shape[1]):
            j = table[i, r]
            for c in range(3):
                neighbours[i, r, c] = _clip(pos[j, c] - pos[i, c], LENGTH_M) if j >= 0 else 0.0
                neighbours[i, r, 3 + c] = _clip(vel[j, c] - vel[i, c], SPEED_MPS) if j >= 0 else 0.0
            neighbours[i, r, 6] = 1.0 if j >= 0 else 0.0
