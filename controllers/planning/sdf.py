"""Exact signed surface distances and unit normals of the obstacle shapes: the one body.

`sdf_one` is the formula per point and obstacle; `surface_distance` and `min_distance` loop it
over points and obstacles. compiled_sdf.py compiles these very functions (numba); interpreted, they are what a debugger steps through, what the engine "numpy" runs,
and what `ObstacleField` runs before numba is loaded (loading a scenario: `swarm-mj list` imports no
numba). tests/oracles/sdf_numpy.py derives the distances again, vectorised, and
tests/test_obstacles.py holds this body to it in both executions.

The field is packed once (`pack_table`, kept by `ObstacleField` as ``kind`` and ``par``):

- ``kind`` (k,) int64: 0 cylinder, 1 box, 2 sphere, in the field's column order (cylinders, boxes,
  spheres, as `ObstacleField.names`);
- ``par`` (k, 8) float64: cylinder ``[x, y, r, h]``; box ``[cx, cy, cz, hx, hy, hz, cos yaw,
  sin yaw]``; sphere ``[cx, cy, cz, r]``.

Shapes as obstacles.py describes them: vertical cylinders standing on the ground (side and top cap,
no base), yawed boxes, spheres. Distances are negative inside; the normal points from the nearest
surface point to the point (the outward normal inside or on the surface).

Imports no numba: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math

import numpy as np

CYLINDER, BOX, SPHERE = 0, 1, 2
_EPS = 1e-12


def pack_table(cylinders: np.ndarray, boxes: np.ndarray, spheres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(kind (k,), par (k, 8)) of the three shape tables, in the column order cylinders, boxes, spheres."""
    kc, kb, ks = len(cylinders), len(boxes), len(spheres)
    kind = np.concatenate([np.full(kc, CYLINDER), np.full(kb, BOX), np.full(ks, SPHERE)]).astype(np.int64)
    par = np.zeros((kc + kb + ks, 8))
    par[:kc, :4] = cylinders
    par[kc:kc + kb, :6] = boxes[:, :6]
    par[kc:kc + kb, 6] = np.cos(boxes[:, 6])
    par[kc:kc + kb, 7] = np.sin(boxes[:, 6])
    par[kc + kb:, :4] = spheres
    return kind, par


def sdf_one(px, py, pz, kind, q):
    """Signed distance and unit normal (d, nx, ny, nz) from one point to one obstacle (kind, par row q).

    The cylinder's hypotenuses are np.hypot, the C library's in both executions (CPython's own
    math.hypot rounds differently in the last bit for about 0.4 % of arguments)."""
    if kind == CYLINDER:
        dx = px - q[0]
        dy = py - q[1]
        rho = np.hypot(dx, dy)
        if rho < _EPS:
            rx, ry = 1.0, 0.0
        else:
            rx, ry = dx / rho, dy / rho
        dr = rho - q[2]  # side: > 0 outside
        dz = pz - q[3]  # top cap: > 0 above (no base cap: the column rests on the ground)
        er = max(dr, 0.0)
        ez = max(dz, 0.0)
        on = np.hypot(er, ez)
        if on > 0.0:  # outside: the offset (er * radial, ez) normalised
            return on, er * rx / on, er * ry / on, ez / on
        if dr >= dz:  # inside: the nearer of the side and the top
            return max(dr, dz), rx, ry, 0.0
        return max(dr, dz), 0.0, 0.0, 1.0
    if kind == BOX:
        cs, sn = q[6], q[7]
        dx = px - q[0]
        dy = py - q[1]
        lz = pz - q[2]
        lx = cs * dx + sn * dy  # into the box frame (R^T d)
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
        if on > 0.0:  # outside: sign * e normalised
            vx, vy, vz = sx * ex / on, sy * ey / on, sz * ez / on
            d = on
        else:  # inside: the face of the largest q (the first on a tie)
            vx, vy, vz = 0.0, 0.0, 0.0
            if qx >= qy and qx >= qz:
                vx, d = sx, qx
            elif qy >= qz:
                vy, d = sy, qy
            else:
                vz, d = sz, qz
        return d, cs * vx - sn * vy, sn * vx + cs * vy, vz  # back to the world (R v)
    dx = px - q[0]
    dy = py - q[1]
    dz = pz - q[2]
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    if r < _EPS:  # at the centre: straight up
        return r - q[3], 0.0, 0.0, 1.0
    return r - q[3], dx / r, dy / r, dz / r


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

