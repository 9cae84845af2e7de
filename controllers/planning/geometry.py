"""Per-tick geometry the force and safety stages share: obstacle distances at p_ref, UAV pair distances.

`ObstacleGeometry` evaluates the exact surface distances and normals from every reference point to
the obstacles once per tick (`compiled_sdf.surface_distance`), behind a 10 Hz reach pre-filter: an obstacle
farther than `reach_keep` from every reference point neither repels (rho_e > rho0) nor binds the
safety filter's stopping limit for an approach speed up to 1.25 x cruise; a margin `reach_move`
covers the motion until the next filter (re-filtered at once if any reference point moved farther:
distances are 1-Lipschitz, so the filter stays exact). `PairGeometry` forms x_i - x_j and the squared
distances from the (filtered) measured positions. `DistanceQueries` answers the slow monitors'
nearest-surface queries.

The pair geometry and the reach filter's motion test are kernels here (`pair_geometry`, `moved_sq`);
the surface distances are the shapes' (sdf.py, compiled in compiled_sdf.py, and the grid's queries of
compiled_grid.py). On the engine "numpy" every one of them runs interpreted (its ``py_func``).
"""

from __future__ import annotations

import math

import numpy as np

from numba import njit

from . import compiled_grid, compiled_sdf
from .state import R_K, R_MIN_DIST2, R_NEAR, R_REFILTER, SLOW_EVERY, PlanState, Slot

REACH_MOVE_M = 1.0  # m, motion allowed between two reach pre-filters


class ObstacleGeometry:
    refilter = Slot(R_REFILTER, bool)  # the reach pre-filter runs at the next tick
    near = Slot(R_NEAR, bool)  # an obstacle within the repulsion's reach this tick

    def __init__(self, st: PlanState, packed: tuple | None = None) -> None:
        """packed: (kind, par, grid) of compiled_grid.packed_field (the compiled path; built if None)."""
        self.rec = st.rec
        cfg = st.config
        self.field = st.obstacles
        n = st.n
        self.compiled = st.compiled
        if packed is None and st.obstacles.count:
            packed = compiled_grid.packed_field(st.obstacles)
        self.kind, self.par, self.grid = packed if packed is not None else (*compiled_sdf.pack(st.obstacles), None)
        self.reach_d = np.zeros(st.obstacles.count)
        self.buf_a_all = np.zeros(n * st.obstacles.count)
        self.kernel = _Selection(self.kind, self.par, n, st.rec)
        self.surface_distance = st.kernel(compiled_sdf.surface_distance)
        self.nearest_over_points = st.kernel(compiled_grid.grid_nearest_over_points)
        self.select_in_reach = st.kernel(select_in_reach)
        self.repulsion_reach = cfg.rho0 + cfg.obstacle_margin  # m, surface distance where repulsion starts
        stop = cfg.obstacle_safe + cfg.stop_margin
        rt = cfg.brake_accel * cfg.reaction_time
        vcap = 1.25 * cfg.cruise_speed + rt
        self.reach_keep = max(self.repulsion_reach, stop + (vcap * vcap - rt**2) / (2.0 * cfg.brake_accel))
        self.x_filtered = np.zeros((n, 3))  # reference points at the last filter
        self.moved_sq = st.kernel(moved_sq)
        self.alloc(st)
        self.reset(st)

    def alloc(self, st: PlanState) -> None:
        """(n, k) scratch for the force and safety stages, sized to the selected obstacles."""
        k = self.kernel.k
        self.buf_a = self.buf_a_all[:st.n * k].reshape(st.n, k)

    def reset(self, st: PlanState) -> None:
        self.refilter = True
        self.near = False

    def update(self, st: PlanState) -> None:
        """st.dist, st.normal (None: nothing selected), st.dmin and `near` (repulsion acts) at p_ref."""
        st.dist = st.normal = None
        self.near = False
        if not self.field.count:
            return
        X = st.p_ref
        if self.refilter or st.tick % SLOW_EVERY == 0 or self._moved(X):
            self._filter(st, X)
        if self.kernel.k:
            ker = self.kernel
            st.dmin = self.surface_distance(X, ker.kind, ker.par, ker.cols, ker.dist, ker.normal)
            st.dist, st.normal = ker.dist, ker.normal
            self.near = st.dmin < self.repulsion_reach

    def _moved(self, X: np.ndarray) -> bool:
        """Has any reference point moved more than `REACH_MOVE_M` since the last filter?"""
        return self.moved_sq(X, self.x_filtered) > REACH_MOVE_M**2

    def _filter(self, st: PlanState, X: np.ndarray) -> None:
        reach = self.reach_keep + REACH_MOVE_M
        self.nearest_over_points(X, reach, self.kind, self.par, self.grid, self.reach_d)
        k = self.select_in_reach(self.reach_d, reach, self.kernel.cols_all, self.kernel.k)
        if k >= 0:
            self.kernel.k = k
            self.selected(st)
        self.x_filtered[:] = X
        self.refilter = False

    def selected(self, st: PlanState) -> None:
        """The views of the selection's arrays after its size kernel.k changed."""
        self.kernel.views()
        self.alloc(st)


