"""Stage: obstacle repulsion, Khatib (traditional) or Ge-Cui (improved) (docs/apf_math.md).

Both act on the effective surface distance rho_e = max(rho - obstacle_margin, RHO_FLOOR) (margin 0 in
the paper variant: the textbook formulas), inside the influence region rho_e <= rho0, with
a = 1/rho_e - 1/rho0 and n_OR the unit normal from the surface to the UAV:

- Khatib: F = sum_k eta a / rho_e^2 n_OR, uncapped (the traditional field as published);
- Ge-Cui: F = sum_k eta a / rho_e^2 w(rho_g) n_OR + 1/2 eta sum_k a^2 dw/drho_g n_RG, capped at
  `rep_cap` (the paper's "repulsive force limit"), rho_g the distance to the UAV's own goal slot,
  n_RG toward it; w = q = (rho_g / L)^m (literal) or q / (1 + q) (bounded, an engineered choice).

These are fused, in-place copies of `apf.repulsion_traditional` and `apf.repulsion_improved` (the
references; tests/test_planner_stages.py checks the copies against them).
"""

from __future__ import annotations

import numpy as np

from controllers.planning import apf
from controllers.planning import compiled_stages as K
from controllers.planning.apf import einsum
from controllers.planning.geometry import ObstacleGeometry
from controllers.planning.state import EPS, PlanState


class KhatibRepulsion:
    def __init__(self, st: PlanState, geometry: ObstacleGeometry) -> None:
        cfg = st.config
        self.geometry = geometry
        self.eta = cfg.eta
        self.margin = cfg.obstacle_margin
        self.inv_rho0 = 1.0 / cfg.rho0
        self.F_rep = np.zeros((st.n, 3))
        if st.compiled:
            self.force = self._force_compiled

    def _force_compiled(self, t: float, st: PlanState) -> None:
        if not self.geometry.near:
            return
        cfg = st.config
        K.obstacle_repulsion(st.dist, st.normal, self.margin, self.inv_rho0, self.eta, cfg.improved,
                             st.d_goal_slot, st.to_goal_slot, 1.0 / cfg.goal_weight_length, cfg.m,
                             cfg.goal_weight_bounded, cfg.rep_cap, st.force)

    def reset(self, st: PlanState) -> None:
        pass

    def magnitudes(self, st: PlanState) -> tuple[np.ndarray, np.ndarray]:
        """(a / rho_e^2, a) per UAV and obstacle, a = max(1/rho_e - 1/rho0, 0); in the geometry's buffers."""
        g = self.geometry
        rho, a = g.buf_a, g.buf_b
        np.subtract(st.dist, self.margin, out=rho)
        np.maximum(rho, apf.RHO_FLOOR, out=rho)  # effective distance rho_e
        np.divide(1.0, rho, out=a)
        a -= self.inv_rho0
        np.maximum(a, 0.0, out=a)  # 1/rho_e - 1/rho0 inside the influence region, else 0
        rho *= rho
        np.divide(a, rho, out=rho)  # a / rho_e^2
        return rho, a

    def force(self, t: float, st: PlanState) -> None:
        if not self.geometry.near:
            return
        mag, _ = self.magnitudes(st)
        mag *= self.eta
        einsum("nk,nkc->nc", mag, st.normal, out=self.F_rep)
        st.force += self.F_rep


class GeCuiRepulsion(KhatibRepulsion):
    def __init__(self, st: PlanState, geometry: ObstacleGeometry) -> None:
        super().__init__(st, geometry)
        cfg = st.config
        self.m = cfg.m
        self.inv_L = 1.0 / cfg.goal_weight_length
        self.bounded = cfg.goal_weight_bounded
        self.cap = cfg.rep_cap
        self.w = np.zeros(st.n)

    def force(self, t: float, st: PlanState) -> None:
        if not self.geometry.near:
            return
        mag, a = self.magnitudes(st)
        rg = st.d_goal_slot
        w = self.w  # q = (rho_g / L)^m, then w = q / (1 + q) (bounded) or q (Ge-Cui literal)
        np.multiply(rg, self.inv_L, out=w)
        np.power(w, self.m, out=w)
        # F_rep2 = 1/2 eta sum(a^2) dw/drho_g along n_RG = G / rho_g; dw/drho_g = m q / rho_g [/(1+q)^2]
        slope = self.m * w
        if self.bounded:
            qp1 = w + 1.0
            w /= qp1
            slope /= qp1 * qp1
        slope /= np.maximum(rg * rg, EPS)
        mag *= (self.eta * w)[:, None]
        Fr = self.F_rep
        einsum("nk,nkc->nc", mag, st.normal, out=Fr)  # F_rep1 along n_OR
        a *= a
        s = a.sum(axis=1)
        s *= 0.5 * self.eta
        s *= slope
        Fr += s[:, None] * st.to_goal_slot
        apf.saturate_inplace(Fr, self.cap, st.nrm)
        st.force += Fr
