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

import math

import numpy as np
from numba import njit

from .budget import window_ticks
from .state import R_BLEND, R_TRAP_HEAD, SLOW_EVERY, PlanState, Slot


class ForceTrapDetector:
    def __init__(self, st: PlanState) -> None:
        self.cfg = st.config
        self.norm = np.zeros(st.n)

    def reset(self, st: PlanState) -> None:
        pass

    def restart(self, i: int) -> None:
        pass

    def candidates(self, st: PlanState, v_cmd: np.ndarray) -> np.ndarray:
        np.einsum("ij,ij->i", st.force, st.force, out=self.norm)
        return (self.norm < self.cfg.trap_force**2) & (st.d_target > self.cfg.trap_min_dist)


class WindowedTrapDetector:
    head = Slot(R_TRAP_HEAD, int)  # the ring's slot of the next sample

    def __init__(self, st: PlanState) -> None:
        self.rec = st.rec
        self.cfg = cfg = st.config
        n = st.n
        self.window = window_ticks(cfg.trap_window_s, st.dt * SLOW_EVERY)
        self.d_hist = np.zeros((n, self.window))
        self.v_hist = np.zeros((n, self.window, 3))
        self.v_sum = np.zeros((n, 3))
        self.mask = np.zeros(n, dtype=bool)
        self.count = np.zeros(n, dtype=np.int64)  # samples in each UAV's window since its restart
        self.params = np.array([cfg.trap_min_dist, cfg.trap_progress, cfg.trap_speed])
        self.kernel = st.kernel(window_step)

    def reset(self, st: PlanState) -> None:
        self.d_hist[:] = 0.0
        self.v_hist[:] = 0.0
        self.v_sum[:] = 0.0
        self.head = 0
        self.count[:] = 0

    def restart(self, i: int) -> None:
        """UAV i's window starts afresh (its virtual target was just placed or released)."""
        self.count[i] = 0

    def candidates(self, st: PlanState, v_cmd: np.ndarray) -> np.ndarray:
        """Push this sample into the ring; the mask of UAVs whose full window shows no progress."""
        self.kernel(st.d_target, v_cmd, self.d_hist, self.v_hist, self.v_sum, self.count, self.params, st.rec,
                    self.mask)
        return self.mask.copy()


# the windowed detector's parameter record `WindowedTrapDetector.params`: indices of its slots
W_MIN_DIST, W_PROGRESS, W_SPEED = 0, 1, 2


@njit(cache=True)
def window_step(d_now, v_cmd, d_hist, v_hist, v_sum, count, P, R, out):
    """WindowedTrapDetector.candidates: the sample pushed at the ring's head R[R_TRAP_HEAD] (state.py),
    out = the candidates (`windowed_trap`); in single file (R[R_BLEND] > 0) the followers' windows
    restart (they hold samples of the V only, module docstring); the head advanced."""
    head = int(R[R_TRAP_HEAD])
    windowed_trap(d_now, v_cmd, d_hist, v_hist, v_sum, head, count, P[W_MIN_DIST], P[W_PROGRESS], P[W_SPEED], out)
    if R[R_BLEND] > 0.0:
        count[1:] = 0
    R[R_TRAP_HEAD] = (head + 1) % d_hist.shape[1]


@njit(cache=True)
def windowed_trap(d_now, v_cmd, d_hist, v_hist, v_sum, head, count, min_dist, progress, speed, out):
    """Push (d_now, v_cmd) into the rings at head (v_sum: the window's sum of v_cmd); out (n,) = the
    UAVs whose full window shows less than `progress` m of progress at a mean speed below `speed`,
    farther than `min_dist` from their targets."""
    n, window = d_hist.shape
    for i in range(n):
        d_old = d_hist[i, head]
        for c in range(3):
            v_sum[i, c] -= v_hist[i, head, c]
        d_hist[i, head] = d_now[i]
        for c in range(3):
            v_hist[i, head, c] = v_cmd[i, c]
            v_sum[i, c] += v_cmd[i, c]
        full = count[i] >= window
        count[i] += 1
        mean_v = math.sqrt(v_sum[i, 0] ** 2 + v_sum[i, 1] ** 2 + v_sum[i, 2] ** 2) / window
        out[i] = full and d_now[i] > min_dist and d_old - d_now[i] < progress and mean_v < speed
