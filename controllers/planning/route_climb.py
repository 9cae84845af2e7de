"""The route over obstacles lower than the ceiling: a 2.5D cost on a height map (engineered).

`plan_route` (route.py) searches the plane of the flight band: an obstacle that reaches into the
band blocks, however low it is. A 3 m wall across the route of a swarm at 2 m is then flown round
(1.9 x the straight distance for a 40 m wall) although climbing 2 m would do. Here the grid's
blocked cells get the altitude `z_need` at which the air above them keeps `inflation` from every
surface (searched up to `ceiling` in `Z_STEP_M` steps; a cell that needs more stays blocked), the
free cells the band's altitude, and Dijkstra runs on the same 8-connected grid with the cost of
route.py plus `cruise / climb_rate` per metre climbed and `cruise / descent_rate` per metre
descended (a metre of climb costs the time of that many metres of level flight). Cells over an
obstacle cost the most of route.py's clearance factor (1 + weight: they keep only `inflation`).
If the cheapest path never leaves the band, the flat route is kept as it is (`None`). Otherwise
the path is shortcut as in route.py, resampled, and given an altitude profile: at each point at
least `z_need` of its cell and the 8 round it, reached by a climb no steeper than
climb_rate / cruise before it and left by a descent no steeper than descent_rate / cruise after it
(a backward and a forward pass), then reduced to the points where the slope changes.

NumPy/SciPy only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math

import numpy as np

from .obstacles import ObstacleField
from .route import (Route, RouteParams, _bounds, _grid_graph, _shortcut, clearance_grid,
                    clearance_grid_points, exact_query, grid_path, open_ends, polyline_clearance)

Z_STEP_M = 0.25  # m, altitude steps of the height map
PROFILE_STEP_M = 0.25  # m, resampling of the climbing route before its altitude profile
MAX_CELLS = 4_000_000  # the height map is not built on a larger grid (the flat route is kept)


def obstacle_tops(field: ObstacleField) -> np.ndarray:
    """(k,) m, the top of every obstacle (cylinders, boxes, spheres)."""
    cyl, box, sph = field.cylinders, field.boxes, field.spheres
    return np.concatenate([cyl[:, 3], box[:, 2] + box[:, 5], sph[:, 2] + sph[:, 3]])


def plan_climbing_route(field: ObstacleField, start: np.ndarray, goal: np.ndarray, params: RouteParams,
                        ceiling: float, cruise: float, climb_rate: float, descent_rate: float,
                        compiled: bool = False) -> Route | None:
    """A route that climbs over obstacles when that is cheaper (module docstring), or None."""
    start = np.asarray(start, dtype=float).reshape(3)
    goal = np.asarray(goal, dtype=float).reshape(3)
    z_band = max(start[2], goal[2])
    if field.count == 0 or not (obstacle_tops(field) + params.inflation <= ceiling).any():
        return None  # nothing can be flown over below the ceiling
    query = exact_query(field, compiled)
    zlo, zhi = min(start[2], goal[2]) - params.band, z_band + params.band
    zs = np.linspace(zlo, zhi, max(2, int(math.ceil((zhi - zlo) / 0.5)) + 1))
    lo, hi = _bounds(field, start, goal, params.pad)
    lo = np.floor((lo - start[:2]) / params.cell) * params.cell + start[:2]
    if (hi[0] - lo[0]) * (hi[1] - lo[1]) / params.cell**2 > MAX_CELLS:
        return None
    grid = clearance_grid(field, lo, hi, zs, params.cell, compiled)
    c = grid.c
    usable = c >= params.inflation
    z_need = np.full(c.shape, z_band)
    blocked = np.flatnonzero(~usable.ravel())
    xy = grid.centre(np.stack(np.unravel_index(blocked, c.shape), axis=1))
    need = np.full(len(blocked), np.inf)
    clear_above = np.ones(len(blocked), dtype=bool)  # clear at every level from the ceiling down to z
    for z in np.arange(z_band + Z_STEP_M, ceiling + 1e-9, Z_STEP_M)[::-1]:
        clear_above &= query(np.column_stack([xy, np.full(len(xy), z)])) >= params.inflation
        need = np.where(clear_above, z, need)
    over = np.isfinite(need)
    if not over.any():
        return None
    z_need.ravel()[blocked[over]] = need[over]
    usable.ravel()[blocked[over]] = True
    ij_s, ij_g = grid.index(start[None])[0], grid.index(goal[None])[0]
    open_ends(usable, c, (ij_s, ij_g), params)
    factor = 1.0 + params.weight * np.clip((params.prefer - c) / params.prefer, 0.0, None)
    factor[z_need > z_band] = 1.0 + params.weight
    graph = _grid_graph(factor, usable, params.cell, z_need, cruise / climb_rate, cruise / descent_rate)
    ny = c.shape[1]
    s_id, g_id = int(ij_s[0] * ny + ij_s[1]), int(ij_g[0] * ny + ij_g[1])
    ids = grid_path(graph, s_id, g_id)
    if ids is None:
        return None
    cells = np.stack([np.array(ids) // ny, np.array(ids) % ny], axis=1)
    if not (z_need[tuple(cells.T)] > z_band).any():
        return None  # the cheapest way stays in the band: the flat route
    path = grid.centre(cells)
    path[0], path[-1] = start[:2], goal[:2]
    keep = _shortcut(grid, path, params.prefer, params.inflation,
                     lambda q: clearance_grid_points(field, q, zs, query) if len(q) else np.zeros(0))
    pts = altitude_profile(path[keep], grid, z_need, start, goal, climb_rate / cruise, descent_rate / cruise)
    return Route(pts, polyline_clearance(field, pts, query=query), False, True)


def altitude_profile(xy: np.ndarray, grid, z_need: np.ndarray, start: np.ndarray, goal: np.ndarray,
                     up_slope: float, down_slope: float) -> np.ndarray:
    """(m, 3) waypoints over the polyline xy (k, 2): the slope-limited altitude (module docstring)."""
    z_band = max(start[2], goal[2])
    seg = np.diff(xy, axis=0)
    ln = np.linalg.norm(seg, axis=1)
    pts = [xy[:1]]
    for a, d, L in zip(xy[:-1], seg, ln):
        k = max(1, int(math.ceil(L / PROFILE_STEP_M)))
        pts.append(a + np.linspace(0.0, 1.0, k + 1)[1:, None] * d)
    p = np.vstack(pts)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    base = start[2] + (goal[2] - start[2]) * s / max(s[-1], 1e-9)
    ij = grid.index(p)
    need = np.zeros(len(p))
    for dx in (-1, 0, 1):  # the cell and the 8 round it (a line between cell centres)
        for dy in (-1, 0, 1):
            q = np.clip(ij + [dx, dy], 0, np.array(z_need.shape) - 1)
            need = np.maximum(need, z_need[q[:, 0], q[:, 1]])
    z = np.where(need > z_band, np.maximum(base, need), base)
    for i in range(len(z) - 2, -1, -1):  # climb before: no steeper than up_slope
        z[i] = max(z[i], z[i + 1] - up_slope * (s[i + 1] - s[i]))
    for i in range(1, len(z)):  # descend after: no steeper than down_slope
        z[i] = max(z[i], z[i - 1] - down_slope * (s[i] - s[i - 1]))
    z[0], z[-1] = start[2], goal[2]
    out = np.column_stack([p, z])
    slope = np.diff(z) / np.maximum(np.diff(s), 1e-9)
    turn = np.ones(len(out), dtype=bool)
    turn[1:-1] = np.abs(np.diff(slope)) > 1e-9
    turn[np.isin(np.arange(len(out)), np.searchsorted(s, np.concatenate([[0.0], np.cumsum(ln)])))] = True
    return out[turn]
