"""Static obstacles as arrays, with exact signed surface distances and normals.

The planner (repulsive fields) and the metrics (clearance) both query `ObstacleField`. The queries
run the one body of the shapes' distances, sdf.py: compiled (compiled_sdf.py) once numba is loaded,
interpreted before (see `_kernels`).

Shapes (world frame: x east, y north, z up, metres):

- cylinders ``(kc, 4)``: ``[x, y, radius, height]``, vertical columns standing on the ground. The
  base rests on z = 0, so only the side and the top cap are surfaces: a point below ground is
  measured as if the column continued downwards.
- boxes ``(kb, 7)``: ``[cx, cy, cz, hx, hy, hz, yaw_rad]``, half-extents, yaw about +z.
- spheres ``(ks, 4)``: ``[cx, cy, cz, r]``.

Importing it loads no numba: this module is flight software and never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from . import sdf
from .sdf import pack_table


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


@dataclass(frozen=True, eq=False)  # eq=False: arrays do not compare with ==; identity hash
class ObstacleField:
    """Static obstacles as arrays; the planner and the metrics both use it."""

    cylinders: np.ndarray  # (kc, 4) float64 [x, y, radius, height]; base at z=0, top at height
    boxes: np.ndarray  # (kb, 7) [cx, cy, cz, hx, hy, hz, yaw_rad]; half-extents, yaw about z
    spheres: np.ndarray  # (ks, 4) [cx, cy, cz, r]
    names: tuple[str, ...]  # len kc+kb+ks, in the order cylinders, boxes, spheres
    # The packed table the distance kernels read (sdf.py), filled in __post_init__; read-only.
    kind: np.ndarray = field(init=False, repr=False, compare=False)  # (k,) int64: 0 cylinder, 1 box, 2 sphere
    par: np.ndarray = field(init=False, repr=False, compare=False)  # (k, 8) float64, per kind as sdf.py says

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
        kind, par = pack_table(cyl, box, sph)
        kind.setflags(write=False)
        par.setflags(write=False)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "par", par)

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
        p = _points(points)
        n, k = p.shape[0], self.count
        dist, normal = np.zeros((n, k)), np.zeros((n, k, 3))
        if k and n:
            _kernels().surface_distance(p, self.kind, self.par, np.arange(k), dist, normal)
        return dist, normal

    def min_distance(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) points -> (n,) distance to the nearest obstacle surface, m; +inf if no obstacles."""
        if self.count == 0:
            return np.full(np.asarray(points).reshape(-1, 3).shape[0], np.inf)
        p = _points(points)
        out = np.full(p.shape[0], np.inf)
        _kernels().min_distance(p, self.kind, self.par, out)
        return out


def _points(points: np.ndarray) -> np.ndarray:
    """points as a new C-ordered float64 (n, 3) array (one array type for the compiled kernels)."""
    p = np.array(points, dtype=np.float64, order="C")
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {p.shape}")
    return p


def _kernels():
    """sdf.py's kernels compiled (compiled_sdf.py) once numba is loaded (a flight, the planner, the
    metrics); before that (loading and checking scenarios) the same functions interpreted, so that
    importing or querying a field loads no numba. Both give the same numbers (tests/test_obstacles.py)."""
    if "numba" in sys.modules:
        from . import compiled_sdf

        return compiled_sdf
    return sdf
