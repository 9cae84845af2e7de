"""Static obstacles as arrays, with exact signed surface distances and normals.

The planner (repulsive fields) and the metrics (clearance) both query `ObstacleField`. Every query
is vectorised over points and obstacles; nothing loops in Python over either.

Shapes (world frame: x east, y north, z up, metres):

- cylinders ``(kc, 4)``: ``[x, y, radius, height]``, vertical columns standing on the ground. The
  base rests on z = 0, so only the side and the top cap are surfaces: a point below ground is
  measured as if the column continued downwards.
- boxes ``(kb, 7)``: ``[cx, cy, cz, hx, hy, hz, yaw_rad]``, half-extents, yaw about +z.
- spheres ``(ks, 4)``: ``[cx, cy, cz, r]``.

NumPy only: this module is flight software and never imports MuJoCo or the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

_EPS = 1e-12


def _as_table(value: object, width: int, label: str) -> np.ndarray:
    """A read-only float64 array of shape (k, width); an empty input becomes (0, width)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.size == 0:
        arr = np.zeros((0, width))
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"ObstacleField.{label} must have shape (k, {width}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"ObstacleField.{label} must be finite")
    arr = np.array(arr, dtype=np.float64, copy=True)
    arr.setflags(write=False)
    return arr


def _safe_unit(v: np.ndarray, norm: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """v / norm along the last axis; where norm is ~0 the (broadcast) fallback unit vector."""
    small = norm < _EPS
    out = v / np.where(small, 1.0, norm)[..., None]
    return np.where(small[..., None], fallback, out)


@dataclass(frozen=True, eq=False)  # eq=False: arrays do not compare with ==; identity hash
class ObstacleField:
    """Static obstacles as arrays; the planner and the metrics both use it."""

    cylinders: np.ndarray  # (kc, 4) float64 [x, y, radius, height]; base at z=0, top at height
    boxes: np.ndarray  # (kb, 7) [cx, cy, cz, hx, hy, hz, yaw_rad]; half-extents, yaw about z
    spheres: np.ndarray  # (ks, 4) [cx, cy, cz, r]
    names: tuple[str, ...]  # len kc+kb+ks, in the order cylinders, boxes, spheres
    # Precomputed in __post_init__ for the 50 Hz queries.
    _box_cos: np.ndarray = field(init=False, repr=False, compare=False)  # (kb,)
    _box_sin: np.ndarray = field(init=False, repr=False, compare=False)  # (kb,)

    def __post_init__(self) -> None:
        cyl = _as_table(self.cylinders, 4, "cylinders")
        box = _as_table(self.boxes, 7, "boxes")
        sph = _as_table(self.spheres, 4, "spheres")
        if np.any(cyl[:, 2:4] <= 0.0):
            raise ValueError("ObstacleField.cylinders: radius and height must be > 0")
        if np.any(box[:, 3:6] <= 0.0):
            raise ValueError("ObstacleField.boxes: half-extents must be > 0")
        if np.any(sph[:, 3] <= 0.0):
            raise ValueError("ObstacleField.spheres: radius must be > 0")
        names = tuple(str(n) for n in self.names)
        k = len(cyl) + len(box) + len(sph)
        if len(names) != k:
            raise ValueError(f"ObstacleField.names has {len(names)} entries, expected {k} (one per obstacle)")
        object.__setattr__(self, "cylinders", cyl)
        object.__setattr__(self, "boxes", box)
        object.__setattr__(self, "spheres", sph)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "_box_cos", np.cos(box[:, 6]))
        object.__setattr__(self, "_box_sin", np.sin(box[:, 6]))

    @property
    def count(self) -> int:
        """Number of obstacles k (columns of `surface_distance`)."""
        return len(self.names)

    @classmethod
    def empty(cls) -> "ObstacleField":
        """A field without obstacles."""
        return cls(np.zeros((0, 4)), np.zeros((0, 7)), np.zeros((0, 4)), ())

    # ----------------------------------------------------------------------------------------
    def surface_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance and normal from each point to each obstacle's surface.

        points (n, 3) m -> (dist (n, k) m, normal (n, k, 3) unit). dist is the signed Euclidean
        distance to the surface (negative inside); normal points from the nearest surface point to
        the point (the outward normal when the point is inside or on the surface). Outside an
        obstacle, normal is the gradient of dist. Columns follow `names`.
        """
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must have shape (n, 3), got {p.shape}")
        n = p.shape[0]
        dists: list[np.ndarray] = []
        normals: list[np.ndarray] = []
        if len(self.cylinders):
            d, g = self._cylinder_sdf(p)
            dists.append(d)
            normals.append(g)
        if len(self.boxes):
            d, g = self._box_sdf(p)
            dists.append(d)
            normals.append(g)
        if len(self.spheres):
            d, g = self._sphere_sdf(p)
            dists.append(d)
            normals.append(g)
        if not dists:
            return np.zeros((n, 0)), np.zeros((n, 0, 3))
        if len(dists) == 1:
            return dists[0], normals[0]
        return np.concatenate(dists, axis=1), np.concatenate(normals, axis=1)

    def min_distance(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) points -> (n,) distance to the nearest obstacle surface, m; +inf if no obstacles."""
        p = np.asarray(points, dtype=np.float64)
        if self.count == 0:
            return np.full(p.reshape(-1, 3).shape[0], np.inf)
        return self.surface_distance(p)[0].min(axis=1)

    # ----------------------------------------------------------------------------------------
    def _cylinder_sdf(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = self.cylinders
        dxy = p[:, None, :2] - c[None, :, :2]  # (n, kc, 2)
        rho = np.hypot(dxy[..., 0], dxy[..., 1])  # (n, kc)
        radial = _safe_unit(dxy, rho, np.array([1.0, 0.0]))  # (n, kc, 2)
        dr = rho - c[None, :, 2]  # side: >0 outside
        dz = p[:, None, 2] - c[None, :, 3]  # top cap: >0 above (no base cap: it rests on the ground)
        er = np.maximum(dr, 0.0)
        ez = np.maximum(dz, 0.0)
        out_norm = np.hypot(er, ez)
        outside = out_norm > 0.0
        dist = np.where(outside, out_norm, np.maximum(dr, dz))
        # Outside: the offset (er * radial, ez) normalised. Inside: the nearer of side and top.
        vec = np.concatenate([er[..., None] * radial, ez[..., None]], axis=-1)
        inside_side = dr >= dz
        inside_vec = np.where(
            inside_side[..., None],
            np.concatenate([radial, np.zeros_like(dr)[..., None]], axis=-1),
            np.array([0.0, 0.0, 1.0]),
        )
        normal = np.where(
            outside[..., None], vec / np.where(outside, out_norm, 1.0)[..., None], inside_vec
        )
        return dist, normal

    def _box_sdf(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = self.boxes
        cs, sn = self._box_cos[None, :], self._box_sin[None, :]
        d = p[:, None, :] - b[None, :, :3]  # (n, kb, 3) world offset from centre
        lx = cs * d[..., 0] + sn * d[..., 1]  # rotate into the box frame (R^T d)
        ly = -sn * d[..., 0] + cs * d[..., 1]
        local = np.stack([lx, ly, d[..., 2]], axis=-1)
        sign = np.where(local >= 0.0, 1.0, -1.0)
        q = np.abs(local) - b[None, :, 3:6]  # (n, kb, 3)
        e = np.maximum(q, 0.0)
        out_norm = np.linalg.norm(e, axis=-1)
        qmax = q.max(axis=-1)
        outside = out_norm > 0.0
        dist = np.where(outside, out_norm, qmax)
        # Outside: sign * e normalised. Inside: the face of the largest q (nearest face).
        axis = np.argmax(q, axis=-1)  # (n, kb)
        face = (np.arange(3) == axis[..., None]).astype(np.float64)
        vec_local = np.where(
            outside[..., None], sign * e / np.where(outside, out_norm, 1.0)[..., None], sign * face
        )
        nx = cs * vec_local[..., 0] - sn * vec_local[..., 1]  # back to world (R v)
        ny = sn * vec_local[..., 0] + cs * vec_local[..., 1]
        normal = np.stack([nx, ny, vec_local[..., 2]], axis=-1)
        return dist, normal

    def _sphere_sdf(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self.spheres
        d = p[:, None, :] - s[None, :, :3]  # (n, ks, 3)
        r = np.linalg.norm(d, axis=-1)
        dist = r - s[None, :, 3]
        normal = _safe_unit(d, r, np.array([0.0, 0.0, 1.0]))
        return dist, normal
