"""Stages: UAV-UAV repulsion with the paper's out-of-plane twist (docs/apf_math.md, section 3.1 of the paper).

Direction (both laws): n_ij = f_ij / |f_ij|, f_ij = d + kappa [sgn dz, sgn dx, sgn dy], d = x_i - x_j
from the (filtered) measured positions; a zero difference takes the sign of the UAV index order
(antisymmetric, so an exactly symmetric encounter is still twisted). kappa = 0 (the
traditional planner) gives plain radial repulsion.

- `PaperPairRepulsion`, the law as printed: U_ij = sin(l), F_ij = eta_uav cos(l) for l < l_safe, on
  every follower from every other follower (the leader neither feels nor exerts it), uncapped.
- `KhatibPairRepulsion`, the engineered law: eta_uav (1/l_e - 1/l0_e) / l_e^2 with
  l_e = max(l - uav_core, RHO_FLOOR), l0_e = uav_influence - uav_core, below uav_influence (1.3 m >
  l_safe), between every pair including the leader, capped at uav_cap per UAV; its one body is the
  kernel `khatib_pair_repulsion`, the stage's parameter record `params` (indices `P_*`).

The independent derivations of both laws are tests/oracles/apf.py (tests/test_planner_stages.py).
"""

from __future__ import annotations

import numpy as np

import math

from numba import njit

from .geometry import PairGeometry
from .rows import EPS, RHO_FLOOR, cap3
from .state import PlanState

# the parameter record `KhatibPairRepulsion.params`: indices of its slots
P_INFLUENCE2, P_CORE, P_INV_L0E, P_ETA, P_KAPPA, P_CAP = range(6)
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
        fn = np.sqrt(np.einsum("ijc,ijc->ij", f, f))
        np.maximum(fn, EPS, out=fn)
        return f, fn


class KhatibPairRepulsion:
    def __init__(self, st: PlanState, pairs: PairGeometry) -> None:
        cfg = st.config
        self.pairs = pairs
        self.influence2 = cfg.uav_influence**2
        kappa = cfg.kappa if cfg.improved else 0.0
        self.params = np.array([self.influence2, cfg.uav_core, 1.0 / (cfg.uav_influence - cfg.uav_core), cfg.eta_uav,
                                kappa, cfg.uav_cap])
        self.kernel = st.kernel(khatib_pair_repulsion)

    def reset(self, st: PlanState) -> None:
        pass

    def force(self, t: float, st: PlanState) -> None:
        if st.n > 1 and self.pairs.min_dist2 < self.influence2:
            self.kernel(st.pair_diff, st.pair_dist2, self.params, st.force)


@njit(cache=True, inline="always")
def _sgn_twist(d, tie):
    """sgn(d), a tie (|d| <= 1e-6) broken by the UAV index order (tie = +1 for i < j)."""
    if abs(d) <= 1e-6:
        return tie
    return 1.0 if d > 0.0 else -1.0


@njit(cache=True)
def khatib_pair_repulsion(D, L2, P, F):
    """The engineered law (module docstring) along the twisted direction, capped per UAV, added to F.
    D (n, n, 3) = x_i - x_j, L2 (n, n) = |D|^2 (diagonal: never below the influence distance)."""
    influence2, core, inv_l0e, eta, kappa, cap = P[P_INFLUENCE2], P[P_CORE], P[P_INV_L0E], P[P_ETA], P[P_KAPPA], P[P_CAP]
    n = L2.shape[0]
    for i in range(n):
        ox = oy = oz = 0.0
        for j in range(n):
            if i == j or not L2[i, j] < influence2:
                continue
            le = max(math.sqrt(L2[i, j]) - core, RHO_FLOOR)
            mag = (1.0 / le - inv_l0e) / (le * le) * eta
            dx, dy, dz = D[i, j, 0], D[i, j, 1], D[i, j, 2]
            if kappa != 0.0:
                tie = 1.0 if i < j else -1.0
                fx = dx + kappa * _sgn_twist(dz, tie)
                fy = dy + kappa * _sgn_twist(dx, tie)
                fz = dz + kappa * _sgn_twist(dy, tie)
            else:
                fx, fy, fz = dx, dy, dz
            fn = max(math.sqrt(fx * fx + fy * fy + fz * fz), EPS)
            mag /= fn
            ox += mag * fx
            oy += mag * fy
            oz += mag * fz
        ox, oy, oz = cap3(ox, oy, oz, cap)
        F[i, 0] += ox
        F[i, 1] += oy
        F[i, 2] += oz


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
        st.force += np.einsum("ij,ijc->ic", mag, f)
