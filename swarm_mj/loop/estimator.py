"""What the flight software is told about the vehicles: the true state, or the true state plus noise.

The planner and the controller read their states from an `Estimator`, never from MjData. With no
noise configured its arrays *are* the (n, k) views of MjData, so a noise-free run copies nothing.
With noise, `update()` refreshes its own buffers every physics step from the truth plus white
Gaussian noise drawn from the run's own stream (`SeedSequence([seed, 2])`), so a seed replays the
same noise. Attitude noise is a small random rotation, applied on the right (body frame).
"""

from __future__ import annotations

import numpy as np

from swarm_mj.controllers.flight.rotations import quat_mul
from swarm_mj.loop.sensor_noise import SensorNoise


class Estimator:
    """pos (n, 3) m, vel (n, 3) m/s, quat (n, 4) wxyz, omega (n, 3) rad/s body: the estimates."""

    def __init__(self, pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, omega: np.ndarray,
                 noise: SensorNoise = SensorNoise(), seed: int = 0) -> None:
        self.noise = noise
        self.enabled = noise.enabled
        self._truth = (pos, vel, quat, omega)
        if not self.enabled:
            self.pos, self.vel, self.quat, self.omega = pos, vel, quat, omega
            return
        n = pos.shape[0]
        self.pos, self.vel = np.zeros((n, 3)), np.zeros((n, 3))
        self.quat, self.omega = np.zeros((n, 4)), np.zeros((n, 3))
        self._z = np.zeros((n, 12))  # standard normal draws: pos, vel, attitude, gyro
        self._dq = np.zeros((n, 4))
        self._dq[:, 0] = 1.0
        self._sigma = np.repeat([noise.position_m, noise.velocity_mps, 0.5 * noise.attitude_rad, noise.gyro_rads], 3)
        self.reseed(seed)

    def reseed(self, seed: int) -> None:
        """Restart the noise stream and draw the first estimate: a seed gives the same draws again, as
        from a new Estimator (no-op without noise)."""
        if self.enabled:
            self.rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
            self.update()

    def update(self) -> None:
        """Refresh the estimates from the truth (only when noise is on; otherwise they are the truth)."""
        if not self.enabled:
            return
        pos, vel, quat, omega = self._truth
        z = self.rng.standard_normal(out=self._z)
        z *= self._sigma
        np.add(pos, z[:, 0:3], out=self.pos)
        np.add(vel, z[:, 3:6], out=self.vel)
        np.add(omega, z[:, 9:12], out=self.omega)
        # q_est = q * [1, d/2] normalised: a small rotation about a random body axis
        dq = self._dq
        dq[:, 1:] = z[:, 6:9]
        q = quat_mul(quat, dq, out=self.quat)
        q /= np.sqrt(np.einsum("ij,ij->i", q, q))[:, None]
