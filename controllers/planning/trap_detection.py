"""Trap detectors for the virtual-target stage: which UAVs are stuck in a local minimum.

Both run at 10 Hz (the virtual-target stage's phase) and return candidate masks; the stage then
excludes UAVs with an engaged virtual target and, in single file, the followers.

- `ForceTrapDetector`, the paper's: |F_total| < `trap_force` (Table 1: 0.1) while the UAV is farther
  than `trap_min_dist` from its target (a UAV resting on its target also feels no force; the
  paper's point mass never rests anywhere else).
- `WindowedTrapDetector`, the engineered one: over a window of `trap_window_s`, the target distance
  fell by less than `trap_progress` and the window-mean commanded velocity is below `trap_speed`,
  the UAV farther than `trap_min_dist` from its target. Table 1's 0.1 is 1 mm/s in this planner's
  units, far below any real vehicle's noise; a stall has a small resultant and an oscillation a
  small mean, while a UAV sliding round an obstacle at speed has neither. A follower's window
  holds only samples of the V (st.column_blend == 0): in single file followers are no candidates,
  and a window that began in the column measures progress toward a target that jumped metres at
  the re-form (slalom_channel seed 8 flipped column <-> V 34 times, each flip a follower's virtual
  target fired by that jump: docs/RESULTS.md, "Harder maps").
"""

from __future__ import annotations

import numpy as np

from controllers.planning import compiled_stages as K
from controllers.planning.apf import einsum
from controllers.planning.budget import window_ticks
from controllers.planning.state import SLOW_EVERY, PlanState


class ForceTrapDetector:
    def __init__(self, st: PlanState) -> None:
        self.cfg = st.config
        self.norm = np.zeros(st.n)

    def reset(self, st: PlanState) -> None:
        pass

    def restart(self, i: int) -> None:
        pass

    def candidates(self, st: PlanState, v_cmd: np.ndarray) -> np.ndarray:
        einsum("ij,ij->i", st.force, st.force, out=self.norm)
        return (self.norm < self.cfg.trap_force**2) & (st.d_target > self.cfg.trap_min_dist)


class WindowedTrapDetector:
    def __init__(self, st: PlanState) -> None:
        self.cfg = cfg = st.config
        n = st.n
        self.window = window_ticks(cfg.trap_window_s, st.dt * SLOW_EVERY)
        self.d_hist = np.zeros((n, self.window))
        self.v_hist = np.zeros((n, self.window, 3))
        self.v_sum = np.zeros((n, 3))
        self.mask = np.zeros(n, dtype=bool)
        if st.compiled:
            self.candidates = self._candidates_compiled

    def reset(self, st: PlanState) -> None:
        self.d_hist[:] = 0.0
        self.v_hist[:] = 0.0
        self.v_sum[:] = 0.0
        self.head = 0
        self.count = np.zeros(self.d_hist.shape[0], dtype=int)

    def restart(self, i: int) -> None:
        """UAV i's window starts afresh (its virtual target was just placed or released)."""
        self.count[i] = 0

    def _candidates_compiled(self, st: PlanState, v_cmd: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        K.windowed_trap(st.d_target, v_cmd, self.d_hist, self.v_hist, self.v_sum, self.head, self.count,
                        cfg.trap_min_dist, cfg.trap_progress, cfg.trap_speed, self.mask)
        if st.column_blend > 0.0:  # the followers' windows hold samples of the V only (module docstring)
            self.count[1:] = 0
        self.head = (self.head + 1) % self.window
        return self.mask.copy()

    def candidates(self, st: PlanState, v_cmd: np.ndarray) -> np.ndarray:
        """Push this sample into the ring; the mask of UAVs whose full window shows no progress."""
        cfg, h = self.cfg, self.head
        d_now = st.d_target
        d_old = self.d_hist[:, h].copy()
        self.v_sum -= self.v_hist[:, h]
        self.d_hist[:, h] = d_now
        self.v_hist[:, h] = v_cmd
        self.v_sum += v_cmd
        self.head = (h + 1) % self.window
        full = self.count >= self.window
        self.count += 1
        if st.column_blend > 0.0:  # the followers' windows hold samples of the V only (module docstring)
            self.count[1:] = 0
        mean_v = np.sqrt(einsum("ij,ij->i", self.v_sum, self.v_sum)) / self.window
        return full & (d_now > cfg.trap_min_dist) & (d_old - d_now < cfg.trap_progress) & (mean_v < cfg.trap_speed)
