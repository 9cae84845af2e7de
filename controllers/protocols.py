"""The interfaces between the simulator and the flight software a user brings: `Setpoints`, `Planner`.

A planner is any object with ``reset(pos)`` and ``step(t, pos, vel) -> Setpoints``; the simulator
calls ``step`` at the planner rate with the swarm's estimated positions and velocities (n, 3) and
flies the setpoints it returns. The built-in APF planners and the reference trajectories of the
flight tests are two implementations among many. NumPy only: this module never imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass
class Setpoints:
    """What a planner asks of the swarm for the next planner period, per UAV (n rows).

    The four setpoint arrays are required. The overlay fields are optional diagnostics that the log,
    the plots and the video show when a planner fills them (``None``: not shown). A planner may
    allocate one `Setpoints` and fill it in place every tick; the simulator copies what it keeps.
    """

    pos_sp: np.ndarray  # (n, 3) m, world frame: position setpoint
    vel_sp: np.ndarray  # (n, 3) m/s: velocity feed-forward
    acc_sp: np.ndarray  # (n, 3) m/s^2: acceleration feed-forward
    yaw_sp: np.ndarray  # (n,) rad: heading setpoint
    slots: np.ndarray | None = None  # (n, 3) m: each UAV's current target (formation slot; leader: goal)
    virtual_target: np.ndarray | None = None  # (n, 3) m: the last virtual target placed
    vt_active: np.ndarray | None = None  # (n,) bool: a virtual target is engaged (virtual_target meaningful)
    formation_error: np.ndarray | None = None  # (n,) m: distance to the formation slot (leader: 0)

    @classmethod
    def zeros(cls, n: int, overlays: bool = True) -> "Setpoints":
        """Zeroed setpoints for n UAVs, with the overlay fields allocated when `overlays`."""
        extra = {}
        if overlays:
            extra = dict(slots=np.zeros((n, 3)), virtual_target=np.zeros((n, 3)),
                         vt_active=np.zeros(n, dtype=bool), formation_error=np.zeros(n))
        return cls(pos_sp=np.zeros((n, 3)), vel_sp=np.zeros((n, 3)), acc_sp=np.zeros((n, 3)),
                   yaw_sp=np.zeros(n), **extra)


@runtime_checkable
class Planner(Protocol):
    """Anything the simulator can fly: called once with the start positions, then at the planner rate."""

    def reset(self, pos: np.ndarray) -> None:
        """Start a flight from positions pos (n, 3) m, at rest."""

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> Setpoints:
        """Setpoints for time t (s) from the estimated positions (n, 3) m and velocities (n, 3) m/s."""
