"""`SensorNoise`: the estimate errors a scenario's [sensors] table asks for (plain data).

The scenario (input) and the estimator (the loop) both use it; it knows nothing of either.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the estimate errors (white, per step, independent per axis)."""

    position_m: float = 0.0
    velocity_mps: float = 0.0
    attitude_rad: float = 0.0
    gyro_rads: float = 0.0

    @property
    def enabled(self) -> bool:
        return any(v > 0.0 for v in (self.position_m, self.velocity_mps, self.attitude_rad, self.gyro_rads))
