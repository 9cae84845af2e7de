"""Stage: the attractive field F_att = -K (X - X_target) (docs/apf_math.md, "Traditional APF").

X is each UAV's reference point, X_target its target (the leader's: the goal; a follower's: its
formation slot). The paper's field is unbounded (conic beyond nothing: F grows with the distance).
Engineered addition `attraction_saturation`: the horizontal part is saturated at `attraction_cap`
(= the force that commands cruise speed) and the vertical part clipped at +-cap separately (altitude
hold: a conic attraction toward a goal 40 m away would leave ~1 % of its magnitude for a vertical
error), so that the obstacle repulsion, whose cap is a multiple of the same force, can beat it.
"""

from __future__ import annotations

import numpy as np

from controllers.planning import compiled_stages as K
from controllers.planning.apf import einsum
from controllers.planning.state import EPS, PlanState


class AttractiveField:
    def __init__(self, st: PlanState) -> None:
        cfg = st.config
        self.K = cfg.K
        self.saturate = cfg.attraction_saturation
        self.cap = cfg.attraction_cap
        if st.compiled:
            self.force = self._force_compiled

    def reset(self, st: PlanState) -> None:
        pass

    def _force_compiled(self, t: float, st: PlanState) -> None:
        K.attraction(st.to_target, self.K, self.saturate, self.cap, st.force)

    def force(self, t: float, st: PlanState) -> None:
        """st.force = F_att (the first force stage: it overwrites)."""
        F, nrm = st.force, st.nrm
        np.multiply(st.to_target, self.K, out=F)
        if not self.saturate:
            return
        Fh = F[:, :2]
        einsum("ij,ij->i", Fh, Fh, out=nrm)
        np.sqrt(nrm, out=nrm)
        np.maximum(nrm, EPS, out=nrm)
        np.divide(self.cap, nrm, out=nrm)
        np.minimum(nrm, 1.0, out=nrm)
        Fh *= nrm[:, None]
        Fz = F[:, 2]
        np.maximum(Fz, -self.cap, out=Fz)  # = np.clip, without its Python wrapper
        np.minimum(Fz, self.cap, out=Fz)
