"""Stages: UAV-UAV repulsion with the paper's out-of-plane twist (docs/apf_math.md, section 3.1 of the paper).

Direction (both laws): n_ij = f_ij / |f_ij|, f_ij = d + kappa [sgn dz, sgn dx, sgn dy], d = x_i - x_j
from the (filtered) measured positions; a zero difference takes the sign of the UAV index order
(`apf.tie_sign`: antisymmetric, so an exactly symmetric encounter is still twisted). kappa = 0 (the
traditional planner) gives plain radial repulsion.

- `PaperPairRepulsion`, the law as printed: U_ij = sin(l), F_ij = eta_uav cos(l) for l < l_safe, on
  every follower from every other follower (the leader neither feels nor exerts it), uncapped.
- `KhatibPairRepulsion`, the engineered law: eta_uav (1/l_e - 1/l0_e) / l_e^2 with
  l_e = max(l - uav_core, RHO_FLOOR), l0_e = uav_influence - uav_core, below uav_influence (1.3 m >
  l_safe), between every pair including the leader, capped at uav_cap per UAV. A fused copy of
  `apf.inter_uav_repulsion` (checked against it in tests/test_planner_stages.py).
"""

from __future__ import annotations

import numpy as np

from controllers.planning import apf
from controllers.planning import compiled_stages as K
from controllers.planning.apf import einsum
from controllers.planning.geometry import PairGeometry
from controllers.planning.state import EPS, PlanState

_TWIST = [2, 0, 1]  # f = d + kappa [sgn dz, sgn dx, sgn dy]


class _Twist:
    """f_ij = d_ij + kappa [sgn dz, sgn dx, sgn dy] (ties: the UAV index order) and |f_ij|."""

    def __init__(self, st: PlanState) -> None:
        cfg = st.config
        self.kappa = cfg.kappa if cfg.improved else 0.0
        idx = np.arange(st.n)
        tie = np.where(idx[:, None] < idx[None, :], 1.0, -1.0)  # sgn(0): +1 for the lower index
        self.tie3 = np.repeat(tie[..., None], 3, axis=2)
        self.P = np.zeros((3, 3))  # S @ P = kappa [sgn dz, sgn dx, sgn dy]
        for c, src in enumerate(_TWIST):
            self.P[src, c] = self.kappa

    def directions(self, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.kappa != 0.0:
            S = np.sign(D)
            tie = np.abs(D) <= 1e-6
            np.copyto(S, self.tie3, where=tie)  # ties: the sign of the UAV index order
            f = np.matmul(S, self.P)  # kappa [sgn dz, sgn dx, sgn dy]
            f += D
        else:
            f = D
        fn = np.sqrt(einsum("ijc,ijc->ij", f, f))
        np.maximum(fn, EPS, out=fn)
        return f, fn


class KhatibPairRepulsion:
    def __init__(self, st: PlanState, pairs: PairGeometry) -> None:
        cfg = st.config
        self.pairs = pairs
        self.twist = _Twist(st)
        self.influence2 = cfg.uav_influence**2
        self.core = cfg.uav_core
        self.inv_l0e = 1.0 / (cfg.uav_influence - cfg.uav_core)
        self.eta = cfg.eta_uav
        self.cap = cfg.uav_cap
        if st.compiled:
            self.force = self._force_compiled

    def _force_compiled(self, t: float, st: PlanState) -> None:
        if st.n < 2 or self.pairs.min_dist2 >= self.influence2:
            return
        K.khatib_pair_repulsion(st.pair_diff, st.pair_dist2, self.influence2, self.core, self.inv_l0e,
                                self.eta, self.twist.kappa, self.cap, st.force)

    def reset(self, st: PlanState) -> None:
        pass

    def force(self, t: float, st: PlanState) -> None:
        if st.n < 2 or self.pairs.min_dist2 >= self.influence2:
            return
        L2 = st.pair_dist2
        near = L2 < self.influence2
        le = np.sqrt(L2)
        le -= self.core
        np.maximum(le, apf.RHO_FLOOR, out=le)
        mag = 1.0 / le
        mag -= self.inv_l0e
        mag /= le * le
        mag *= self.eta * near
        f, fn = self.twist.directions(st.pair_diff)
        mag /= fn
        out = einsum("ij,ijc->ic", mag, f)
        st.force += apf.saturate_inplace(out, self.cap, st.nrm2)


class PaperPairRepulsion:
    def __init__(self, st: PlanState, pairs: PairGeometry) -> None:
        cfg = st.config
        self.pairs = pairs
        self.twist = _Twist(st)
        self.l_safe2 = cfg.l_safe**2
        self.eta = cfg.eta_uav
        fol = st.is_follower
        self.followers = (fol[:, None] & fol[None, :] & st.offdiag).astype(float)  # (n, n) pairs of followers

    def reset(self, st: PlanState) -> None:
        pass

    def force(self, t: float, st: PlanState) -> None:
        if st.n < 3 or self.pairs.min_dist2 >= self.l_safe2:
            return
        L2 = st.pair_dist2
        mag = np.cos(np.sqrt(L2))
        mag *= self.eta * (L2 < self.l_safe2) * self.followers
        f, fn = self.twist.directions(st.pair_diff)
        mag /= fn
        st.force += einsum("ij,ijc->ic", mag, f)
