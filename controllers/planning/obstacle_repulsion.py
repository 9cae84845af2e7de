"""Stage: obstacle repulsion, Khatib (traditional) or Ge-Cui (improved) (docs/apf_math.md).

Both act on the effective surface distance rho_e = max(rho - obstacle_margin, RHO_FLOOR) (margin 0 in
the paper variant: the textbook formulas), inside the influence region rho_e <= rho0, with
a = 1/rho_e - 1/rho0 and n_OR the unit normal from the surface to the UAV:

- Khatib: F = sum_k eta a / rho_e^2 n_OR, uncapped (the traditional field as published);
- Ge-Cui: F = sum_k eta a / rho_e^2 w(rho_g) n_OR + 1/2 eta sum_k a^2 dw/drho_g n_RG, capped at
  `rep_cap` (the paper's "repulsive force limit"), rho_g the distance to the UAV's own goal slot,
  n_RG toward it; w = q = (rho_g / L)^m (literal) or q / (1 + q) (bounded, an engineered choice).

`obstacle_repulsion` (numba) is the one body of both laws; the stage owns its parameter record
`params` (indices `P_*`). The independent derivations (the force as -grad U, summed with NumPy) are
tests/oracles/apf.py, which tests/test_planner_stages.py holds the kernel to.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .geometry import ObstacleGeometry
from .rows import EPS, RHO_FLOOR, cap3
from .state import PlanState

# the parameter record `KhatibRepulsion.params`: indices of its slots
P_MARGIN, P_INV_RHO0, P_ETA, P_IMPROVED, P_INV_L, P_M, P_BOUNDED, P_CAP = range(8)


class KhatibRepulsion:
    improved = False

    def __init__(self, st: PlanState, geometry: ObstacleGeometry) -> None:
        cfg = st.config
        self.geometry = geometry
        self.params = np.array([cfg.obstacle_margin, 1.0 / cfg.rho0, cfg.eta, float(self.improved),
                                1.0 / cfg.goal_weight_length, cfg.m, float(cfg.goal_weight_bounded), cfg.rep_cap])
        self.kernel = st.kernel(obstacle_repulsion)

    def reset(self, st: PlanState) -> None:
        pass

    def force(self, t: float, st: PlanState) -> None:
        if self.geometry.near:
            self.kernel(st.dist, st.normal, self.params, st.d_goal_slot, st.to_goal_slot, st.force)


class GeCuiRepulsion(KhatibRepulsion):
    improved = True


@njit(cache=True)
def obstacle_repulsion(dist, normal, P, d_goal_slot, to_goal_slot, F):
    """The Khatib (P[P_IMPROVED] = 0) or Ge-Cui repulsion (module docstring), summed over the obstacles
    in index order, added to F (n, 3). dist (n, k), normal (n, k, 3) at p_ref."""
    margin, inv_rho0, eta, m, cap = P[P_MARGIN], P[P_INV_RHO0], P[P_ETA], P[P_M], P[P_CAP]
    improved, bounded, inv_L = P[P_IMPROVED] > 0.0, P[P_BOUNDED] > 0.0, P[P_INV_L]
    n, k = dist.shape
    for i in range(n):
        fx = fy = fz = 0.0
        s2 = 0.0
        for j in range(k):
            rho = max(dist[i, j] - margin, RHO_FLOOR)
            a = max(1.0 / rho - inv_rho0, 0.0)
            mag = a / (rho * rho) * eta
            fx += mag * normal[i, j, 0]
            fy += mag * normal[i, j, 1]
            fz += mag * normal[i, j, 2]
            s2 += a * a
        if improved:  # F_rep1 x w(rho_g); F_rep2 = 1/2 eta sum(a^2) dw/drho_g along n_RG
            rg = d_goal_slot[i]
            w = (rg * inv_L) ** m
            slope = m * w  # dw/drho_g = m q / rho_g [/(1+q)^2]
            if bounded:
                qp1 = w + 1.0
                w /= qp1
                slope /= qp1 * qp1
            slope /= max(rg * rg, EPS)
            fx *= w
            fy *= w
            fz *= w
            s = s2 * (0.5 * eta) * slope
            fx += s * to_goal_slot[i, 0]
            fy += s * to_goal_slot[i, 1]
            fz += s * to_goal_slot[i, 2]
            fx, fy, fz = cap3(fx, fy, fz, cap)
        F[i, 0] += fx
        F[i, 1] += fy
        F[i, 2] += fz
