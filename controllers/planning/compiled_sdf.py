"""Compiled (numba) exact surface distances and normals: the fast path of `ObstacleField.surface_distance`.

`ObstacleField` (obstacles.py, NumPy) is the reference: these kernels evaluate the same formulas
per point and obstacle (tests/test_planner_compiled.py holds them to 1e-12 on random points,
inside, outside, above and on every shape). The field is packed once (`pack`) into one table:

- ``kind`` (k,) int64: 0 cylinder, 1 box, 2 sphere, in the field's column order (cylinders, boxes,
  spheres, as `ObstacleField.names`);
- ``par`` (k, 8) float64: cylinder ``[x, y, r, h]``; box ``[cx, cy, cz, hx, hy, hz, cos yaw,
  sin yaw]``; sphere ``[cx, cy, cz, r]``.

NumPy and numba only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controllers.planning.obstacles import ObstacleField

CYLINDER, BOX, SPHERE = 0, 1, 2
_EPS = 1e-12


def pack(field: ObstacleField) -> tuple[np.ndarray, np.ndarray]:
    """(kind (k,), par (k, 8)) of a field, in its column order."""
    kc, kb, ks = len(field.cylinders), len(field.boxes), len(field.spheres)
    kind = np.concatenate([np.full(kc, CYLINDER), np.full(kb, BOX), np.full(ks, SPHERE)]).astype(np.int64)
    par = np.zeros((kc + kb + ks, 8))
    par[:kc, :4] = field.cylinders
    b = field.boxes
    par[kc:kc + kb, :6] = b[:, :6]
    par[kc:kc + kb, 6] = np.cos(b[:, 6])
    par[kc:kc + kb, 7] = np.sin(b[:, 6])
    par[kc + kb:, :4] = field.spheres
    return kind, par


@njit(cache=True, inline="always")
def sdf_one(px, py, pz, kind, q):
    """Signed distance and unit normal (d, nx, ny, nz) from one point to one obstacle (as obstacles.py)."""
    if kind == CYLINDER:
        dx = px - q[0]
        dy = py - q[1]
        rho = math.hypot(dx, dy)
        if rho < _EPS:
            rx, ry = 1.0, 0.0
        else:
            rx, ry = dx / rho, dy / rho
        dr = rho - q[2]
        dz = pz - q[3]
        er = max(dr, 0.0)
        ez = max(dz, 0.0)
        on = math.hypot(er, ez)
        if on > 0.0:
            return on, er * rx / on, er * ry / on, ez / on
        if dr >= dz:
            return max(dr, dz), rx, ry, 0.0
        return max(dr, dz), 0.0, 0.0, 1.0
    if kind == BOX:
        cs, sn = q[6], q[7]
        dx = px - q[0]
        dy = py - q[1]
        lz = pz - q[2]
        lx = cs * dx + sn * dy
        ly = -sn * dx + cs * dy
        sx = 1.0 if lx >= 0.0 else -1.0
        sy = 1.0 if ly >= 0.0 else -1.0
        sz = 1.0 if lz >= 0.0 else -1.0
        qx = abs(lx) - q[3]
        qy = abs(ly) - q[4]
        qz = abs(lz) - q[5]
        ex = max(qx, 0.0)
        ey = max(qy, 0.0)
        ez = max(qz, 0.0)
        on = math.sqrt(ex * ex + ey * ey + ez * ez)
        if on > 0.0:
            vx, vy, vz = sx * ex / on, sy * ey / on, sz * ez / on
            d = on
        else:  # inside: the face of the largest q (the first on a tie, as np.argmax)
            vx, vy, vz = 0.0, 0.0, 0.0
            if qx >= qy and qx >= qz:
                vx, d = sx, qx
            elif qy >= qz:
                vy, d = sy, qy
            else:
                vz, d = sz, qz
        return d, cs * vx - sn * vy, sn * vx + cs * vy, vz
    dx = px - q[0]
    dy = py - q[1]
    dz = pz - q[2]
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    if r < _EPS:
        return r - q[3], 0.0, 0.0, 1.0
    return r - q[3], dx / r, dy / r, dz / r


@njit(cache=True)
def surface_distance(p, kind, par, cols, dist, normal):
    """dist (n, m), normal (n, m, 3) from points p (n, 3) to the obstacles cols (m,) of the packed field;
    returns the least distance (+inf for m = 0)."""
    best = math.inf
    for i in range(p.shape[0]):
        for j in range(cols.shape[0]):
            c = cols[j]
            d, nx, ny, nz = sdf_one(p[i, 0], p[i, 1], p[i, 2], kind[c], par[c])
            dist[i, j] = d
            best = min(best, d)
            normal[i, j, 0] = nx
            normal[i, j, 1] = ny
            normal[i, j, 2] = nz
    return best


@njit(cache=True)
def min_distance(p, kind, par, out):
    """out (n,) = distance from each point p (n, 3) to the nearest surface (+inf without obstacles).
    Brute force over every obstacle: the reference the grid's queries (compiled_grid.py) are tested
    against; the planner queries through the grid."""
    for i in range(p.shape[0]):
        best = math.inf
        for c in range(kind.shape[0]):
            d = sdf_one(p[i, 0], p[i, 1], p[i, 2], kind[c], par[c])[0]
            if d < best:
                best = d
        out[i] = best


@njit(cache=True)
def nearest_over_points(p, kind, par, out):
    """out (k,) = each obstacle's least distance to any of the points p (n, 3): brute force, the
    reference of compiled_grid.grid_nearest_over_points (the reach pre-filter's query)."""
    for c in range(kind.shape[0]):
        best = math.inf
        for i in range(p.shape[0]):
            d = sdf_one(p[i, 0], p[i, 1], p[i, 2], kind[c], par[c])[0]
            if d < best:
                best = d
        out[c] = best
