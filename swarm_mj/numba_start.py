"""Numba's first kernel load in a process without its SciPy probe.

When numba loads its first function (from the cache or compiling it), it imports `numba.np.arraymath`,
which at import time imports `scipy.linalg.cython_blas` only to learn whether a BLAS is there for
`np.dot` (`arraymath._HAVE_BLAS`): 0.2-0.4 s of SciPy that none of this project's kernels uses.
`defer_blas_probe()` imports `arraymath` with the probe answered from the installed files instead
(SciPy's `linalg/cython_blas` extension present or not), so SciPy is imported only when numba
really needs BLAS: every linear-algebra implementation of numba calls the real probe again when it
compiles (`numba.np.linalg.ensure_blas`), and the BLAS functions are looked up when first called.
Nothing else of numba changes; if numba's layout is not the expected one, this does nothing.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path


def _blas_installed() -> bool:
    """Whether `scipy.linalg.cython_blas` can be imported, from the files (find_spec of a submodule
    would import its packages)."""
    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:
        return False
    return any(any((Path(p) / "linalg").glob("cython_blas*")) for p in spec.submodule_search_locations)


def defer_blas_probe() -> None:
    """Import `numba.np.arraymath` without importing SciPy (idempotent; a no-op once it is imported)."""
    if "numba.np.arraymath" in sys.modules:
        return
    try:
        import numba.np.linalg as linalg
    except ImportError:
        return
    real = getattr(linalg, "ensure_blas", None)
    if real is None:
        return
    have = _blas_installed()

    def probe() -> None:
        if not have:
            raise ImportError("scipy 0.16+ is required for linear algebra")

    linalg.ensure_blas = probe
    try:
        import numba.np.arraymath as arraymath
    finally:
        linalg.ensure_blas = real
    if getattr(arraymath, "ensure_blas", None) is probe:
        arraymath.ensure_blas = real
