"""Coarse global route for the leader: Dijkstra on a clearance grid, then line-of-sight shortcuts.

The APF is local: a concave obstacle (a U open toward the swarm) or a long wall whose only gap is
off the straight line holds it in a local minimum that no local rule is sure to leave. This module
looks at the whole obstacle field once, before the flight, and gives the leader a polyline of
waypoints from its start to its goal; `RouteFollower` turns it into a moving intermediate goal
for the attractive field (the field still does the local avoidance and the formation).

Grid (2.5D): square cells of `cell` m over a corridor round the start-goal line (`corridors`: half
the start-goal distance each side, at least `pad`, clipped to the obstacles' footprints padded), its
width doubled while no route is found in it, up to the whole field or the memory budget's grid
(budget.py; far obstacles never size the grid). Each cell's clearance is the exact surface distance
(`ObstacleField.min_distance`, the same numbers as the planner's repulsion) at the cell centre, the
least over a few altitudes spanning the flight band (start and goal altitude +- `band`): an obstacle
entirely above or below the band does not block. A cell is free when its clearance is at least
`inflation` (the obstacle safe distance plus the airframe margin). Clearances are kept up to `prefer` plus
two cells (above it a cell holds that cap): every decision below reads them against `prefer` or less,
and a bilinear sample's corners lie within a cell's diagonal of each other, so none changes; each
obstacle is then evaluated on the cells within the cap of it only (compiled_route_search.py).

Search: Dijkstra (compiled_route_search.shortest_paths: SciPy's `csgraph.dijkstra`, bit for bit) over
the 8-connected free cells. An edge costs its length times 1 + `weight` * max(0, prefer - c) / prefer,
c the clearance of the cell it enters: the route keeps away from surfaces where it can (centred in a
corridor, `prefer` m from a wall's corner when there is room) and squeezes to `inflation` only where
it must. The start and goal cells are always usable (the goal may stand nearer a surface than
`inflation`); cells nearer than `hard` are never entered.

Shortcuts: from each kept vertex, the farthest later grid vertex whose straight segment keeps at
least min(prefer, the least clearance of the grid path it replaces) - `cell`/2 (sampled on the
grid, bilinear); so the shortcut never passes nearer a surface than the grid path did. The result
is then checked with the exact distances (`Route.clearance`).

NumPy, SciPy and numba (the grid, the graph and the shortcuts' grid test are compiled:
compiled_route_search.py): flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import compiled_grid, compiled_route_search
from .compiled_sdf import pack
from .budget import BYTES_PER_CELL, budget_bytes, corridor, corridor_margin, grid_cells
from .obstacles import ObstacleField

_CHUNK = 20000  # grid points per exact-distance query (bounds the (n, k, 3) normal array)
_SAMPLE_STEP = 0.1  # m, spacing of the exact clearance samples along the final polyline


@dataclass(frozen=True)
class RouteParams:
    """Grid and cost parameters of the route search (metres)."""

    cell: float = 0.25  # grid cell size
    inflation: float = 0.9  # free cells keep this clearance: obstacle safe distance 0.5 + airframe margin 0.4
    hard: float = 0.5  # cells nearer a surface than this are never entered, not even near start or goal
    prefer: float = 3.0  # clearance the route keeps where there is room
    weight: float = 1.0  # cost of flying at clearance `inflation` instead of `prefer`, per metre, relative
    band: float = 0.5  # altitude half-band checked around the start and goal altitudes
    pad: float = 6.0  # grid extends this far beyond the start, the goal and the obstacles

    def __post_init__(self) -> None:
        for name in ("cell", "inflation", "prefer", "pad"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"route {name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.hard <= self.inflation <= self.prefer:
            raise ValueError("route parameters need 0 <= hard <= inflation <= prefer")
        if self.weight < 0.0 or self.band < 0.0:
            raise ValueError("route weight and band must be >= 0")


@dataclass(frozen=True, eq=False)
class Route:
    """A polyline from start to goal; `direct` when the straight line already keeps `prefer`."""

    waypoints: np.ndarray  # (m, 3) m, waypoints[0] = start, waypoints[-1] = goal
    clearance: float  # m, least exact clearance along the polyline (excluding the first and last metre)
    direct: bool  # no detour: the straight start-goal segment is clear
    found: bool  # False: no free path on the grid; waypoints is the straight line

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum())


@dataclass(frozen=True, eq=False)
class ClearanceGrid:
    """Cell-centre clearances over a rectangle: c[ix, iy] at (x0 + ix cell, y0 + iy cell)."""

    x0: float
    y0: float
    cell: float
    c: np.ndarray  # (nx, ny) m

    def index(self, xy: np.ndarray) -> np.ndarray:
        """(m, 2) m -> (m, 2) nearest cell indices, clipped into the grid."""
        ij = np.rint((np.asarray(xy)[..., :2] - [self.x0, self.y0]) / self.cell).astype(int)
        return np.clip(ij, 0, np.array(self.c.shape) - 1)

    def centre(self, ij: np.ndarray) -> np.ndarray:
        return np.asarray(ij) * self.cell + [self.x0, self.y0]

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """(m, 2) m -> (m,) bilinear clearance (edge cells repeated outside; compiled_route_search.bilinear)."""
        xy = np.ascontiguousarray(np.asarray(xy, dtype=float)[..., :2].reshape(-1, 2))
        out = np.empty(len(xy))
        compiled_route_search.bilinear_many(self.c, self.x0, self.y0, self.cell, xy, out)
        return out


def exact_query(field: ObstacleField, compiled: bool) -> Callable[[np.ndarray], np.ndarray]:
    """The field's exact nearest-surface query (m, 3) -> (m,): `ObstacleField.min_distance` (every
    obstacle per point, the one body of sdf.py) or the obstacle grid's compiled query (compiled_grid.py;
    the same values, bit for bit, in O(1) per point)."""
    if not compiled or field.count == 0:
        return field.min_distance
    kind, par, grid = compiled_grid.packed_field(field)

    def query(pts: np.ndarray) -> np.ndarray:
        out = np.empty(len(pts))
        compiled_grid.grid_min_distance(np.ascontiguousarray(pts, dtype=float), kind, par, grid, out)
        return out

    return query


def clearance_grid(field: ObstacleField, lo: np.ndarray, hi: np.ndarray, zs: np.ndarray,
                   cell: float, compiled: bool = False, cap: float | None = None) -> ClearanceGrid:
    """Exact least clearance over altitudes zs at the centres of cells covering [lo, hi] (xy, m).

    cap: None, exact everywhere; a distance, min(exact, cap) (compiled_route_search.capped_clearance:
    each obstacle on the cells within cap of it only). The search's decisions never look above
    `prefer` + cell sqrt 2 (`_route_in`), so a cap above that changes none of them."""
    nx = int(math.ceil((hi[0] - lo[0]) / cell)) + 1
    ny = int(math.ceil((hi[1] - lo[1]) / cell)) + 1
    prisms, others = _split_prisms(field, float(zs.min()), float(zs.max()))
    if cap is not None:
        c = np.full((nx, ny), float(cap))
        for part, layers in ((prisms, zs[:1]), (others, zs)):
            if part.count:
                kind, par = pack(part)
                flo, fhi = compiled_grid.footprints(kind, par)
                compiled_route_search.capped_clearance(float(lo[0]), float(lo[1]), float(cell),
                                                       np.ascontiguousarray(layers, dtype=float), kind, par,
                                                       flo, fhi, float(cap), c)
        return ClearanceGrid(float(lo[0]), float(lo[1]), cell, c)
    gx, gy = np.meshgrid(lo[0] + cell * np.arange(nx), lo[1] + cell * np.arange(ny), indexing="ij")
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    c = np.full(len(xy), np.inf)
    # a prism spanning the band has the same distance at every altitude in it: one layer suffices
    for part, layers in ((prisms, zs[:1]), (others, zs)):
        if part.count == 0:
            continue
        query = exact_query(part, compiled)
        for z in layers:
            pts = np.column_stack([xy, np.full(len(xy), z)])
            for a in range(0, len(pts), _CHUNK):
                d = query(pts[a:a + _CHUNK])
                np.minimum(c[a:a + _CHUNK], d, out=c[a:a + _CHUNK])
    return ClearanceGrid(float(lo[0]), float(lo[1]), cell, c.reshape(nx, ny))


def clearance_grid_points(field: ObstacleField, xy: np.ndarray, zs: np.ndarray, query=None) -> np.ndarray:
    """Exact least clearance over altitudes zs at points xy (k, 2) m -> (k,) m."""
    query = query or field.min_distance
    c = np.full(len(xy), np.inf)
    for z in zs:
        np.minimum(c, query(np.column_stack([xy, np.full(len(xy), z)])), out=c)
    return c


def _split_prisms(field: ObstacleField, zlo: float, zhi: float) -> tuple[ObstacleField, ObstacleField]:
    """(vertical prisms spanning [zlo, zhi], everything else) as two fields."""
    cyl, box = field.cylinders, field.boxes
    tall_c = cyl[:, 3] > zhi  # columns stand on the ground; taller than the band
    tall_b = (box[:, 2] - box[:, 5] < zlo) & (box[:, 2] + box[:, 5] > zhi)
    empty = np.zeros((0, 4))

    def sub(c: np.ndarray, b: np.ndarray, s: np.ndarray) -> ObstacleField:
        return ObstacleField(c, b, s, tuple(f"o{i}" for i in range(len(c) + len(b) + len(s))))

    return (sub(cyl[tall_c], box[tall_b], empty), sub(cyl[~tall_c], box[~tall_b], field.spheres))


def _bounds(field: ObstacleField, start: np.ndarray, goal: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """xy rectangle covering start, goal and every obstacle footprint, padded by `pad`."""
    pts = [start[:2], goal[:2]]
    cyl, box, sph = field.cylinders, field.boxes, field.spheres
    if len(cyl):
        pts += [cyl[:, :2] - cyl[:, 2:3], cyl[:, :2] + cyl[:, 2:3]]
    if len(box):
        r = np.linalg.norm(box[:, 3:5], axis=1, keepdims=True)  # covers any yaw
        pts += [box[:, :2] - r, box[:, :2] + r]
    if len(sph):
        pts += [sph[:, :2] - sph[:, 3:4], sph[:, :2] + sph[:, 3:4]]
    allp = np.vstack([np.atleast_2d(p) for p in pts])
    return allp.min(axis=0) - pad, allp.max(axis=0) + pad


def corridors(field: ObstacleField, start: np.ndarray, goal: np.ndarray, params: RouteParams,
              max_cells: int | None = None):
    """The rectangles (lo, hi) the route is searched on, smallest first: the start-goal box grown by
    `corridor_margin`, doubled each time the route is not found in it, each clipped to the box of the
    obstacles, the start and the goal grown by `pad` (the old whole-field grid, which the last one is);
    lo puts the start on a cell centre. Stops before a grid of more than `max_cells` cells."""
    a, b = start[:2], goal[:2]
    full_lo, full_hi = _bounds(field, start, goal, params.pad)
    margin = corridor_margin(start, goal, params.pad)
    while True:
        lo, hi = (np.array(v) for v in corridor(a, b, margin, full_lo, full_hi, params.cell))
        if max_cells is not None and grid_cells(lo, hi, params.cell) > max_cells:
            return
        yield lo, hi
        if np.all(lo <= full_lo) and np.all(hi >= full_hi):
            return
        margin *= 2.0


def _segment_clearance(field: ObstacleField, a: np.ndarray, b: np.ndarray, step: float) -> np.ndarray:
    """Exact clearances at points every <= step along a -> b (both ends included)."""
    k = max(2, int(math.ceil(float(np.linalg.norm(b - a)) / step)) + 1)
    s = np.linspace(0.0, 1.0, k)[:, None]
    return field.min_distance(a + s * (b - a))


def polyline_clearance(field: ObstacleField, pts: np.ndarray, skip_ends: float = 1.0, query=None) -> float:
    """Least exact clearance along a polyline (m), ignoring `skip_ends` m at either end; inf if none."""
    if field.count == 0:
        return math.inf
    seg = [(a, b) for a, b in zip(pts[:-1], pts[1:])]
    samples = np.vstack([a + np.linspace(0.0, 1.0, max(2, int(np.linalg.norm(b - a) / _SAMPLE_STEP) + 1))[:, None]
                         * (b - a) for a, b in seg])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(samples, axis=0), axis=1))])
    keep = (s >= skip_ends) & (s <= s[-1] - skip_ends)
    if not keep.any():
        return math.inf
    return float((query or field.min_distance)(samples[keep]).min())


def _grid_graph(cost_cell: np.ndarray, usable: np.ndarray, cell: float, z_need: np.ndarray | None = None,
                up: float = 0.0, down: float = 0.0):
    """8-connected graph over usable cells (no diagonal between two blocked cells) as CSR arrays (indptr,
    indices, data), rows and columns by cell id; an edge costs its length x the entered cell's factor,
    plus (the 2.5D cost of route_climb.py) `up` per metre the altitude `z_need` rises into the entered
    cell and `down` per metre it falls (compiled_route_search.grid_graph_csr)."""
    climb = z_need is not None
    z = np.ascontiguousarray(z_need if climb else cost_cell, dtype=float)
    return compiled_route_search.grid_graph_csr(
        np.ascontiguousarray(cost_cell, dtype=float), np.ascontiguousarray(usable, dtype=np.bool_), float(cell), z,
        float(up), float(down), climb)


def grid_path(graph, s_id: int, g_id: int) -> list[int] | None:
    """The cell ids of the cheapest path s_id -> g_id over `_grid_graph`'s graph (Dijkstra,
    compiled_route_search.shortest_paths), or None when the goal cannot be reached."""
    dist, pred = compiled_route_search.shortest_paths(*graph, s_id)
    if not math.isfinite(dist[g_id]):
        return None
    ids = [g_id]
    while ids[-1] != s_id:
        ids.append(int(pred[ids[-1]]))
    ids.reverse()
    return ids


def _shortcut(grid: ClearanceGrid, path: np.ndarray, prefer: float, inflation: float, exact) -> list[int]:
    """Indices of the kept vertices of the grid path (m, 2) after greedy line-of-sight shortcuts.

    A shortcut i -> j must keep need = min(prefer, least grid clearance of path[i..j]) less half a
    cell on the grid (bilinear, cheap), then on the exact distances `exact(points (k, 2)) -> (k,)`
    too, and never less than `inflation` there (where the grid path itself kept it).
    """
    path = np.ascontiguousarray(path, dtype=float)
    c_path = np.ascontiguousarray(grid.c[tuple(grid.index(path).T)])
    keep = [0]
    i, m = 0, len(path)
    while i < m - 1:
        j_best, j_hi = i + 1, m - 1
        while j_hi > i + 1:  # the grid's test compiled (farthest first), the exact one here
            j, need, k = compiled_route_search.shortcut_candidate(grid.c, grid.x0, grid.y0, grid.cell, path, c_path,
                                                                  float(prefer), i, j_hi)
            if j < 0:
                break
            a, b = path[i], path[j]
            seg = a + np.linspace(0.0, 1.0, k)[1:-1, None] * (b - a)
            # exact: `need` less half a cell (the grid's own resolution), never below `inflation`
            if exact(seg).min() >= max(need - 0.5 * grid.cell, min(need, inflation)):
                j_best = j
                break
            j_hi = j - 1
        keep.append(j_best)
        i = j_best
    return keep


def plan_route(field: ObstacleField, start: np.ndarray, goal: np.ndarray,
               params: RouteParams = RouteParams(), compiled: bool = False,
               max_cells: int | None = None) -> Route:
    """The leader's route from start to goal (3,) m through `field`; see the module docstring.
    compiled: the exact distances from the obstacle grid's compiled query (the same values).
    max_cells: the largest grid searched (`corridors`; None: the memory budget's, budget.py)."""
    start = np.asarray(start, dtype=float).reshape(3)
    goal = np.asarray(goal, dtype=float).reshape(3)
    straight = np.stack([start, goal])
    if field.count == 0:
        return Route(straight, math.inf, True, True)
    query = exact_query(field, compiled)
    direct_c = polyline_clearance(field, straight, query=query)
    if direct_c >= params.prefer:
        return Route(straight, direct_c, True, True)
    zlo, zhi = min(start[2], goal[2]) - params.band, max(start[2], goal[2]) + params.band
    zs = np.linspace(zlo, zhi, max(2, int(math.ceil((zhi - zlo) / 0.5)) + 1))
    route = Route(straight, direct_c, direct_c >= params.inflation, False)
    if max_cells is None:
        max_cells = budget_bytes() // BYTES_PER_CELL
    for lo, hi in corridors(field, start, goal, params, max_cells):
        route = _route_in(field, start, goal, params, compiled, query, direct_c, zs, lo, hi)
        if route.found:
            break
    return route


def open_ends(usable: np.ndarray, c: np.ndarray, ends, params: RouteParams) -> None:
    """Make the start and goal cells reachable in `usable` (in place): they may stand nearer a surface than
    `inflation`, so the route may leave and reach them through nearby cells that still keep `hard`."""
    r = int(math.ceil(params.inflation / params.cell)) + 1
    for ij in ends:
        near = np.zeros_like(usable)
        near[max(0, ij[0] - r):ij[0] + r + 1, max(0, ij[1] - r):ij[1] + r + 1] = True
        usable |= near & (c >= params.hard)
        usable[ij[0], ij[1]] = True


def _route_in(field: ObstacleField, start: np.ndarray, goal: np.ndarray, params: RouteParams, compiled: bool,
              query, direct_c: float, zs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Route:
    """The route searched on the grid over the rectangle [lo, hi] (xy, m; lo has the start on a cell centre)."""
    straight = np.stack([start, goal])
    # capped two cells above `prefer`: the cost, the free cells and the shortcuts' tests are the same
    grid = clearance_grid(field, lo, hi, zs, params.cell, compiled, cap=params.prefer + 2.0 * params.cell)
    c = grid.c
    ij_s, ij_g = grid.index(start[None])[0], grid.index(goal[None])[0]
    usable = c >= params.inflation
    open_ends(usable, c, (ij_s, ij_g), params)
    factor = 1.0 + params.weight * np.clip((params.prefer - c) / params.prefer, 0.0, None)
    graph = _grid_graph(factor, usable, params.cell)
    ny = c.shape[1]
    s_id, g_id = int(ij_s[0] * ny + ij_s[1]), int(ij_g[0] * ny + ij_g[1])
    ids = grid_path(graph, s_id, g_id)
    if ids is None:
        return Route(straight, direct_c, direct_c >= params.inflation, False)
    cells = np.stack([np.array(ids) // ny, np.array(ids) % ny], axis=1)
    path = grid.centre(cells)
    path[0], path[-1] = start[:2], goal[:2]
    keep = _shortcut(grid, path, params.prefer, params.inflation,
                     lambda q: clearance_grid_points(field, q, zs, query) if len(q) else np.zeros(0))
    xy = path[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    z = start[2] + (goal[2] - start[2]) * s / max(s[-1], 1e-9)  # altitude: linear in arc length
    pts = np.column_stack([xy, z])
    return Route(pts, polyline_clearance(field, pts, query=query), len(pts) == 2, True)
