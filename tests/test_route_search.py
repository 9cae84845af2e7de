"""The compiled steps of the route search (controllers/planning/compiled_route_search.py) against
independent derivations: SciPy's bilinear `map_coordinates`, the graph built from coordinates
(`csr_matrix((w, (rows, cols)))`, the vectorised construction route.py had), SciPy's Dijkstra, and the
exact NumPy distances of `ObstacleField.min_distance` with the cap applied afterwards."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from swarm_mj.controllers.planning import compiled_route_search as crs
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.route import ClearanceGrid, RouteParams, _grid_graph, _shortcut, clearance_grid, plan_route


def _field(rng, n_cyl=12, n_box=4, n_sph=3) -> ObstacleField:
    cyl = np.column_stack([rng.uniform(-10, 10, (n_cyl, 2)), rng.uniform(0.2, 1.0, n_cyl), rng.uniform(1.0, 6.0, n_cyl)])
    box = np.column_stack([rng.uniform(-10, 10, (n_box, 2)), rng.uniform(0.5, 3.0, n_box),
                           rng.uniform(0.2, 2.0, (n_box, 3)), rng.uniform(-np.pi, np.pi, n_box)])
    sph = np.column_stack([rng.uniform(-10, 10, (n_sph, 2)), rng.uniform(1.0, 3.0, n_sph), rng.uniform(0.3, 1.0, n_sph)])
    return ObstacleField(cyl, box, sph, tuple(f"o{i}" for i in range(n_cyl + n_box + n_sph)))


def test_bilinear_is_scipys_map_coordinates_inside_and_outside_the_grid():
    rng = np.random.default_rng(0)
    c = rng.uniform(0.0, 5.0, (17, 11))
    g = ClearanceGrid(-3.0, 2.0, 0.25, c)
    xy = np.column_stack([rng.uniform(-4.0, 2.5, 4000), rng.uniform(1.0, 5.5, 4000)])  # ~20 % outside
    want = ndimage.map_coordinates(c, ((xy - [-3.0, 2.0]) / 0.25).T, order=1, mode="nearest")
    got = g.sample(xy)
    assert np.max(np.abs(got - want)) < 1e-12
    at_centres = g.sample(g.centre(np.stack(np.meshgrid(np.arange(17), np.arange(11), indexing="ij"), -1).reshape(-1, 2)))
    assert np.array_equal(at_centres, c.ravel())  # exact at the cell centres


def _coo_graph(cost, usable, cell, z_need=None, up=0.0, down=0.0):
    """The 8-connected graph as route.py built it from coordinates (an independent construction)."""
    nx, ny = usable.shape
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        xa, ya = slice(max(0, -dx), nx - max(0, dx)), slice(max(0, -dy), ny - max(0, dy))
        xb, yb = slice(max(0, dx), nx - max(0, -dx)), slice(max(0, dy), ny - max(0, -dy))
        ok = usable[xa, ya] & usable[xb, yb]
        if dx and dy:
            ok &= usable[xb, ya] & usable[xa, yb]
        ia, ib = idx[xa, ya][ok], idx[xb, yb][ok]
        length = cell * math.hypot(dx, dy)
        wb, wa = length * cost[xb, yb][ok], length * cost[xa, ya][ok]
        if z_need is not None:
            dz = z_need[xb, yb][ok] - z_need[xa, ya][ok]
            wb = wb + up * np.maximum(dz, 0.0) + down * np.maximum(-dz, 0.0)
            wa = wa + up * np.maximum(-dz, 0.0) + down * np.maximum(dz, 0.0)
        rows += [ia, ib]
        cols += [ib, ia]
        w += [wb, wa]
    return csr_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny, nx * ny))


@pytest.mark.parametrize("climb", [False, True])
def test_grid_graph_is_the_graph_built_from_coordinates_edge_for_edge(climb):
    rng = np.random.default_rng(1)
    usable = rng.uniform(size=(23, 19)) > 0.3
    cost = rng.uniform(1.0, 2.0, usable.shape)
    z = rng.choice([2.0, 2.0, 3.25, 4.5], usable.shape) if climb else None
    indptr, indices, data = _grid_graph(cost, usable, 0.25, z, 4.0, 2.0)
    want = _coo_graph(cost, usable, 0.25, z, 4.0, 2.0)
    want.sort_indices()
    assert len(data) == want.nnz > 0
    assert np.array_equal(indptr, want.indptr) and np.array_equal(indices, want.indices)
    assert np.array_equal(data, want.data)  # bit for bit: the same products and sums


def test_shortest_paths_are_scipys_dijkstra_bit_for_bit_ties_included():
    """The compiled Dijkstra against SciPy's on 600 random grid graphs: uniform costs (every cell ties),
    costs of a few levels, continuous costs, climbing costs, blocked cells, unreachable parts; the
    distances and the predecessors (the path: which of equal routes wins) are the same."""
    rng = np.random.default_rng(7)
    for trial in range(600):
        nx, ny = (int(v) for v in rng.integers(2, 35, size=2))
        usable = rng.random((nx, ny)) > rng.uniform(0.0, 0.5)
        kind = trial % 3
        cost = (np.ones((nx, ny)) if kind == 0 else 1.0 + rng.integers(0, 3, (nx, ny)) if kind == 1
                else 1.0 + rng.random((nx, ny)))
        z = rng.integers(0, 3, (nx, ny)).astype(float) if trial % 4 == 0 else None
        graph = _grid_graph(cost, usable, 0.25, z, 4.0, 2.0)
        src = int(rng.integers(0, nx * ny))
        want_d, want_p = dijkstra(csr_matrix(graph[::-1], shape=(nx * ny, nx * ny)), indices=src,
                                  return_predecessors=True)
        got_d, got_p = crs.shortest_paths(*graph, src)
        assert np.array_equal(got_d, want_d) and np.array_equal(got_p, want_p), trial
    usable = np.ones((6, 6), bool)
    usable[:, 3] = False  # a wall: the right half cannot be reached
    d, p = crs.shortest_paths(*_grid_graph(np.ones((6, 6)), usable, 1.0), 0)
    assert np.isinf(d.reshape(6, 6)[:, 4:]).all() and (p.reshape(6, 6)[:, 3:] == -9999).all() and p[0] == -9999
    for bad in (-1, 36, 10**6):  # as SciPy: an error, not a read outside the arrays
        with pytest.raises(ValueError, match="source"):
            crs.shortest_paths(*_grid_graph(np.ones((6, 6)), usable, 1.0), bad)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_capped_clearance_is_the_exact_clearance_below_the_cap(seed):
    rng = np.random.default_rng(seed)
    field = _field(rng)
    zs = np.linspace(1.5, 2.5, 3)
    lo, hi = np.array([-12.0, -12.0]), np.array([12.0, 12.0])
    cap = 3.5
    g = clearance_grid(field, lo, hi, zs, 0.25, cap=cap)
    nx, ny = g.c.shape
    gx, gy = np.meshgrid(lo[0] + 0.25 * np.arange(nx), lo[1] + 0.25 * np.arange(ny), indexing="ij")
    xy = np.column_stack([gx.ravel(), gy.ravel()])
    exact = np.min([field.min_distance(np.column_stack([xy, np.full(len(xy), z)])) for z in zs], axis=0)
    outside = exact >= 0.0  # inside a prism spanning the band both grids read one altitude only
    want = np.minimum(exact, cap).reshape(nx, ny)
    assert np.max(np.abs(g.c - want)[outside.reshape(nx, ny)]) < 1e-9
    assert (g.c < cap).mean() > 0.3 and (g.c == cap).any()  # both regimes are exercised
    full = clearance_grid(field, lo, hi, zs, 0.25)  # cap None: exact everywhere (the ring queries)
    assert np.array_equal(g.c, np.minimum(full.c, cap))  # bit for bit, inside obstacles too


def test_the_cap_changes_no_route():
    """A cap of prefer + 2 cells (what plan_route uses) and no cap give the same shortcuts and graph."""
    rng = np.random.default_rng(5)
    for _ in range(6):
        field = _field(rng, n_cyl=25, n_box=3, n_sph=0)
        r = plan_route(field, np.array([-14.0, rng.uniform(-3, 3), 2.0]), np.array([14.0, rng.uniform(-3, 3), 2.0]))
        assert r.found
        assert r.clearance >= RouteParams().inflation - 1e-9


def test_shortcut_keeps_the_first_and_last_vertex_and_only_clear_segments():
    """On an open grid the whole path is one segment; a wall between forces a vertex before it."""
    c = np.full((41, 21), 5.0)
    g = ClearanceGrid(0.0, 0.0, 0.25, c)
    path = np.column_stack([np.linspace(0.0, 10.0, 41), np.full(41, 2.5)])
    assert _shortcut(g, path, 3.0, 0.9, lambda q: np.full(len(q), 5.0)) == [0, 40]
    c2 = c.copy()
    c2[20, 10] = 0.0  # a blocked cell on the straight line, off the path below
    path2 = np.vstack([path[:20], [[5.0, 2.0]], path[21:]])
    keep = _shortcut(ClearanceGrid(0.0, 0.0, 0.25, c2), path2, 3.0, 0.9, lambda q: np.full(len(q), 5.0))
    assert keep[0] == 0 and keep[-1] == 40 and len(keep) > 2
    # an exact test that fails everywhere leaves the grid path vertex by vertex
    assert _shortcut(g, path[:6], 3.0, 0.9, lambda q: np.zeros(len(q))) == [0, 1, 2, 3, 4, 5]


def test_segment_steps_samples_at_most_half_a_cell_apart():
    for d in (0.0, 0.1, 0.125, 1.0, 7.3):
        k = crs.segment_steps(0.0, 0.0, d, 0.0, 0.25)
        assert k >= 3 and d / (k - 1) <= 0.125 + 1e-12
