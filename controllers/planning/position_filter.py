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

from controllers.planning import compiled_stages as K
from controllers.planning.apf import einsum
from controllers.planning.state import PlanState

NOISE_EST_TAU_S = 1.0  # s, time constant of the online position-noise estimate (filter gate)


class PositionFilter:
    """`apply(pos, vel)` -> the (n, 3) positions the planner uses this tick."""

    def __init__(self, st: PlanState) -> None:
        cfg = st.config
        self.dt = st.dt
        tau = cfg.position_filter_tau
        self.alpha = 1.0 if tau <= 0.0 else min(1.0, st.dt / tau)  # per tick (1 = raw measurements)
        self.noise_beta = min(1.0, st.dt / NOISE_EST_TAU_S)
        self.floor = cfg.position_noise_floor
        self.filtered = np.zeros((st.n, 3))
        self.vel_prev = np.zeros((st.n, 3))
        self.innovation = np.zeros((st.n, 3))
        self.compiled = st.compiled
        self._state = np.zeros(2)  # [noise_var, engaged] for the compiled kernel
        self.reset(st)

    def reset(self, st: PlanState) -> None:
        self.primed = False
        self.engaged = False  # the filter is engaged (noise estimate above position_noise_floor)
        self.noise_var = 0.0  # m^2, online estimate of the position noise variance per axis

    def apply(self, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        pf, e = self.filtered, self.innovation
        if not self.primed:
            pf[:] = pos
            self.vel_prev[:] = vel
            self.primed = True
            return pf
        if self.compiled:
            sc = self._state
            sc[0], sc[1] = self.noise_var, 1.0 if self.engaged else 0.0
            K.position_filter(pf, self.vel_prev, e, pos, vel, self.dt, self.noise_beta, self.floor,
                              self.alpha, sc)
            self.noise_var, self.engaged = float(sc[0]), bool(sc[1] > 0.0)
            return pf
        np.add(self.vel_prev, vel, out=e)
        e *= 0.5 * self.dt
        pf += e  # prediction
        np.subtract(pos, pf, out=e)  # innovation
        self.vel_prev[:] = vel
        var = float(einsum("ij,ij->", e, e)) / e.size
        self.noise_var += self.noise_beta * (var - self.noise_var)
        if self.engaged:
            self.engaged = self.noise_var > (2.0 / 3.0 * self.floor) ** 2
        else:
            self.engaged = self.noise_var > self.floor * self.floor
        if self.engaged and self.alpha < 1.0:
            e *= self.alpha
            pf += e
        else:
            pf[:] = pos
        return pf
