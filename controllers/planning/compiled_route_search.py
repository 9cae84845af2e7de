"""Compiled (numba) steps of the route search before a flight (route.py): the clearance grid, the
grid graph and the shortcuts' grid test, each one loop instead of NumPy passes and Python loops.

- `capped_clearance`: each cell centre's least exact surface distance (compiled_sdf.sdf_one, the
  planner's numbers) over the altitudes given, capped at `cap`: an obstacle is evaluated only on the
  cells within `cap` of its footprint's bounding box (a surface's distance is at least the xy
  distance to that box), so the cost is the obstacles' windows, not cells x obstacles. Below `cap`
  the value is the exact least clearance; at or above it, `cap`.
- `grid_graph_csr`: the 8-connected graph over the usable cells in SciPy's CSR form, rows and
  columns by cell id, each row's columns ascending (the canonical form `csr_matrix` gives the same
  edges built from coordinates); an edge costs its length times the entered cell's factor, plus the
  2.5D climb cost (`up` per metre `z_need` rises into the entered cell, `down` per metre it falls).
- `shortest_paths`: Dijkstra from one cell over that graph, a binary heap popping the least distance
  and, among equal distances, the highest cell id: SciPy's `csgraph.dijkstra` (its Fibonacci heap)
  gives the same distances and predecessors bit for bit, and importing `scipy.sparse.csgraph` cost
  0.14 s of every run (tests/test_route_search.py holds the two equal).
- `shortcut_candidate`: the farthest later vertex whose straight segment passes route.py's grid test
  (bilinear clearance, cell edges repeated outside, at least min(prefer, the least clearance of the
  grid path it replaces) less half a cell), the exact test being left to the caller.

NumPy and numba only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .compiled_sdf import sdf_one


@njit(cache=True)
def capped_clearance(x0, y0, cell, zs, kind, par, lo, hi, cap, out):
    """out (nx, ny) <- min(cap, least sdf over zs at (x0 + ix cell, y0 + iy cell, z)); lo, hi (k, 2)
    the obstacles' footprint boxes. out is not reset: call it on a grid filled with cap (or a
    previous part's values)."""
    nx, ny = out.shape
    for j in range(kind.shape[0]):
        ia = max(0, int(math.floor((lo[j, 0] - cap - x0) / cell)))
        ib = min(nx - 1, int(math.ceil((hi[j, 0] + cap - x0) / cell)))
        ja = max(0, int(math.floor((lo[j, 1] - cap - y0) / cell)))
        jb = min(ny - 1, int(math.ceil((hi[j, 1] + cap - y0) / cell)))
        for ix in range(ia, ib + 1):
            px = x0 + cell * ix
            for iy in range(ja, jb + 1):
                py = y0 + cell * iy
                best = out[ix, iy]
                for z in zs:
                    d = sdf_one(px, py, z, kind[j], par[j])[0]
                    if d < best:
                        best = d
                out[ix, iy] = best


@njit(cache=True)
def _edge(usable, ix, iy, dx, dy):
    nx, ny = usable.shape
    jx, jy = ix + dx, iy + dy
    if jx < 0 or jx >= nx or jy < 0 or jy >= ny or not usable[jx, jy]:
        return False
    if dx != 0 and dy != 0:  # no diagonal squeezing between two blocked cells
        return usable[jx, iy] and usable[ix, jy]
    return True


@njit(cache=True)
def grid_graph_csr(factor, usable, cell, z_need, up, down, climb):
    """(indptr, indices, data) of the graph over usable (nx, ny); z_need, up, down used when climb."""
    nx, ny = usable.shape
    diag = cell * math.hypot(1.0, 1.0)
    count = 0
    for ix in range(nx):
        for iy in range(ny):
            if usable[ix, iy]:
                for dx in (-1, 0, 1):
                    for dy in (-1, 0, 1):
                        if (dx != 0 or dy != 0) and _edge(usable, ix, iy, dx, dy):
                            count += 1
    indptr = np.zeros(nx * ny + 1, dtype=np.int32)
    indices = np.empty(count, dtype=np.int32)
    data = np.empty(count)
    k = 0
    for ix in range(nx):
        for iy in range(ny):
            if usable[ix, iy]:
                for dx in (-1, 0, 1):  # ascending neighbour ids: (ix + dx) ny + iy + dy
                    for dy in (-1, 0, 1):
                        if (dx != 0 or dy != 0) and _edge(usable, ix, iy, dx, dy):
                            jx, jy = ix + dx, iy + dy
                            w = (diag if dx != 0 and dy != 0 else cell * 1.0) * factor[jx, jy]
                            if climb:
                                dz = z_need[jx, jy] - z_need[ix, iy]
                                w = w + up * max(dz, 0.0) + down * max(-dz, 0.0)
                            indices[k] = jx * ny + jy
                            data[k] = w
                            k += 1
            indptr[ix * ny + iy + 1] = k
    return indptr, indices, data


