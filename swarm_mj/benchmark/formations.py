"""Formations for any swarm size: a V or a grid behind the leader, every pair at least `spacing` apart.

Offsets are in the formation frame (x toward the goal, y to the left, z up), the leader first at
[0, 0, 0], as the scenario file's `[swarm] formation`. Used by `swarm-mj bench` to scale the swarm.
"""

from __future__ import annotations

import math

import numpy as np

MIN_SPACING_M = 1.5


def v_formation(n: int, spacing: float = MIN_SPACING_M) -> np.ndarray:
    """The leader, then pairs at (-k s, +k s) and (-k s, -k s), k = 1, 2, ... (the paper's V for n = 5, s = 1)."""
    off = [(0.0, 0.0, 0.0)]
    k = 1
    while len(off) < n:
        off.append((-k * spacing, k * spacing, 0.0))
        if len(off) < n:
            off.append((-k * spacing, -k * spacing, 0.0))
        k += 1
    return np.array(off[:n], float)


def grid_formation(n: int, spacing: float = MIN_SPACING_M) -> np.ndarray:
    """The leader in front, the n - 1 followers in rows of ceil(sqrt(n - 1)) behind it, centred on its track."""
    off = [(0.0, 0.0, 0.0)]
    cols = max(1, math.ceil(math.sqrt(n - 1))) if n > 1 else 1
    for j in range(n - 1):
        row, col = divmod(j, cols)
        off.append((-(row + 1) * spacing, (col - (cols - 1) / 2) * spacing, 0.0))
    return np.array(off, float)


def formation(n: int, kind: str = "grid", spacing: float = MIN_SPACING_M) -> np.ndarray:
    """(n, 3) offsets of a "v" or "grid" formation; refuses n < 1 and a spacing under 1.5 m."""
    if n < 1:
        raise ValueError(f"a formation needs n >= 1 UAVs, got {n}")
    if spacing < MIN_SPACING_M:
        raise ValueError(f"spacing {spacing} m is under {MIN_SPACING_M} m")
    makers = {"v": v_formation, "grid": grid_formation}
    if kind not in makers:
        raise ValueError(f"formation kind {kind!r}: one of {', '.join(makers)}")
    return makers[kind](n, spacing)


def min_separation(off: np.ndarray) -> float:
    """Least distance between two slots (inf for one UAV)."""
    if len(off) < 2:
        return math.inf
    d = np.linalg.norm(off[:, None, :] - off[None, :, :], axis=-1)
    return float(d[np.triu_indices(len(off), 1)].min())
