"""Quaternions, MuJoCo's convention: w, x, y, z; body-to-world. Vectorised over a leading axis."""

from __future__ import annotations

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Hamilton product a * b of (n, 4) wxyz quaternions."""
    aw, ax, ay, az = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    bw, bx, by, bz = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    if out is None:
        out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    out[:, 0], out[:, 1], out[:, 2], out[:, 3] = w, x, y, z
    return out


def quat_to_body_z(q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Third column of the rotation matrix (the body z axis in the world) of (n, 4) quaternions -> (n, 3)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    if out is None:
        out = np.empty((q.shape[0], 3))
    out[:, 0] = 2.0 * (x * z + w * y)
    out[:, 1] = 2.0 * (y * z - w * x)
    out[:, 2] = 1.0 - 2.0 * (x * x + y * y)
    return out


def yaw_of(q: np.ndarray) -> np.ndarray:
    """Heading (rad) of the body x axis projected on the ground, (n, 4) -> (n,)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def tilt_of(q: np.ndarray) -> np.ndarray:
    """Angle (rad) between the body z axis and the world z axis, (n, 4) -> (n,)."""
    return np.arccos(np.clip(quat_to_body_z(q)[:, 2], -1.0, 1.0))
