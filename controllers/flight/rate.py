"""Body-rate PID -> body torques. Runs at `LoopRates.rate_hz`, every physics step.

Derivative on the measured rate (no kick on set-point steps), integrator clamped. Gains are in
angular-acceleration units (rad/s^2 per rad/s) and multiplied by the inertia, so they carry over
to another airframe of the same agility. As in PX4, no gyroscopic feed-forward.

The PID is linear in its feature vector X = [rate_sp, omega, integral, omega_prev, collective]
(n, 13), so `torque = X @ K` with a constant (13, 3) matrix K. The cascade folds K and the
collective thrust into the mixer's matrices and computes rotor thrusts with two small matrix
products a step: `rate_step` (numba, in place) is the one body of that step, the mixer's priorities
(`swarm_mj.controllers.flight.mixer.combine`) and the integrator update included. Its independent derivation,
vectorised NumPy, is in tests/oracles/cascade_numpy.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .mixer import combine, mn, mx
from .vehicle import VehicleParams


@dataclass(frozen=True)
class RateGains:
    kp: tuple[float, float, float] = (22.0, 22.0, 14.0)  # 1/s
    ki: tuple[float, float, float] = (8.0, 8.0, 4.0)  # 1/s^2
    kd: tuple[float, float, float] = (0.25, 0.25, 0.0)  # dimensionless (s * 1/s)
    i_max: float = 6.0  # rad/s^2, integrator clamp


@njit(cache=True)
def rate_step(omega, X, w_f, w_rp, w_y, w_i, f_rp, f_y, fmax, share, imax, saturated, out):
    """One rate-loop step for n UAVs, in place: omega into X, rotor thrusts `out` (n, 4) = X @ w_f; if a
    rotor leaves [0, fmax], the roll/pitch + collective and yaw shares (X @ w_rp, X @ w_y) go through the
    mixer's priorities (`saturated` set); then the integrator I += X @ w_i (held for the saturated
    UAVs, clamped to imax) and omega kept as the previous rate."""
    n = X.shape[0]
    lo, hi = np.inf, -np.inf
    nan = False
    for i in range(n):
        for j in range(3):
            X[i, 3 + j] = omega[i, j]
        for c in range(4):
            a = 0.0
            for r in range(13):
                a += X[i, r] * w_f[r, c]
            out[i, c] = a
            if a != a:
                nan = True
            lo = min(lo, a)
            hi = max(hi, a)
    hold = False
    if not nan and (lo < 0.0 or hi > fmax):  # a rotor limit (False with a NaN, as f.min() < 0 in NumPy)
        hold = True
        for i in range(n):
            for c in range(4):
                a = 0.0
                b = 0.0
                for r in range(13):
                    a += X[i, r] * w_rp[r, c]
                    b += X[i, r] * w_y[r, c]
                f_rp[i, c] = a
                f_y[i, c] = b
        combine(X[:, 12], f_rp, f_y, share, fmax, saturated, out)
    inew = np.empty(3)
    for i in range(n):
        for c in range(3):
            a = 0.0
            for r in range(13):
                a += X[i, r] * w_i[r, c]
            inew[c] = X[i, 6 + c] if hold and saturated[i] else a
        for c in range(3):
            X[i, 6 + c] = mx(mn(inew[c], imax), -imax)
        for c in range(3):
            X[i, 9 + c] = X[i, 3 + c]


class RateController:
    """Vectorised over n UAVs; state: integrator and previous rate, both inside the feature buffer X.

    A step (`rate_step`, with the cascade's fused thrust maps) takes omega into X, forms the rotor
    thrusts from X, then integrates (I += ki dt (sp - omega), clamped) and stores omega as the previous
    rate. The torque of a step thus uses the integral up to the previous step (one 2 ms step of lag
    on the I term, the price of a single matrix product per step).
    """

    def __init__(self, vehicle: VehicleParams, n: int, dt: float, gains: RateGains = RateGains()) -> None:
        self.gains = gains
        self.dt = dt
        self.X = np.zeros((n, 13))
        self.rate_sp = self.X[:, 0:3]  # rad/s body: written by the attitude stage
        self.omega = self.X[:, 3:6]
        self.integral = self.X[:, 6:9]  # rad/s^2
        self.prev = self.X[:, 9:12]
        self.collective = self.X[:, 12]  # N: written by the attitude stage, carried to the mixer
        j, kp, kd = np.array(vehicle.inertia), np.array(gains.kp), np.array(gains.kd) / dt
        # torque = J * (kp (sp - w) + I - kd (w - prev)) = X @ K
        k = np.zeros((13, 3))
        k[0:3] = np.diag(j * kp)
        k[3:6] = np.diag(-j * (kp + kd))
        k[6:9] = np.diag(j)
        k[9:12] = np.diag(j * kd)
        self.K = k
        # next integral = I + ki dt (sp - w) = X @ W_I
        kidt = np.array(gains.ki) * dt
        w_i = np.zeros((13, 3))
        w_i[0:3] = np.diag(kidt)
        w_i[3:6] = np.diag(-kidt)
        w_i[6:9] = np.eye(3)
        self.W_I = w_i
        self.i_max = gains.i_max

    def reset(self, omega: np.ndarray | None = None) -> None:
        self.X[:] = 0.0
        if omega is not None:
            self.prev[:] = omega