@njit(cache=True)
def select_in_reach(nearest, reach, cols, k):
    """The obstacles nearer than reach (nearest (m,)) written to cols[:k'] if they are not the selection
    cols[:k] already; returns k' (-1: the selection is unchanged)."""
    m = 0
    same = True
    for j in range(nearest.shape[0]):
        if nearest[j] < reach:
            if m >= k or cols[m] != j:
                same = False
            m += 1
    if same and m == k:
        return -1
    m = 0
    for j in range(nearest.shape[0]):
        if nearest[j] < reach:
            cols[m] = j
            m += 1
    return m


class _Selection:
    """The selected columns and their output arrays for `compiled_sdf.surface_distance`: views of the
    first k of buffers sized for every obstacle, so that a new selection (`select_in_reach`) moves no
    memory."""

    k = Slot(R_K, int)  # obstacles selected

    def __init__(self, kind: np.ndarray, par: np.ndarray, n: int, rec: np.ndarray) -> None:
        self.kind, self.par, self.n, self.rec = kind, par, n, rec
        m = len(kind)
        self.cols_all = np.arange(m, dtype=np.int64)
        self.dist_all = np.zeros(n * m)
        self.normal_all = np.zeros(n * m * 3)
        self.k = m
        self.views()

    def views(self) -> None:
        n, k = self.n, self.k
        self.cols = self.cols_all[:k]
        self.dist = self.dist_all[:n * k].reshape(n, k)
        self.normal = self.normal_all[:n * k * 3].reshape(n, k, 3)


class PairGeometry:
    """st.pair_diff = x_i - x_j and st.pair_dist2 (diagonal + 1e9: never binds) from st.pos."""

    min_dist2 = Slot(R_MIN_DIST2)  # m^2, the least squared pair distance of this tick

    def __init__(self, st: PlanState) -> None:
        self.rec = st.rec
        self.min_dist2 = math.inf
        self.kernel = st.kernel(pair_geometry)

    def reset(self, st: PlanState) -> None:
        self.min_dist2 = math.inf

    def update(self, st: PlanState) -> None:
        if st.n > 1:
            self.min_dist2 = self.kernel(st.pos, st.pair_diff, st.pair_dist2)


@njit(cache=True)
def pair_geometry(pos, D, L2):
    """D = x_i - x_j, L2 = |D|^2 (the diagonal + 1e9); returns the smallest L2."""
    n = pos.shape[0]
    best = math.inf
    for i in range(n):
        for j in range(n):
            s = 0.0
            for c in range(3):
                d = pos[i, c] - pos[j, c]
                D[i, j, c] = d
                s += d * d
            if i == j:
                s += 1e9
            L2[i, j] = s
            if s < best:
                best = s
    return best


@njit(cache=True)
def moved_sq(X, x_filtered):
    """The largest squared distance any row of X moved from x_filtered."""
    best = 0.0
    for i in range(X.shape[0]):
        s = 0.0
        for c in range(3):
            d = X[i, c] - x_filtered[i, c]
            s += d * d
        best = max(best, s)
    return best


class DistanceQueries:
    """Nearest-surface distances of arbitrary point sets: the grid's ring search (compiled), or on the
    engine "numpy" the brute-force search of the same body interpreted (``compiled_sdf.min_distance``)."""

    def __init__(self, field, compiled: bool = False) -> None:
        self.field = field
        self.compiled = compiled and field.count > 0
        self.packed = None  # (kind, par, grid) of compiled_grid.packed_field for the compiled kernels
        if self.compiled:
            self.kind, self.par, self.grid = self.packed = compiled_grid.packed_field(field)
        else:
            self.kind, self.par = compiled_sdf.pack(field)

    def min_dist(self, pts: np.ndarray) -> np.ndarray:
        """(m, 3) -> (m,) m (+inf without obstacles)."""
        p = np.ascontiguousarray(pts, dtype=float)
        out = np.full(p.shape[0], np.inf)
        if self.compiled:
            compiled_grid.grid_min_distance(p, self.kind, self.par, self.grid, out)
        elif self.field.count:
            compiled_sdf.min_distance.py_func(p, self.kind, self.par, out)
        return out
