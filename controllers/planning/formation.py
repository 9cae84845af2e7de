"""Leader-follower formation geometry: heading, topology and slots.

Formation frame: x from start toward goal projected on the ground plane, y to its left, z up.
UAV numbers in ``parents`` are 1-based (0 = no parent: the leader, UAV 1); arrays are 0-based.
NumPy only.
"""

from __future__ import annotations

import numpy as np

GOAL_SLOT_CLEARANCE_M = 0.9  # m, a goal slot nearer a surface is moved (= the break detector's clearance)
GOAL_SLOT_SPACING_M = 1.5  # m, spacing of the free places (> l_safe + pair_margin = 1.4 m)
PAPER_TREE = (0, 1, 1, 2, 3)  # UAV2, UAV3 follow UAV1; UAV4 follows UAV2; UAV5 follows UAV3
ALL_TO_LEADER = (0, 1, 1, 1, 1)


def formation_heading(start: np.ndarray, goal: np.ndarray) -> float:
    """Heading of the formation frame's x axis, rad: atan2 of (goal - start) in xy (0 if vertical)."""
    d = np.asarray(goal, float)[:2] - np.asarray(start, float)[:2]
    if np.hypot(d[0], d[1]) < 1e-9:
        return 0.0
    return float(np.arctan2(d[1], d[0]))


def rotation_z(yaw: float) -> np.ndarray:
    """(3, 3) rotation about +z by yaw rad (formation frame -> world)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def validate_topology(offsets: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Check the formation and return a parent-before-child order (0-based indices, (n,)).

    offsets (n, 3) with row 0 = [0, 0, 0]; parents (n,) 1-based, parents[0] = 0, every other entry
    in 1..n, no self-parent, no cycle. Raises ValueError naming the problem.
    """
    offsets = np.asarray(offsets, float)
    parents = np.asarray(parents)
    n = offsets.shape[0]
    if offsets.ndim != 2 or offsets.shape[1] != 3 or n < 1:
        raise ValueError(f"formation offsets must have shape (n, 3), got {offsets.shape}")
    if not np.allclose(offsets[0], 0.0):
        raise ValueError(f"formation offsets row 0 (the leader) must be [0, 0, 0], got {offsets[0]}")
    if parents.shape != (n,):
        raise ValueError(f"parents must have shape ({n},), got {parents.shape}")
    if not np.issubdtype(parents.dtype, np.integer):
        raise ValueError("parents must be integers (1-based UAV numbers, 0 for the leader)")
    if parents[0] != 0:
        raise ValueError(f"parents[0] (the leader) must be 0, got {parents[0]}")
    for i in range(1, n):
        p = int(parents[i])
        if not 1 <= p <= n:
            raise ValueError(f"parents[{i}] (UAV{i + 1}) must be in 1..{n}, got {p}")
        if p == i + 1:
            raise ValueError(f"parents[{i}]: UAV{i + 1} cannot be its own parent")
    depth = np.full(n, -1)
    depth[0] = 0
    for i in range(n):
        chain, j = [], i
        while depth[j] < 0:
            if j in chain:
                raise ValueError(f"parents form a cycle through UAV{j + 1}")
            chain.append(j)
            j = int(parents[j]) - 1
        for k in reversed(chain):
            depth[k] = depth[int(parents[k]) - 1] + 1
    return np.argsort(depth, kind="stable")


def default_parents(n: int) -> np.ndarray:
    """The paper's tree for the five-UAV V, all-to-leader otherwise; (n,) int, 1-based."""
    if n == 5:
        return np.array(PAPER_TREE)
    return np.array([0] + [1] * (n - 1))


def relative_offsets(offsets: np.ndarray, parents: np.ndarray, yaw: float) -> np.ndarray:
    """Each UAV's slot offset from its parent, in the world: R(yaw)(d_i - d_parent); (n, 3), row 0 = 0."""
    par = np.maximum(np.asarray(parents) - 1, 0)
    rel = np.asarray(offsets, float) - np.asarray(offsets, float)[par]
    rel[0] = 0.0
    return rel @ rotation_z(yaw).T


def formation_slots(leader: np.ndarray, offsets: np.ndarray, yaw: float) -> np.ndarray:
    """Absolute slots of the rigid formation with the leader at `leader` (3,); (n, 3)."""
    return np.asarray(leader, float)[None, :] + np.asarray(offsets, float) @ rotation_z(yaw).T


