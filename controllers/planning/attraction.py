"""Stage: the attractive field F_att = -K (X - X_target) (docs/apf_math.md, "Traditional APF").

X is each UAV's reference point, X_target its target (the leader's: the goal; a follower's: its
formation slot). The paper's field is unbounded (conic beyond nothing: F grows with the distance).
Engineered addition `attraction_saturation`: the horizontal part is saturated at `attraction_cap`
(= the force that commands cruise speed) and the vertical part clipped at +-cap separately (altitude
hold: a conic attraction toward a goal 40 m away would leave ~1 % of its magnitude for a vertical
error), so that the obstacle repulsion, whose cap is a multiple of the same force, can beat it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .rows import EPS
from .state import PlanState

# the parameter record `AttractiveField.params`: indices of its slots
P_K, P_SATURATE, P_CAP = 0, 1, 2


class AttractiveField:
    def __init__(self, st: PlanState) -> None:
        cfg = st.config
        self.params = np.array([cfg.K, float(cfg.attraction_saturation), cfg.attraction_cap])
        self.kernel = st.kernel(attraction)

    def reset(self, st: PlanState) -> None:
        pass

    def force(self, t: float, st: PlanState) -> None:
        """st.force = F_att (the first force stage: it overwrites)."""
        self.kernel(st.to_target, self.params, st.force)


@njit(cache=True)
def attraction(to_target, P, F):
    """F = K to_target; with saturation its xy part scaled to norm <= cap and z clipped at +-cap."""
    K, saturate, cap = P[P_K], P[P_SATURATE] > 0.0, P[P_CAP]
    for i in range(F.shape[0]):
        fx, fy, fz = to_target[i, 0] * K, to_target[i, 1] * K, to_target[i, 2] * K
        if saturate:
            s = min(cap / max(math.sqrt(fx * fx + fy * fy), EPS), 1.0)
            fx *= s
            fy *= s
            fz = min(max(fz, -cap), cap)
        F[i, 0], F[i, 1], F[i, 2] = fx, fy, fz
