"""Stage: the noise-gated complementary filter of the measured positions (docs/planner.md, section 9).

An engineered addition (the paper's states are exact): every measured position the planner uses (V
slots, formation error, UAV-UAV terms, pair safety filter, leash) passes through it first.

Prediction x_p = x_f + (v_prev + v) dt / 2 (the measured velocities, trapezoid: no lag for a
constant acceleration); innovation e = pos - x_p. The position noise is estimated online:
s^2 = EMA of mean(e^2) over UAVs and axes, time constant `NOISE_EST_TAU_S`. While
s > `position_noise_floor` (engage; release below 2/3 of it: hysteresis) x_f = x_p + alpha e,
alpha = dt / position_filter_tau, which cuts white noise sigma to sigma sqrt(alpha / (2 - alpha))
(0.33 sigma at tau = 0.1 s, 50 Hz). Otherwise x_f = pos exactly: a clean estimate is used raw, bit
for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .state import R_PRIMED, PlanState, Slot

NOISE_EST_TAU_S = 1.0  # s, time constant of the online position-noise estimate (filter gate)
# the parameter record `PositionFilter.params`: indices of its slots
P_DT, P_BETA, P_FLOOR, P_ALPHA = 0, 1, 2, 3
# the filter's state record `PositionFilter.state`
S_NOISE_VAR, S_ENGAGED = 0, 1


class PositionFilter:
    """`apply(pos, vel)` -> the (n, 3) positions the planner uses this tick."""

    primed = Slot(R_PRIMED, bool)  # the first measurement taken as it is

    def __init__(self, st: PlanState) -> None:
        self.rec = st.rec
        cfg = st.config
        tau = cfg.position_filter_tau
        alpha = 1.0 if tau <= 0.0 else min(1.0, st.dt / tau)  # per tick (1 = raw measurements)
        self.params = np.array([st.dt, min(1.0, st.dt / NOISE_EST_TAU_S), cfg.position_noise_floor, alpha])
        self.filtered = np.zeros((st.n, 3))
        self.vel_prev = np.zeros((st.n, 3))
        self.innovation = np.zeros((st.n, 3))
        self.state = np.zeros(2)  # [noise_var (m^2, the online estimate per axis), engaged (0/1)]
        self.kernel = st.kernel(position_filter)
        self.reset(st)

    @property
    def engaged(self) -> bool:
        """The filter is engaged (noise estimate above position_noise_floor)."""
        return bool(self.state[S_ENGAGED] > 0.0)

    @property
    def noise_var(self) -> float:
        return float(self.state[S_NOISE_VAR])

    def reset(self, st: PlanState) -> None:
        self.primed = False
        self.state[:] = 0.0

    def apply(self, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        pf = self.filtered
        if not self.primed:
            pf[:] = pos
            self.vel_prev[:] = vel
            self.primed = True
            return pf
        self.kernel(pf, self.vel_prev, self.innovation, pos, vel, self.params, self.state)
        return pf


@njit(cache=True)
def position_filter(pf, vel_prev, e, pos, vel, P, state):
    """One step after priming (module docstring): prediction, innovation e, the noise gate, pf in place."""
    dt, beta, floor, alpha = P[P_DT], P[P_BETA], P[P_FLOOR], P[P_ALPHA]
    n = pos.shape[0]
    var = 0.0
    for i in range(n):
        for c in range(3):
            pf[i, c] += (vel_prev[i, c] + vel[i, c]) * (0.5 * dt)
            e[i, c] = pos[i, c] - pf[i, c]
            vel_prev[i, c] = vel[i, c]
            var += e[i, c] * e[i, c]
    var /= 3 * n
    state[S_NOISE_VAR] += beta * (var - state[S_NOISE_VAR])
    if state[S_ENGAGED] > 0.0:
        engaged = state[S_NOISE_VAR] > (2.0 / 3.0 * floor) ** 2
    else:
        engaged = state[S_NOISE_VAR] > floor * floor
    state[S_ENGAGED] = 1.0 if engaged else 0.0
    if engaged and alpha < 1.0:
        for i in range(n):
            for c in range(3):
                pf[i, c] += alpha * e[i, c]
    else:
        pf[:] = pos