def follower_slots(
    pos: np.ndarray, parent_idx: np.ndarray, rel_world: np.ndarray, leader_target: np.ndarray,
    out: np.ndarray,
) -> np.ndarray:
    """Slots from the parents' measured positions: pos[parent] + rel_world, written into `out`.

    pos (n, 3) measured, parent_idx (n,) 0-based (leader: 0, ignored), rel_world (n, 3) from
    `relative_offsets`, leader_target (3,) the leader's own target (row 0). Returns `out` (n, 3).
    """
    np.add(pos[parent_idx], rel_world, out=out)
    out[0] = leader_target
    return out


def column_order(offsets: np.ndarray) -> np.ndarray:
    """Single-file order for a broken formation: leader first, then by offset x (front first),
    then |y| (inner first), then left before right; (n,) 0-based indices.

    For the paper's V this is UAV1, UAV2, UAV3, UAV4, UAV5: the left and right wings alternate, so
    when the V re-forms each follower moves forward-sideways to its own side without crossing.
    """
    o = np.asarray(offsets, float)
    keys = (-o[:, 1], np.abs(o[:, 1]), -o[:, 0])  # np.lexsort: last key is primary
    order = np.lexsort(keys)
    return np.concatenate([[0], order[order != 0]])


def fit_goal_slots(goal_slots: np.ndarray, yaw: float, min_distance, need: float, spacing: float,
                   reach: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """A goal formation that fits among the obstacles: (slots (n, 3), moved (n,) bool).

    Follower slots nearer a surface than `need` (m) are reassigned to free places: a hexagonal
    lattice of `spacing` (m) round the goal, in the formation's plane and heading, out to `reach` m
    beyond the formation's extent, keeping `need` from every surface and `spacing` from the leader
    and from the slots that stay; `scipy.optimize.linear_sum_assignment` picks the places nearest
    (squared distance) to the slots they replace. Returns the input slots unchanged (same values,
    moved all False) when every slot keeps `need`. Raises ValueError (the reason, one line) when no
    formation fits. min_distance(points (m, 3)) -> (m,) surface distances.
    """
    slots = np.asarray(goal_slots, float)
    n = slots.shape[0]
    moved = np.zeros(n, dtype=bool)
    if n < 2:
        return slots, moved
    d = np.asarray(min_distance(slots), float)
    bad = np.flatnonzero(d[1:] < need) + 1
    if bad.size == 0:
        return slots, moved
    keep = np.setdiff1d(np.arange(n), bad)
    extent = float(np.max(np.linalg.norm(slots - slots[0], axis=1)))
    r = extent + reach
    m = int(np.ceil(r / spacing)) + 1
    ii, jj = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    lat = np.stack([(ii + 0.5 * jj).ravel() * spacing, jj.ravel() * spacing * np.sqrt(3.0) / 2.0,
                    np.zeros(ii.size)], axis=1)
    lat = lat[np.linalg.norm(lat[:, :2], axis=1) <= r] @ rotation_z(yaw).T + slots[0]
    lat[:, 2] = slots[bad, 2].mean()
    ok = np.asarray(min_distance(lat), float) >= need
    sep = np.linalg.norm(lat[:, None, :] - slots[keep][None, :, :], axis=2).min(axis=1)
    cand = lat[ok & (sep >= spacing - 1e-9)]
    cand = cand[_seen_from(slots[0], cand, min_distance, min(need, float(d[0])) - 0.05)]
    names = ", ".join(f"UAV{i + 1}" for i in bad)
    if len(cand) < bad.size:
        raise ValueError(
            f"the goal formation does not fit: the goal slots of {names} lie within {need:g} m of an obstacle "
            f"and only {len(cand)} free places within {r:.1f} m of the goal keep {need:g} m clearance and "
            f"{spacing:g} m spacing; move the goal farther from the obstacles")
    from scipy.optimize import linear_sum_assignment  # here: scipy.optimize costs 0.3-1 s to import

    cost = ((cand[None, :, :] - slots[bad][:, None, :]) ** 2).sum(axis=2)
    rows, cols = linear_sum_assignment(cost)
    out = slots.copy()
    out[bad[rows]] = cand[cols]
    moved[bad] = True
    return out, moved


def _seen_from(a: np.ndarray, pts: np.ndarray, min_distance, keep: float, step: float = 0.2) -> np.ndarray:
    """(m,) bool: the straight segment a -> pts[k] keeps `keep` from every surface (sampled every `step`)."""
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    length = float(np.max(np.linalg.norm(pts - a, axis=1)))
    f = np.linspace(0.0, 1.0, max(int(np.ceil(length / step)), 1) + 1)
    seg = a + f[None, :, None] * (pts - a)[:, None, :]  # (m, S, 3)
    d = np.asarray(min_distance(seg.reshape(-1, 3)), float).reshape(len(pts), len(f))
    return d.min(axis=1) >= keep
