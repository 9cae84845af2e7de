"""The artificial-potential-field force terms derived again, vectorised NumPy: the tests' oracle for the
planner's stage kernels (controllers/planning/attraction.py, obstacle_repulsion.py, uav_repulsion.py,
virtual_targets.py, rows.py), which tests/test_planner_stages.py and tests/test_apf.py hold to them.

Pure functions of arrays; no state. Forces are in the paper's point-mass units (Table 1 gains:
K = 100, eta = 50, intra-formation eta = 10, phi = 10); the planner's stages map them to
velocities. Written from the formulas in docs/apf_math.md (the Ge-Cui force as -grad U with
`repulsion_improved_potential` beside it for finite differences), not from the kernels. Notation as in
docs/apf_math.md: rho is the distance of a point to an obstacle's surface, rho_g its distance to the
goal, rho0 the influence distance.

Safety margin (all obstacle terms): the X2-class airframe is 0.72 m tip to tip, so the paper's
0.5 m centre-to-surface threshold leaves only ~0.14 m of propeller clearance. Every obstacle term
therefore acts on the *effective* distance ``rho_e = max(rho - margin, rho_floor)``: with the
default margin of 0.4 m the potential is singular 0.4 m from the surface (not at the surface) and
already very steep at 0.5 m. The influence region is ``rho_e <= rho0`` (i.e. rho <= rho0 + margin).
``margin = 0`` gives the textbook formulas exactly.
"""

from __future__ import annotations

import numpy as np

from swarm_mj.controllers.planning.rows import RHO_FLOOR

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


def twist_directions(d: np.ndarray, kappa: float, tie_eps: float = 1e-6) -> np.ndarray:
    """The paper's twisted repulsion directions n_ij = f_ij / |f_ij| (section 3.1), (n, n, 3) -> (n, n, 3).

    f_ij = [dx + kappa sgn(dz), dy + kappa sgn(dx), dz + kappa sgn(dy)], d = x_i - x_j; a zero
    difference takes the sign of the UAV index order (`tie_sign`). kappa = 0: the radial direction.
    """
    n = d.shape[0]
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
    return f / np.maximum(fn, _EPS)[..., None]


def inter_uav_repulsion_paper(pos: np.ndarray, eta_uav: float, l_safe: float, kappa: float) -> np.ndarray:
    """The paper's inter-UAV law as printed: U_ij = sin(l), F_ij = eta_uav cos(l) for l < l_safe.

    Summed over the other followers j on every follower i (row 0, the leader, neither feels nor
    exerts it), along the twisted direction `twist_directions`; uncapped. (n, 3) -> (n, 3).
    """
    n = pos.shape[0]
    d = pos[:, None, :] - pos[None, :, :]
    l = np.linalg.norm(d, axis=-1)
    fol = np.arange(n) > 0
    pair = (l < l_safe) & fol[:, None] & fol[None, :] & ~np.eye(n, dtype=bool)
    mag = np.where(pair, eta_uav * np.cos(l), 0.0)
    return np.einsum("ij,ijc->ic", mag, twist_directions(d, kappa))


def virtual_target_attraction(pos: np.ndarray, target: np.ndarray, gain: float) -> np.ndarray:
    """F_vir = -gain (X - X_v) (potential 1/2 gain |X - X_v|^2); gain = phi phi_scale. (n, 3) -> (n, 3)."""
    return -gain * (pos - target)


def trapped_by_force(force: np.ndarray, threshold: float) -> np.ndarray:
    """The paper's local-minimum test |F_total| < threshold (Table 1: 0.1); (n, 3) -> (n,) bool."""
    return np.linalg.norm(force, axis=-1) < threshold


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
    (the classic Khatib form on the distance beyond an airframe ``core``: the engineered law; the
    paper's printed law is `inter_uav_repulsion_paper`), summed over all other UAVs, leader
    included, and capped at ``cap`` per UAV.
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
    unit = twist_directions(d, kappa, tie_eps)
    return saturate(np.einsum("ij,ijc->ic", mag, unit), cap)
