"""The surface distances of sdf.py compiled (numba): the same functions, not a second copy.

`sdf_one` is registered so that every kernel calling it (here, compiled_grid.py, the safety and
ORCA kernels, the route search) compiles sdf.py's body inline; `surface_distance` and
`min_distance` are sdf.py's loops compiled, their ``py_func`` the interpreted body.
`pack(field)` gives a field's packed table (sdf.py describes it) as new arrays for the kernels.

NumPy and numba: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import register_jitable

from . import sdf
from .sdf import BOX, CYLINDER, SPHERE  # noqa: F401  (the kinds, for the kernels)

sdf_one = register_jitable(inline="always")(sdf.sdf_one)  # returns sdf.sdf_one, now callable from kernels
surface_distance = njit(cache=True)(sdf.surface_distance)
min_distance = njit(cache=True)(sdf.min_distance)


def pack(field) -> tuple[np.ndarray, np.ndarray]:
    """(kind (k,), par (k, 8)) of an `ObstacleField`, in its column order: copies of its own table."""
    return field.kind.copy(), field.par.copy()
