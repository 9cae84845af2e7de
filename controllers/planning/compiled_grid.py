"""A uniform xy grid over the obstacles: exact nearest-surface queries that cost O(1) per point.

Built once per field (`ObstacleGrid`, NumPy): every obstacle is listed in each cell its xy bounding
box overlaps (cylinder and sphere: centre +- r; yawed box: the box's rotated corners), in CSR form
(``start`` (cells + 1,), ``items``). The queries (numba, calling sdf.py's `sdf_one`) give exactly
what the brute-force kernels of compiled_sdf.py give (tests/test_planner_compiled.py compares them on
random fields):

- `grid_min_distance`: per point, rings of cells round the point's cell, nearest first; it stops
  once the best distance found is no more than the xy distance from the point to any cell not yet
  searched (a surface's 3D distance is at least its footprint's xy distance, and an obstacle outside
  the searched block has its whole bounding box there).
- `grid_nearest_over_points`: per obstacle, its least distance to any of the points, for the
  obstacles whose bounding box lies within `reach` of the points' bounding box (the planner's reach
  pre-filter: the others are further than `reach` from every point and get +inf).

NumPy and numba only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit

from .compiled_sdf import BOX, pack, sdf_one

GRID_MIN_OBSTACLES = 48  # below this one cell holds every obstacle (a brute-force search)
TARGET_PER_CELL = 1.0  # obstacles per cell the cell size aims at


def packed_field(field) -> tuple:
    """(kind, par, grid) of a field with obstacles: the arguments of the compiled distance queries."""
    kind, par = pack(field)
    return kind, par, ObstacleGrid(kind, par).params


@lru_cache(maxsize=8)
def _packed_cached(field) -> tuple:
    return packed_field(field)


def nearest_surface(field, points: np.ndarray) -> np.ndarray:
    """(m, 3) -> (m,) m: `ObstacleField.min_distance` (the same values, bit for bit; +inf without
    obstacles) in O(1) per point rather than O(k): for whole flight logs."""
    p = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
    if field.count == 0:
        return np.full(len(p), np.inf)
    kind, par, grid = _packed_cached(field)
    out = np.empty(len(p))
    grid_min_distance(p, kind, par, grid, out)
    return out


class ObstacleGrid:
    """The grid's arrays for one packed field (kind, par from compiled_sdf.pack)."""

    def __init__(self, kind: np.ndarray, par: np.ndarray) -> None:
        lo, hi = footprints(kind, par)
        self.origin = lo.min(axis=0)
        span = np.maximum(hi.max(axis=0) - self.origin, 1e-6)
        size = np.maximum(hi - lo, 1e-6)
        if len(kind) < GRID_MIN_OBSTACLES:
            cell = float(span.max()) * 1.001  # one cell
        else:
            cell = max(float(np.sqrt(span[0] * span[1] * TARGET_PER_CELL / len(kind))), float(np.median(size)), 0.5)
        self.cell = cell
        self.shape = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
        c_lo = np.clip(((lo - self.origin) / cell).astype(np.int64), 0, self.shape - 1)
        c_hi = np.clip(((hi - self.origin) / cell).astype(np.int64), 0, self.shape - 1)
        lists: list[list[int]] = [[] for _ in range(int(self.shape[0] * self.shape[1]))]
        for j in range(len(kind)):
            for ix in range(c_lo[j, 0], c_hi[j, 0] + 1):
                for iy in range(c_lo[j, 1], c_hi[j, 1] + 1):
                    lists[ix * self.shape[1] + iy].append(j)
        self.start = np.zeros(len(lists) + 1, dtype=np.int64)
        self.start[1:] = np.cumsum([len(x) for x in lists])
        self.items = np.array([j for x in lists for j in x], dtype=np.int64)
        self.lo, self.hi = lo, hi
        self.stamp = np.zeros(len(kind) + 1, dtype=np.int64)  # per-query dedupe marks; [-1]: the query count
        # the kernels' `grid` argument
        self.params = (self.origin, float(cell), int(self.shape[0]), int(self.shape[1]), self.start, self.items,
                       self.stamp)