@njit(cache=True, inline="always")
def _before(dist, a, b):
    """Heap order of cells a, b: a pops first (the less distance; on a tie, the higher cell id)."""
    return dist[a] < dist[b] or (dist[a] == dist[b] and a > b)


@njit(cache=True, inline="always")
def _sift_up(heap, pos, dist, i):
    v = heap[i]
    while i > 0:
        p = (i - 1) // 2
        u = heap[p]
        if not _before(dist, v, u):
            break
        heap[i] = u
        pos[u] = i
        i = p
    heap[i] = v
    pos[v] = i


@njit(cache=True)
def shortest_paths(indptr, indices, data, source):
    """(dist, pred) from cell `source` over the CSR graph (non-negative weights): dist inf and pred -9999
    where unreachable, pred -9999 at the source, as SciPy's `dijkstra` returns them with
    `return_predecessors=True`. An indexed binary heap of cells (each cell in it once; a shorter
    distance moves it up)."""
    n = indptr.shape[0] - 1
    if source < 0 or source >= n:
        raise ValueError("shortest_paths: the source is not a cell of the graph")
    dist = np.full(n, np.inf)
    pred = np.full(n, -9999, dtype=np.int32)
    pos = np.full(n, -1, dtype=np.int64)  # a cell's place in the heap; -1 not in it, -2 done
    heap = np.empty(n, dtype=np.int64)
    dist[source] = 0.0
    heap[0], pos[source], size = source, 0, 1
    while size > 0:
        u = heap[0]
        pos[u] = -2
        size -= 1
        if size > 0:  # the last cell to the root, sifted down
            v = heap[size]
            i = 0
            while True:
                a = 2 * i + 1
                if a >= size:
                    break
                b = a + 1
                m = b if b < size and _before(dist, heap[b], heap[a]) else a
                w = heap[m]
                if not _before(dist, w, v):
                    break
                heap[i] = w
                pos[w] = i
                i = m
            heap[i] = v
            pos[v] = i
        du = dist[u]
        for e in range(indptr[u], indptr[u + 1]):
            v = indices[e]
            if pos[v] == -2:
                continue
            nd = du + data[e]
            if nd < dist[v]:
                dist[v] = nd
                pred[v] = u
                if pos[v] == -1:
                    heap[size] = v
                    pos[v] = size
                    size += 1
                _sift_up(heap, pos, dist, pos[v])
    return dist, pred


@njit(cache=True)
def bilinear(c, x0, y0, cell, px, py):
    """Bilinear clearance at (px, py) from the cell-centre grid c (edge cells repeated outside)."""
    nx, ny = c.shape
    fx = (px - x0) / cell
    fy = (py - y0) / cell
    ix = int(math.floor(fx))
    iy = int(math.floor(fy))
    tx = fx - ix
    ty = fy - iy
    ia, ib = min(max(ix, 0), nx - 1), min(max(ix + 1, 0), nx - 1)
    ja, jb = min(max(iy, 0), ny - 1), min(max(iy + 1, 0), ny - 1)
    return ((c[ia, ja] * (1.0 - tx) * (1.0 - ty) + c[ia, jb] * (1.0 - tx) * ty)
            + (c[ib, ja] * tx * (1.0 - ty) + c[ib, jb] * tx * ty))


@njit(cache=True)
def bilinear_many(c, x0, y0, cell, xy, out):
    for i in range(xy.shape[0]):
        out[i] = bilinear(c, x0, y0, cell, xy[i, 0], xy[i, 1])


@njit(cache=True)
def segment_steps(ax, ay, bx, by, cell):
    """k: the segment a -> b sampled at k points, ends included, at most half a cell apart."""
    return max(2, int(math.ceil(math.sqrt((bx - ax) ** 2 + (by - ay) ** 2) / (0.5 * cell)))) + 1


@njit(cache=True)
def shortcut_candidate(c, x0, y0, cell, path, c_path, prefer, i, j_hi):
    """(j, need, k): the largest j in i + 2 .. j_hi whose segment path[i] -> path[j] keeps, at its inner
    samples (k = `segment_steps` points, ends excluded), a bilinear clearance of at least
    need - cell / 2, need = min(prefer, least c_path[i + 1 .. j - 1]); (-1, 0, 0) if none."""
    for j in range(j_hi, i + 1, -1):
        need = prefer
        for q in range(i + 1, j):
            need = min(need, c_path[q])
        ax, ay, bx, by = path[i, 0], path[i, 1], path[j, 0], path[j, 1]
        k = segment_steps(ax, ay, bx, by, cell)
        step = 1.0 / (k - 1)
        ok = True
        for s in range(1, k - 1):
            f = s * step
            if not bilinear(c, x0, y0, cell, ax + f * (bx - ax), ay + f * (by - ay)) >= need - 0.5 * cell:
                ok = False
                break
        if ok:
            return j, need, k
    return -1, 0.0, 0
