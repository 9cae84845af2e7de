"""The CBF safety filter's per-tick kernel (numba): barrier constraints and their exact small QP.

Control barrier functions after Ames, Xu, Grizzle and Tabuada, "Control barrier function based
quadratic programs for safety critical systems", IEEE TAC 62(8), 2017, with the pairwise barrier
certificates of Wang, Ames and Egerstedt, "Safety barrier certificates for collisions-free
multirobot systems", IEEE T-RO 33(3), 2017. Each UAV is a single integrator p' = v at the planner's
level (its flight controller tracks the velocity). Barriers, for UAV i:

- obstacle c:   h = d_ic - D_o - m_i,      d_ic the exact surface distance, grad h = n_ic (outward normal);
- neighbour j:  h = |p_i - p_j| - D_p - (m_i + m_j) / 2, grad_i h = e_ij = (p_i - p_j) / |p_i - p_j|;
- the ground:   h = z_i - D_o - m_i,       grad h = e_z.

Each barrier is evaluated twice, at the present positions p and at the predicted ones p^ (the
delay compensation of cbf_filter.py): its value h is the smaller of the two, its gradient the one at
the present position. A gradient taken at p^ is wrong once p^ has passed a surface or a corner: a
UAV sliding along a block's face, carried by a gust, had p^ round the corner, whose face normal
left its velocity into the first face unconstrained (docs/baselines.md). With the present
gradient, each condition is the plain CBF condition of h(p) with its bound tightened (h <= h(p)).

The condition h' >= -alpha h becomes one half-space per barrier, a . v >= b:
n_ic . v >= -alpha h (the UAV alone), and e_ij . v >= -alpha h / 2 for a pair: each UAV takes half,
so the two together satisfy e_ij . (v_i - v_j) >= -alpha h (Wang et al.'s decentralised split).
The filtered velocity is the QP  min |v - v_nom|^2  s.t.  A v >= b  in R^3, solved exactly: the
optimum is the projection of v_nom onto the affine hull of some active set of at most three
linearly independent constraints (KKT, Caratheodory), so the kernel tries v_nom, then every active
set of size 1, 2 and 3, and keeps the feasible candidate nearest v_nom. When no candidate is
feasible (constraints in conflict), it keeps the candidate of least largest violation.
NumPy and numba only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .compiled_sdf import sdf_one


@njit(cache=True, inline="always")
def _violation(A, b, m, x, y, z):
    worst = 0.0
    for k in range(m):
        v = b[k] - (A[k, 0] * x + A[k, 1] * y + A[k, 2] * z)
        if v > worst:
            worst = v
    return worst


@njit(cache=True)
def project_qp(A, b, m, v0, out):
    """out (3,) = argmin |v - v0|^2 s.t. A[:m] v >= b[:m] (exact; see the module docstring).
    Returns the largest remaining violation (0 when feasible)."""
    best = np.empty(2)  # [squared distance of the best feasible candidate, least violation so far]
    out[0], out[1], out[2] = v0[0], v0[1], v0[2]
    best[1] = _violation(A, b, m, v0[0], v0[1], v0[2])
    if best[1] <= QP_TOL:
        return 0.0
    best[0] = math.inf
    idx = np.empty(3, np.int64)
    G = np.empty((3, 3))
    r = np.empty(3)
    lam = np.empty(3)
    for a in range(m):
        idx[0] = a
        _candidate(A, b, m, v0, idx, 1, G, r, lam, best, out)
        for c2 in range(a + 1, m):
            idx[1] = c2
            _candidate(A, b, m, v0, idx, 2, G, r, lam, best, out)
            for c3 in range(c2 + 1, m):
                idx[2] = c3
                _candidate(A, b, m, v0, idx, 3, G, r, lam, best, out)
    return best[1]


QP_TOL = 1e-9  # m/s: a constraint violated by less is met


@njit(cache=True, inline="always")
def _candidate(A, b, m, v0, idx, size, G, r, lam, best, out):
    """The projection of v0 onto the affine hull of constraints idx[:size]; kept in out when it is
    feasible and nearer v0 than the best so far (or, while nothing is feasible, less violating)."""
    for p in range(size):
        rp = idx[p]
        r[p] = b[rp] - (A[rp, 0] * v0[0] + A[rp, 1] * v0[1] + A[rp, 2] * v0[2])
        for q in range(size):
            rq = idx[q]
            G[p, q] = A[rp, 0] * A[rq, 0] + A[rp, 1] * A[rq, 1] + A[rp, 2] * A[rq, 2]
    if not _solve(G, r, size, lam):
        return
    x, y, z = v0[0], v0[1], v0[2]
    for p in range(size):
        rp = idx[p]
        x += lam[p] * A[rp, 0]
        y += lam[p] * A[rp, 1]
        z += lam[p] * A[rp, 2]
    viol = _violation(A, b, m, x, y, z)
    dist = (x - v0[0]) ** 2 + (y - v0[1]) ** 2 + (z - v0[2]) ** 2
    if viol <= QP_TOL:
        if best[1] > QP_TOL or dist < best[0]:
            best[0], best[1] = dist, 0.0
            out[0], out[1], out[2] = x, y, z
    elif best[1] > QP_TOL and viol < best[1]:
        best[1] = viol
        out[0], out[1], out[2] = x, y, z


@njit(cache=True, inline="always")
def _solve(G, r, size, lam):
    """lam = G^-1 r for a 1x1, 2x2 or 3x3 Gram matrix; False when (nearly) singular."""
    if size == 1:
        if G[0, 0] < 1e-12:
            return False
        lam[0] = r[0] / G[0, 0]
        return True
    if size == 2:
        det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
        if abs(det) < 1e-9:
            return False
        lam[0] = (G[1, 1] * r[0] - G[0, 1] * r[1]) / det
        lam[1] = (G[0, 0] * r[1] - G[1, 0] * r[0]) / det
        return True
    c00 = G[1, 1] * G[2, 2] - G[1, 2] * G[2, 1]
    c01 = G[1, 2] * G[2, 0] - G[1, 0] * G[2, 2]
    c02 = G[1, 0] * G[2, 1] - G[1, 1] * G[2, 0]
    det = G[0, 0] * c00 + G[0, 1] * c01 + G[0, 2] * c02
    if abs(det) < 1e-9:
        return False
    c10 = G[0, 2] * G[2, 1] - G[0, 1] * G[2, 2]
    c11 = G[0, 0] * G[2, 2] - G[0, 2] * G[2, 0]
    c12 = G[0, 1] * G[2, 0] - G[0, 0] * G[2, 1]
    c20 = G[0, 1] * G[1, 2] - G[0, 2] * G[1, 1]
    c21 = G[0, 2] * G[1, 0] - G[0, 0] * G[1, 2]
    c22 = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    lam[0] = (c00 * r[0] + c10 * r[1] + c20 * r[2]) / det
    lam[1] = (c01 * r[0] + c11 * r[1] + c21 * r[2]) / det
    lam[2] = (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det
    return True


@njit(cache=True)
def cbf_filter(pos, ahead, v_nom, nb_pos, nb_ahead, nb_ok, margin, kind, par, prm, v_out, h_min, changed):
    """Filtered velocities v_out (n, 3) from the nominal ones v_nom (n, 3).

    pos, ahead (n, 3): own positions, present and predicted; nb_pos, nb_ahead (n, n, 3), nb_ok (n, n):
    what UAV i knows of UAV j, present and predicted; margin (n,): each UAV's measured tracking error, m;
    kind, par: the packed obstacle field; prm = [alpha (1/s), obstacle (and ground) distance D_o =
    airframe radius + obstacle_margin (m), pair distance 2 airframe radius + pair_margin (m), reach (m)].
    Out: h_min (n,) the least barrier value of each UAV, changed (n,) True where the command was modified.
    """
    n = pos.shape[0]
    alpha, d_obst, d_pair, reach = prm[0], prm[1], prm[2], prm[3]
    k = kind.shape[0]
    A = np.empty((k + n + 1, 3))
    b = np.empty(k + n + 1)
    v0 = np.empty(3)
    res = np.empty(3)
    for i in range(n):
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        ax, ay, az = ahead[i, 0], ahead[i, 1], ahead[i, 2]
        hmin = min(pz, az) - d_obst - margin[i]  # the ground
        A[0, 0], A[0, 1], A[0, 2] = 0.0, 0.0, 1.0
        b[0] = -alpha * hmin
        m = 1
        for c in range(k):
            d, nx, ny, nz = sdf_one(px, py, pz, kind[c], par[c])
            d = min(d, sdf_one(ax, ay, az, kind[c], par[c])[0])
            h = d - d_obst - margin[i]
            hmin = min(hmin, h)
            if d > reach:
                continue
            A[m, 0], A[m, 1], A[m, 2] = nx, ny, nz
            b[m] = -alpha * h
            m += 1
        for j in range(n):
            if j == i or not nb_ok[i, j]:
                continue
            ex, ey, ez = px - nb_pos[i, j, 0], py - nb_pos[i, j, 1], pz - nb_pos[i, j, 2]
            dist = math.sqrt(ex * ex + ey * ey + ez * ez)
            fx, fy, fz = ax - nb_ahead[i, j, 0], ay - nb_ahead[i, j, 1], az - nb_ahead[i, j, 2]
            h = min(dist, math.sqrt(fx * fx + fy * fy + fz * fz)) - d_pair - 0.5 * (margin[i] + margin[j])
            hmin = min(hmin, h)
            if dist > reach or dist < 1e-9:
                continue
            A[m, 0], A[m, 1], A[m, 2] = ex / dist, ey / dist, ez / dist
            b[m] = -0.5 * alpha * h
            m += 1
        v0[0], v0[1], v0[2] = v_nom[i, 0], v_nom[i, 1], v_nom[i, 2]
        project_qp(A, b, m, v0, res)
        v_out[i, 0], v_out[i, 1], v_out[i, 2] = res[0], res[1], res[2]
        h_min[i] = hmin
        changed[i] = (res[0] - v0[0]) ** 2 + (res[1] - v0[1]) ** 2 + (res[2] - v0[2]) ** 2 > 1e-18
