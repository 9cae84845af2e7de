"""What the flight software knows about its airframe: mass, inertia, rotor layout, limits.

The simulator builds its MuJoCo model from the same numbers (`models/x2.toml`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GRAVITY = 9.81  # m/s^2, the same value as the MuJoCo model's option gravity


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body and rotor parameters of one quadrotor (SI units).

    rotor_pos: (4, 2) rotor centres in the body frame, x forward, y left, m.
    spin: (4,) +1 for a rotor spinning counter-clockwise seen from above, -1 clockwise.
      A CCW rotor's drag torque on the body is -yaw_coeff * thrust about body z.
    """

    mass: float  # kg
    inertia: tuple[float, float, float]  # kg m^2, principal, body axes
    rotor_pos: np.ndarray  # (4, 2) m
    spin: np.ndarray  # (4,)
    yaw_coeff: float  # N m per N of thrust
    thrust_max: float  # N per rotor
    motor_tau: float  # s, first-order motor lag
    allocation: np.ndarray = field(init=False)  # (4, 4): [T, Mx, My, Mz] = allocation @ f
    allocation_inv: np.ndarray = field(init=False)  # (4, 4): f = allocation_inv @ [T, Mx, My, Mz]

    def __post_init__(self) -> None:
        x, y = self.rotor_pos[:, 0], self.rotor_pos[:, 1]
        a = np.vstack([np.ones(4), y, -x, -self.spin * self.yaw_coeff])
        object.__setattr__(self, "allocation", a)
        object.__setattr__(self, "allocation_inv", np.linalg.inv(a))

    @property
    def weight(self) -> float:
        """m g, N."""
        return self.mass * GRAVITY

    @property
    def hover_thrust(self) -> float:
        """Per-rotor thrust at hover, N."""
        return self.weight / 4.0
