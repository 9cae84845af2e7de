"""Artificial-potential-field force terms, vectorised over UAVs and obstacles.

Pure functions of arrays; no state. Forces are in the paper's point-mass units (Table 1 gains:
K = 100, eta = 50, intra-formation eta = 10, phi = 10); `controllers.planning.planner` maps them to
velocities. Notation as in ``docs/apf_math.md``: rho is the distance of a point to an obstacle's
surface, rho_g its distance to the goal, rho0 the influence distance.

Safety margin (all obstacle terms): the X2-class airframe is 0.72 m tip to tip, so the paper's
0.5 m centre-to-surface threshold leaves only ~0.14 m of propeller clearance. Every obstacle term
therefore acts on the *effective* distance ``rho_e = max(rho - margin, rho_floor)``: with the
default margin of 0.4 m the potential is singular 0.4 m from the surface (not at the surface) and
already very steep at 0.5 m. The influence region is ``rho_e <= rho0`` (i.e. rho <= rho0 + margin).
``margin = 0`` gives the textbook formulas exactly.

NumPy only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import numpy as np

try:  # the C entry point of np.einsum: the Python wrapper costs ~1 us per call on tiny arrays
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:  # pragma: no cover - other NumPy layouts
    try:
        from numpy.core.multiarray import c_einsum as _einsum
    except ImportError:
        _einsum = np.einsum
einsum = _einsum  # used by the planner's hot path

RHO_FLOOR = 0.02  # m: rho_e never below this, so forces stay finite inside the margin
_EPS = 1e-9


def effective_distance(dist: np.ndarray, margin: float) -> np.ndarray:
    """Effective surface distance rho_e = max(dist - margin, RHO_FLOOR); any shape, m."""
    return np.maximum(dist - margin, RHO_FLOOR)


def attraction(pos: np.ndarray, goal: np.ndarray, K: float) -> np.ndarray:
    """Khatib attraction F_att = -K (X - X_g).

    pos (n, 3) m, goal (n, 3) or (3,) m -> (n, 3) force.
    """
    return -K * (pos - goal)


def saturate(vec: np.ndarray, limit: np.ndarray | float) -> np.ndarray:
    """Scale each row of vec (n, 3) down to norm <= limit ((n,) or scalar); direction kept."""
    norm = np.linalg.norm(vec, axis=-1)
    scale = np.minimum(1.0, np.asarray(limit) / np.maximum(norm, _EPS))
    return vec * scale[..., None]


def repulsion_traditional(
    dist: np.ndarray, normal: np.ndarray, eta: float, rho0: float, margin: float = 0.0
) -> np.ndarray:
    """Khatib repulsion summed over obstacles.

    F_rep = sum_k eta (1/rho_e - 1/rho0) / rho_e^2 * n_OR for rho_e <= rho0, else 0.

    dist (n, k) m and normal (n, k, 3) unit (from ``ObstacleField.surface_distance``) -> (n, 3).
    Uncapped: the traditional field is kept as published.
    """
    rho = effective_distance(dist, margin)
    mag = np.where(rho <= rho0, eta * (1.0 / rho - 1.0 / rho0) / rho**2, 0.0)  # (n, k)
    return np.einsum("nk,nkc->nc", mag, normal)


def goal_weight(rho_g: np.ndarray, m: float, length: float, bounded: bool = False) -> np.ndarray:
    """The goal-distance weight w(rho_g); rho_g any shape, m.

    Ge-Cui: w = q = (rho_g / length)^m. Bounded (the planner's default, docs/planner.md):
    w = q / (1 + q), equal to q near the goal (so both repulsive terms still vanish there for
    m > 1) but tending to 1 far from it, so the far-field repulsion is the traditional one instead
    of growing as rho_g^m.
    """
    q = (rho_g / length) ** m
    return q / (1.0 + q) if bounded else q


def goal_weight_slope(rho_g: np.ndarray, m: float, length: float, bounded: bool = False) -> np.ndarray:
    """dw/drho_g of `goal_weight`; rho_g any shape, 1/m."""
    q = (rho_g / length) ** m
    base = m * (rho_g / length) ** (m - 1.0) / length if m != 1.0 else np.full_like(q, 1.0 / length)
    return base / (1.0 + q) ** 2 if bounded else base


def repulsion_improved_potential(
    pos: np.ndarray,
    goal: np.ndarray,
    dist: np.ndarray,
    eta: float,
    rho0: float,
    m: float,
    length: float,
    margin: float = 0.0,
    bounded: bool = False,
) -> np.ndarray:
    """U_rep = sum_k 1/2 eta (1/rho_e - 1/rho0)^2 w(rho_g) for rho_e <= rho0; (n,). w: `goal_weight`.

    pos (n, 3), goal (n, 3) or (3,), dist (n, k). Used by tests (finite differences) and
    diagnostics; the planner uses the analytic gradient `repulsion_improved`.
    """
    rho = effective_distance(dist, margin)
    rho_g = np.linalg.norm(pos - goal, axis=-1)
    u = np.where(rho <= rho0, 0.5 * eta * (1.0 / rho - 1.0 / rho0) ** 2, 0.0).sum(axis=1)
    return u * goal_weight(rho_g, m, length, bounded)


def repulsion_improved(
    pos: np.ndarray,
    goal: np.ndarray,
    dist: np.ndarray,
    normal: np.ndarray,
    eta: float,
    rho0: float,
    m: float,
    length: float,
    margin: float = 0.0,
    cap: float | np.ndarray = np.inf,
    bounded: bool = False,
) -> np.ndarray:
    """Ge-Cui goal-distance-weighted repulsion F = -grad U_rep, summed over obstacles, capped.

    With w = (rho_g / length)^m and n_RG = (X_g - X)/rho_g (UAV to goal):

    - F_rep1 = eta (1/rho_e - 1/rho0) / rho_e^2 * w                    along n_OR (away)
    - F_rep2 = (m/2) eta (1/rho_e - 1/rho0)^2 * w / rho_g              along n_RG (to goal)
             = (m/2) eta (1/rho_e - 1/rho0)^2 (rho_g/length)^(m-1) / length

    ``length`` is the unit in which rho_g is measured (the planner uses rho0): the improved field
    equals the traditional one at rho_g = length, is weaker nearer the goal and stronger farther.
    For m > 1 both terms vanish at the goal; m = 1 leaves F_rep2 constant; m < 1 makes it diverge.
    ``bounded=True`` uses w = q/(1+q), q = (rho_g/length)^m (see `goal_weight`): then
    F_rep1 = eta a/rho_e^2 w and F_rep2 = 1/2 eta a^2 dw/drho_g, still the exact -grad U.

    The resultant (summed over obstacles) is capped at ``cap`` per UAV (the paper's "repulsive
    force limit"), direction kept. pos (n, 3), goal (n, 3) or (3,), dist (n, k), normal (n, k, 3)
    -> (n, 3).
    """
    rho = effective_distance(dist, margin)
    inside = rho <= rho0
    diff = goal - pos  # (n, 3), toward the goal
    rho_g = np.linalg.norm(diff, axis=-1)  # (n,)
    n_rg = diff / np.maximum(rho_g, _EPS)[:, None]
    a = np.where(inside, 1.0 / rho - 1.0 / rho0, 0.0)  # (n, k)
    w = goal_weight(rho_g, m, length, bounded)  # (n,)
    mag1 = eta * a / rho**2 * w[:, None]  # (n, k)
    mag2 = 0.5 * eta * (a**2).sum(axis=1) * goal_weight_slope(rho_g, m, length, bounded)  # (n,)
    force = np.einsum("nk,nkc->nc", mag1, normal) + mag2[:, None] * n_rg
    return saturate(force, cap)


def tie_sign(diff: np.ndarray, i_lt_j: np.ndarray, eps: float) -> np.ndarray:
    """sgn(diff) with ties (|diff| <= eps) broken by UAV index: +1 for the lower index i < j.

    diff (n, n) coordinate difference x_i - x_j, i_lt_j (n, n) bool -> (n, n) in {-1, +1}.
    Antisymmetric (s_ij = -s_ji), so a tied pair is pushed in opposite directions.
    """
    return np.where(np.abs(diff) > eps, np.sign(diff), np.where(i_lt_j, 1.0, -1.0))


def inter_uav_repulsion(
    pos: np.ndarray,
    eta_uav: float,
    influence: float,
    core: float,
    kappa: float,
    cap: float,
    tie_eps: float = 1e-6,
) -> np.ndarray:
    """Mutual UAV repulsion with the paper's out-of-plane twist (section 3.1), (n, 3) -> (n, 3).

    For each pair at centre distance l < influence: magnitude
    eta_uav (1/l_e - 1/l0_e) / l_e^2 with l_e = max(l - core, RHO_FLOOR), l0_e = influence - core
    (the classic Khatib form on the distance beyond an airframe ``core``; the paper's own
    magnitude did not survive extraction), summed over neighbours and capped at ``cap`` per UAV.
    Direction: n_ij = f_ij / |f_ij| with
    f_ij = [dx + kappa sgn(dz), dy + kappa sgn(dx), dz + kappa sgn(dy)], d = x_i - x_j, where a
    zero difference takes the sign of the UAV index order (`tie_sign`), so an exactly symmetric
    encounter is still twisted. kappa = 0 gives plain radial repulsion (no tie matters then).
    """
    n = pos.shape[0]
    d = pos[:, None, :] - pos[None, :, :]  # (n, n, 3), x_i - x_j
    l = np.linalg.norm(d, axis=-1)
    near = (l < influence) & ~np.eye(n, dtype=bool)
    if not near.any():
        return np.zeros((n, 3))
    le = np.maximum(l - core, RHO_FLOOR)
    l0e = influence - core
    mag = np.where(near, eta_uav * (1.0 / le - 1.0 / l0e) / le**2, 0.0)  # (n, n)
    if kappa != 0.0:
        idx = np.arange(n)
        lower = idx[:, None] < idx[None, :]
        sx = tie_sign(d[..., 0], lower, tie_eps)
        sy = tie_sign(d[..., 1], lower, tie_eps)
        sz = tie_sign(d[..., 2], lower, tie_eps)
        f = d + kappa * np.stack([sz, sx, sy], axis=-1)
    else:
        f = d
    fn = np.linalg.norm(f, axis=-1)
    unit = f / np.maximum(fn, _EPS)[..., None]
    return saturate(np.einsum("ij,ijc->ic", mag, unit), cap)


def limit_approach_speed(
    vel: np.ndarray, dist: np.ndarray, normal: np.ndarray, stop_at: float, decel: float
) -> np.ndarray:
    """Limit, in place, each velocity's component toward each obstacle surface to a stoppable one.

    vel (n, 3) m/s, dist (n, k) m, normal (n, k, 3) unit (from the surface to the point). The
    approach speed -v.n_k is cut to sqrt(2 decel max(dist_k - stop_at, 0)) by removing the excess
    along n_k; tangential and receding components are untouched. Obstacles are handled one after
    another (k is small), so a velocity squeezed between two surfaces satisfies both. Returns vel.
    """
    if dist.shape[1] == 0:
        return vel
    vmax = np.sqrt(2.0 * decel * np.maximum(dist - stop_at, 0.0))  # (n, k)
    speed = float(np.linalg.norm(vel, axis=1).max())
    reach = stop_at + speed * speed / (2.0 * decel)  # beyond this no limit can bind
    for k in np.flatnonzero((dist < reach).any(axis=0)):
        approach = -np.einsum("nc,nc->n", vel, normal[:, k])
        excess = np.maximum(approach - vmax[:, k], 0.0)
        vel += excess[:, None] * normal[:, k]
    return vel


def limit_pair_approach(
    vel: np.ndarray, pos: np.ndarray, stop_at: float, decel: float, reach: float
) -> np.ndarray:
    """Limit, in place, every UAV pair's closing speed to one both can still stop from.

    vel (n, 3) m/s, pos (n, 3) m. For each pair closer than `reach`, the closing speed
    -(v_i - v_j).n_ij is cut to sqrt(2 (2 decel) max(l - stop_at, 0)) (each UAV brakes at
    `decel`), each UAV taking half of the excess along n_ij; the sideways components (where the
    twist acts) are untouched. Returns vel.
    """
    n = pos.shape[0]
    d = pos[:, None, :] - pos[None, :, :]
    l = np.linalg.norm(d, axis=-1)
    near = (l < reach) & ~np.eye(n, dtype=bool)
    if not near.any():
        return vel
    unit = d / np.maximum(l, _EPS)[..., None]
    closing = -np.einsum("ijc,ijc->ij", vel[:, None, :] - vel[None, :, :], unit)
    vmax = np.sqrt(4.0 * decel * np.maximum(l - stop_at, 0.0))
    excess = np.where(near, np.maximum(closing - vmax, 0.0), 0.0)
    vel += 0.5 * np.einsum("ij,ijc->ic", excess, unit)
    return vel


def virtual_attraction(pos: np.ndarray, target: np.ndarray, phi: float) -> np.ndarray:
    """Virtual-target attraction F_vir = -phi (X - X_v); (n, 3) -> (n, 3)."""
    return -phi * (pos - target)


# ---------------------------------------------------------------------------------------------
# Hot-path kernels for the planner (50 Hz): in place on preallocated buffers, few NumPy calls.
def norms_into(vec: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Row norms of vec (n, 3) into out (n,), via einsum + sqrt (no np.linalg.norm); returns out."""
    _einsum("ij,ij->i", vec, vec, out=out)
    return np.sqrt(out, out=out)


def saturate_inplace(vec: np.ndarray, limit: np.ndarray | float, nrm: np.ndarray) -> np.ndarray:
    """Scale each row of vec (n, 3) in place to norm <= limit ((n,) or scalar); nrm (n,) scratch."""
    norms_into(vec, nrm)
    if isinstance(limit, float):
        if (max(nrm.tolist()) if nrm.shape[0] <= 64 else float(nrm.max())) <= limit:
            return vec  # nothing to scale (the common case): 3 calls instead of 6
    elif isinstance(limit, np.ndarray) and nrm.shape[0] <= 64 and all(a <= b for a, b in zip(nrm.tolist(), limit.tolist())):
        return vec  # scaling by min(1, limit/norm) = 1 would leave vec bit for bit unchanged
    np.maximum(nrm, _EPS, out=nrm)
    np.divide(limit, nrm, out=nrm)
    np.minimum(nrm, 1.0, out=nrm)
    vec *= nrm[:, None]
    return vec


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
            from controllers.planning.obstacles import ObstacleField  # same package (flight software)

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