def footprints(kind: np.ndarray, par: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(k, 2) xy lower and upper corners of each obstacle's bounding box."""
    half = np.zeros((len(kind), 2))
    centre = par[:, :2].copy()
    box = kind == BOX
    r = np.where(box, 0.0, np.where(kind == 0, par[:, 2], par[:, 3]))
    half[:] = r[:, None]
    cs, sn = np.abs(par[box, 6]), np.abs(par[box, 7])
    half[box, 0] = cs * par[box, 3] + sn * par[box, 4]
    half[box, 1] = sn * par[box, 3] + cs * par[box, 4]
    return centre - half, centre + half


@njit(cache=True, inline="always")
def _cell_of(v, origin, cell, n):
    i = int(math.floor((v - origin) / cell))
    return min(max(i, 0), n - 1)


@njit(cache=True)
def point_min_distance(px, py, pz, kind, par, grid):
    """Exact distance from one point to the nearest surface (as compiled_sdf.min_distance), by rings."""
    origin, cell, nx, ny, start, items, stamp = grid
    stamp[-1] += 1  # the last slot counts the queries: this query's dedupe mark
    mark = stamp[-1]
    cx = _cell_of(px, origin[0], cell, nx)
    cy = _cell_of(py, origin[1], cell, ny)
    best = math.inf
    r = 0
    while True:
        x0, x1, y0, y1 = cx - r, cx + r, cy - r, cy + r
        for ix in range(max(x0, 0), min(x1, nx - 1) + 1):
            edge_x = ix == x0 or ix == x1
            for iy in range(max(y0, 0), min(y1, ny - 1) + 1):
                if not edge_x and iy != y0 and iy != y1:
                    continue  # inside the ring: searched before
                c = ix * ny + iy
                for q in range(start[c], start[c + 1]):
                    j = items[q]
                    if stamp[j] != mark:
                        stamp[j] = mark
                        best = min(best, sdf_one(px, py, pz, kind[j], par[j])[0])
        # xy distance from the point to the nearest cell outside the searched block (+inf: none left)
        lb = math.inf
        if x0 > 0:
            lb = min(lb, max(px - (origin[0] + x0 * cell), 0.0))
        if x1 < nx - 1:
            lb = min(lb, max(origin[0] + (x1 + 1) * cell - px, 0.0))
        if y0 > 0:
            lb = min(lb, max(py - (origin[1] + y0 * cell), 0.0))
        if y1 < ny - 1:
            lb = min(lb, max(origin[1] + (y1 + 1) * cell - py, 0.0))
        if best <= lb or lb == math.inf:
            return best
        r += 1


@njit(cache=True)
def grid_min_distance(p, kind, par, grid, out):
    """out (m,) = exact distance from each point p (m, 3) to the nearest surface."""
    for i in range(p.shape[0]):
        out[i] = point_min_distance(p[i, 0], p[i, 1], p[i, 2], kind, par, grid)


@njit(cache=True)
def grid_nearest_over_points(p, reach, kind, par, grid, out):
    """out (k,) = each obstacle's least distance to the points p (n, 3); +inf where it is certainly > reach."""
    origin, cell, nx, ny, start, items, stamp = grid
    out[:] = math.inf
    xlo, xhi, ylo, yhi = math.inf, -math.inf, math.inf, -math.inf
    for i in range(p.shape[0]):
        xlo, xhi = min(xlo, p[i, 0]), max(xhi, p[i, 0])
        ylo, yhi = min(ylo, p[i, 1]), max(yhi, p[i, 1])
    x0 = _cell_of(xlo - reach, origin[0], cell, nx)
    x1 = _cell_of(xhi + reach, origin[0], cell, nx)
    y0 = _cell_of(ylo - reach, origin[1], cell, ny)
    y1 = _cell_of(yhi + reach, origin[1], cell, ny)
    stamp[-1] += 1
    mark = stamp[-1]
    for ix in range(x0, x1 + 1):
        for iy in range(y0, y1 + 1):
            c = ix * ny + iy
            for q in range(start[c], start[c + 1]):
                j = items[q]
                if stamp[j] == mark:
                    continue
                stamp[j] = mark
                best = math.inf
                for i in range(p.shape[0]):
                    best = min(best, sdf_one(p[i, 0], p[i, 1], p[i, 2], kind[j], par[j])[0])
                out[j] = best
