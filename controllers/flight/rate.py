"""Body-rate PID -> body torques. Runs at `LoopRates.rate_hz`, every physics step.

Derivative on the measured rate (no kick on set-point steps), integrator clamped. Gains are in
angular-acceleration units (rad/s^2 per rad/s) and multiplied by the inertia, so they carry over
to another airframe of the same agility. As in PX4, no gyroscopic feed-forward.

The PID is linear in its feature vector X = [rate_sp, omega, integral, omega_prev, collective]
(n, 13), so `torque = X @ K` with a constant (13, 3) matrix K. The cascade folds K and the
collective thrust into the mixer's matrices and computes rotor thrusts with two small matrix
products a step (see `controllers.flight.cascade`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.flight.vehicle import VehicleParams


@dataclass(frozen=True)
class RateGains:
    kp: tuple[float, float, float] = (22.0, 22.0, 14.0)  # 1/s
    ki: tuple[float, float, float] = (8.0, 8.0, 4.0)  # 1/s^2
    kd: tuple[float, float, float] = (0.25, 0.25, 0.0)  # dimensionless (s * 1/s)
    i_max: float = 6.0  # rad/s^2, integrator clamp


class RateController:
    """Vectorised over n UAVs; state: integrator and previous rate, both inside the feature buffer X.

    A step is: `measure(omega)`; use X (torque = X @ K, or the cascade's fused thrust map); then
    `advance()`, which integrates (I += ki dt (sp - omega), clamped) and stores omega as the previous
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
        self._inew = np.zeros((n, 3))
        self._imax = gains.i_max

    def reset(self, omega: np.ndarray | None = None) -> None:
        self.X[:] = 0.0
        if omega is not None:
            self.prev[:] = omega

    def measure(self, omega: np.ndarray) -> np.ndarray:
        """Take the measured rate (n, 3) rad/s into X; returns X (n, 13)."""
        self.omega[:] = omega
        return self.X

    def advance(self, hold: np.ndarray | None = None) -> None:
        """Integrate the rate error (clamped) and keep omega as the previous rate.

        hold: optional (n,) bool, UAVs whose rotors saturated this step: their integrators do not
        wind up against a torque the mixer could not give.
        """
        np.matmul(self.X, self.W_I, out=self._inew)
        if hold is not None:
            self._inew[hold] = self.integral[hold]
        np.minimum(self._inew, self._imax, out=self._inew)
        np.maximum(self._inew, -self._imax, out=self.integral)
        self.prev[:] = self.omega
