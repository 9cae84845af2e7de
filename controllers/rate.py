"""Body-rate PID -> body torques. Runs at `RATE_HZ`, every physics step.

Derivative on the measured rate (no kick on set-point steps), integrator clamped. Gains are in
angular-acceleration units (rad/s^2 per rad/s) and multiplied by the inertia, so they carry over
to another airframe of the same agility. As in PX4, no gyroscopic feed-forward.

The PID is linear in its feature vector X = [rate_sp, omega, integral, omega_prev, collective]
(n, 13), so `torque = X @ K` with a constant (13, 3) matrix K. The cascade folds K and the
collective thrust into the mixer's matrices and computes rotor thrusts with two small matrix
products a step (see `controllers.cascade`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.vehicle import VehicleParams


@dataclass(frozen=True)
class RateGains:
    kp: tuple[float, float, float] = (22.0, 22.0, 14.0)  # 1/s
    ki: tuple[float, float, float] = (8.0, 8.0, 4.0)  # 1/s^2
    kd: tuple[float, float, float] = (0.25, 0.25, 0.0)  # dimensionless (s * 1/s)
    i_max: float = 6.0  # rad/s^2, integrator clamp


class RateController:
    """Vectorised over n UAVs; state: integrator and previous rate, both inside the feature buffer X."""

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
        self._kidt = np.array(gains.ki) * dt
        self._e = np.zeros((n, 3))
        self._imax = gains.i_max

    def reset(self, omega: np.ndarray | None = None) -> None:
        self.X[:] = 0.0
        if omega is not None:
            self.prev[:] = omega

    def update(self, omega: np.ndarray) -> np.ndarray:
        """Take the measured rate (n, 3) rad/s and advance the integrator; returns X (n, 13).

        Call `advance()` after the torque (X @ K) has been used, to store omega as the previous rate.
        """
        self.omega[:] = omega
        e = np.subtract(self.rate_sp, omega, out=self._e)
        e *= self._kidt
        self.integral += e
        np.minimum(self.integral, self._imax, out=self.integral)
        np.maximum(self.integral, -self._imax, out=self.integral)
        return self.X

    def advance(self) -> None:
        self.prev[:] = self.omega

    def compute(self, omega: np.ndarray) -> np.ndarray:
        """The plain form, for tests and logs: omega (n, 3) -> torque (n, 3) N m body."""
        torque = self.update(omega) @ self.K
        self.advance()
        return torque
