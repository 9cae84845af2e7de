"""The shapes' signed surface distances and normals derived again, vectorised NumPy: the oracle of sdf.py.

Whole-array formulas over (points x obstacles) per shape (broadcasting, np.where for the inside and
outside branches, np.argmax for a box's nearest face), written from the shapes' definitions in
controllers/planning/obstacles.py, not from sdf.py's per-point branches. tests/test_obstacles.py holds
the one body (compiled and interpreted) to these to 1e-12.
"""

from __future__ import annotations

import numpy as np

EPS = 1e-12


def surface_distance(field, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dist (n, k), normal (n, k, 3)) from points (n, 3) to an `ObstacleField`'s obstacles, in its columns."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    parts = [f(table, p) for f, table in ((cylinders, field.cylinders), (boxes, field.boxes), (spheres, field.spheres))
             if len(table)]
    if not parts:
        return np.zeros((len(p), 0)), np.zeros((len(p), 0, 3))
    return np.concatenate([d for d, _ in parts], axis=1), np.concatenate([g for _, g in parts], axis=1)


def _safe_unit(v: np.ndarray, norm: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """v / norm along the last axis; where norm is ~0 the (broadcast) fallback unit vector."""
    small = norm < EPS
    out = v / np.where(small, 1.0, norm)[..., None]
    return np.where(small[..., None], fallback, out)


def cylinders(c: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertical columns [x, y, r, h] on the ground: the side and the top cap are surfaces, no base."""
    dxy = p[:, None, :2] - c[None, :, :2]  # (n, kc, 2)
    rho = np.hypot(dxy[..., 0], dxy[..., 1])  # (n, kc)
    radial = _safe_unit(dxy, rho, np.array([1.0, 0.0]))  # (n, kc, 2)
    dr = rho - c[None, :, 2]  # side: > 0 outside
    dz = p[:, None, 2] - c[None, :, 3]  # top cap: > 0 above
    er = np.maximum(dr, 0.0)
    ez = np.maximum(dz, 0.0)
    out_norm = np.hypot(er, ez)
    outside = out_norm > 0.0
    dist = np.where(outside, out_norm, np.maximum(dr, dz))
    # Outside: the offset (er * radial, ez) normalised. Inside: the nearer of side and top.
    vec = np.concatenate([er[..., None] * radial, ez[..., None]], axis=-1)
    inside_vec = np.where((dr >= dz)[..., None], np.concatenate([radial, np.zeros_like(dr)[..., None]], axis=-1),
                          np.array([0.0, 0.0, 1.0]))
    normal = np.where(outside[..., None], vec / np.where(outside, out_norm, 1.0)[..., None], inside_vec)
    return dist, normal


def boxes(b: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Yawed boxes [cx, cy, cz, hx, hy, hz, yaw]."""
    cs, sn = np.cos(b[None, :, 6]), np.sin(b[None, :, 6])
    d = p[:, None, :] - b[None, :, :3]  # (n, kb, 3) world offset from centre
    lx = cs * d[..., 0] + sn * d[..., 1]  # rotate into the box frame (R^T d)
    ly = -sn * d[..., 0] + cs * d[..., 1]
    local = np.stack([lx, ly, d[..., 2]], axis=-1)
    sign = np.where(local >= 0.0, 1.0, -1.0)
    q = np.abs(local) - b[None, :, 3:6]  # (n, kb, 3)
    e = np.maximum(q, 0.0)
    out_norm = np.linalg.norm(e, axis=-1)
    outside = out_norm > 0.0
    dist = np.where(outside, out_norm, q.max(axis=-1))
    # Outside: sign * e normalised. Inside: the face of the largest q (the first on a tie).
    face = (np.arange(3) == np.argmax(q, axis=-1)[..., None]).astype(np.float64)
    vec_local = np.where(outside[..., None], sign * e / np.where(outside, out_norm, 1.0)[..., None], sign * face)
    nx = cs * vec_local[..., 0] - sn * vec_local[..., 1]  # back to the world (R v)
    ny = sn * vec_local[..., 0] + cs * vec_local[..., 1]
    normal = np.stack([nx, ny, vec_local[..., 2]], axis=-1)
    return dist, normal


def spheres(s: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spheres [cx, cy, cz, r]; at a centre the normal is +z."""
    d = p[:, None, :] - s[None, :, :3]  # (n, ks, 3)
    r = np.linalg.norm(d, axis=-1)
    return r - s[None, :, 3], _safe_unit(d, r, np.array([0.0, 0.0, 1.0]))
