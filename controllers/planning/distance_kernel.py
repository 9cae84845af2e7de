"""`DistanceKernel`: exact surface distances and normals from a fixed number of points, fast.

The planner's per-tick obstacle geometry (`controllers.planning.geometry`). NumPy only.
"""

from __future__ import annotations

import numpy as np

from controllers.planning.obstacles import ObstacleField

try:  # the C entry point of np.einsum: the Python wrapper costs ~1 us per call on tiny arrays
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover - other NumPy layouts
    try:
        from numpy.core.multiarray import c_einsum as _einsum
    except ImportError:
        _einsum = np.einsum


class DistanceKernel:
    """Exact surface distances and normals from points to an `ObstacleField`, fast for small n.

    Same results as ``ObstacleField.surface_distance`` (tests check it, bit for bit on the fast
    paths), laid out for the planner: one call, preallocated outputs for a fixed point count, and
    few NumPy calls per shape type:

    - vertical cylinders, when every point is below every selected cylinder's top (then the nearest
      surface is the side: horizontal distance to the axis minus the radius);
    - yawed boxes, when every point is outside every selected box (distance = norm of the positive
      part of the box-frame offset beyond the half-extents);
    - spheres, when no point is at a centre.

    Anything else (a point above a top, inside a box) goes through ``ObstacleField.surface_distance``
    of the selected sub-field for that shape's columns. ``select(cols)`` restricts the kernel to a
    subset of the field's obstacles (the planner's 10 Hz reach pre-filter); columns follow the
    field's order (cylinders, boxes, spheres) restricted to the selection.
    """

    def __init__(self, field, n: int) -> None:
        self.field = field
        self.n = n
        self.k_all = field.count
        self._kc_all = len(field.cylinders)
        self._kb_all = len(field.boxes)
        self.select(None)

    def select(self, cols) -> None:
        """Restrict to the obstacles `cols` (sorted column indices of the full field; None = all)."""
        f = self.field
        kc_all, kb_all = self._kc_all, self._kb_all
        if cols is None:
            cols = np.arange(self.k_all)
        cols = np.asarray(cols, dtype=int)
        self.cols = cols
        self.k = len(cols)
        ci = cols[cols < kc_all]
        bi = cols[(cols >= kc_all) & (cols < kc_all + kb_all)] - kc_all
        si = cols[cols >= kc_all + kb_all] - kc_all - kb_all
        self.kc, self.kb, self.ks = len(ci), len(bi), len(si)
        self.only_cylinders = self.kc == self.k
        cyl, box, sph = f.cylinders[ci], f.boxes[bi], f.spheres[si]
        if self.k == self.k_all:
            self.sub = f
        else:
            names = tuple(f.names[j] for j in cols)
            self.sub = ObstacleField(cyl, box, sph, names) if self.k else f
        n, k = self.n, self.k
        self.dist = np.zeros((n, k))
        self.normal = np.zeros((n, k, 3))
        # cylinders
        self.cxy = np.ascontiguousarray(cyl[:, :2])  # (kc, 2)
        self.cr = np.ascontiguousarray(cyl[:, 2])  # (kc,)
        self.ztop = float(cyl[:, 3].min()) if self.kc else np.inf
        self._dxy = np.zeros((n, self.kc, 2))
        self._rho = np.zeros((n, self.kc))
        self._z_dirty = False  # the slow path wrote normal z components the fast path must clear
        kc, kb = self.kc, self.kb
        self._sc = slice(0, kc)
        self._sb = slice(kc, kc + kb)
        self._ss = slice(kc + kb, k)
        self._dc = self.dist[:, self._sc]
        self._nc = self.normal[:, self._sc]
        self._dbv = self.dist[:, self._sb]
        self._nbv = self.normal[:, self._sb]
        self._dsv = self.dist[:, self._ss]
        self._nsv = self.normal[:, self._ss]
        # boxes: centre, half-extents, R^T (world -> box frame) and R per box
        self.bc = np.ascontiguousarray(box[:, :3])
        self.bh = np.ascontiguousarray(box[:, 3:6])
        c, s = np.cos(box[:, 6]), np.sin(box[:, 6])
        z, o = np.zeros(kb), np.ones(kb)
        # local_r = sum_c d_c Rt[k, c, r]: lx = cs dx + sn dy, ly = -sn dx + cs dy, lz = dz
        self._Rt = np.ascontiguousarray(np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1),
                                                  np.stack([z, z, o], -1)], 1))
        # world_r = sum_c v_c R[k, c, r]: nx = cs vx - sn vy, ny = sn vx + cs vy, nz = vz
        self._R = np.ascontiguousarray(np.transpose(self._Rt, (0, 2, 1)))
        self._bd = np.zeros((n, kb, 3))
        self._bl = np.zeros((n, kb, 3))
        self._bq = np.zeros((n, kb, 3))
        self._bn = np.zeros((n, kb))
        # spheres
        self.sc = np.ascontiguousarray(sph[:, :3])
        self.sr = np.ascontiguousarray(sph[:, 3])
        self._sd = np.zeros((n, self.ks, 3))
        self._sn = np.zeros((n, self.ks))
        self._sd2 = np.zeros((n, self.ks, 3))

    def min_distance(self, p: np.ndarray) -> np.ndarray:
        """p (n, 3) -> (n,) distance to the nearest surface (+inf without obstacles); reused array."""
        if self.k == 0:
            return np.full(self.n, np.inf)
        return self(p)[0].min(axis=1)

    def __call__(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """p (n, 3) -> (dist (n, k), normal (n, k, 3)); the returned arrays are reused."""
        if self.k == 0:
            return self.dist, self.normal
        if self.kc:
            self._cylinders(p)
        if self.kb:
            self._boxes(p)
        if self.ks:
            self._spheres(p)
        return self.dist, self.normal

    def _slow(self, p: np.ndarray, sl: slice) -> None:
        d, g = self.sub.surface_distance(p)
        self.dist[:, sl] = d[:, sl]
        self.normal[:, sl] = g[:, sl]

    def _cylinders(self, p: np.ndarray) -> None:
        if max(p[:, 2].tolist()) < self.ztop:
            dxy, rho = self._dxy, self._rho
            np.subtract(p[:, None, :2], self.cxy[None], out=dxy)
            _einsum("nkc,nkc->nk", dxy, dxy, out=rho)
            np.sqrt(rho, out=rho)
            np.subtract(rho, self.cr, out=self._dc)
            np.maximum(rho, 1e-12, out=rho)
            np.divide(dxy, rho[..., None], out=self._nc[..., :2])
            if self._z_dirty:
                self._nc[..., 2] = 0.0
                self._z_dirty = False
            return
        self._slow(p, self._sc)
        self._z_dirty = True

    def _boxes(self, p: np.ndarray) -> None:
        d, loc, q, on = self._bd, self._bl, self._bq, self._bn
        np.subtract(p[:, None, :], self.bc[None], out=d)  # world offset from the centre
        _einsum("nkc,kcr->nkr", d, self._Rt, out=loc)  # box frame (R^T d)
        np.abs(loc, out=q)
        q -= self.bh
        np.maximum(q, 0.0, out=q)  # e = max(|local| - h, 0)
        np.multiply(q, q, out=d)  # |e| exactly as np.linalg.norm (ObstacleField) computes it
        np.add.reduce(d, axis=-1, out=on)
        np.sqrt(on, out=on)
        if not min(on.ravel().tolist()) > 0.0:  # a point inside (or on) a box: the exact slow path
            self._slow(p, self._sb)
            return
        self._dbv[...] = on
        np.copysign(q, loc, out=q)  # sign * e
        q /= on[..., None]
        _einsum("nkc,kcr->nkr", q, self._R, out=self._nbv)  # back to the world (R v)

    def _spheres(self, p: np.ndarray) -> None:
        d, r = self._sd, self._sn
        np.subtract(p[:, None, :], self.sc[None], out=d)
        np.multiply(d, d, out=self._sd2)  # as np.linalg.norm
        np.add.reduce(self._sd2, axis=-1, out=r)
        np.sqrt(r, out=r)
        if not min(r.ravel().tolist()) >= 1e-12:
            self._slow(p, self._ss)
            return
        np.subtract(r, self.sr, out=self._dsv)
        np.divide(d, r[..., None], out=self._nsv)
