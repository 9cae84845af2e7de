"""The interfaces between the simulator and the flight software a user brings.

`Setpoints`, `Planner`: a planner is any object with ``reset(pos)`` and ``step(t, pos, vel) ->
Setpoints``; the simulator calls ``step`` at the planner rate with the swarm's estimated positions
and velocities (n, 3) and flies the setpoints it returns. The built-in APF planners and the
reference trajectories of the flight tests are two implementations among many.

`StateEstimate`, `Controller`: a controller is any object that declares the rate it runs at
(``rate_hz``) and what it outputs (``output``: rotor thrusts, or collective thrust and body torques
that the project's mixer allocates), and maps the state estimate and the setpoints to that output
(``compute``). The built-in cascade (`swarm_mj.controllers.flight.cascade`) and the geometric SE(3)
controller (`swarm_mj.controllers.flight.se3`) are two of them. A controller may also offer a fused tick
(`FusedController`: the cascade does), which the simulator then calls in place of ``compute``.
docs/api.md documents the protocols. NumPy only: this module never imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from .flight.vehicle import VehicleParams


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


ROTOR_THRUSTS = "rotor_thrusts"  # compute() -> (n, 4) N per rotor, in the airframe's rotor order (fl, fr, rl, rr)
THRUST_TORQUES = "thrust_torques"  # compute() -> (n, 4): collective thrust N, body torques Mx, My, Mz N m
ControllerOutput = Literal["rotor_thrusts", "thrust_torques"]


@dataclass
class StateEstimate:
    """What the flight software knows of the swarm, per UAV (n rows), refreshed in place every
    physics step: the truth, or the truth plus the scenario's sensor noise. Read it; never write it."""

    pos: np.ndarray  # (n, 3) m, world (x, y, z up): body origin = centre of mass
    vel: np.ndarray  # (n, 3) m/s, world
    quat: np.ndarray  # (n, 4) wxyz, body to world (body x forward, y left, z up)
    omega: np.ndarray  # (n, 3) rad/s, body frame (gyro)

    @property
    def n(self) -> int:
        return self.pos.shape[0]


@runtime_checkable
class Controller(Protocol):
    """Anything the simulator can fly as the swarm's flight controller (one object for all n UAVs).

    rate_hz: how often `compute` is called; must divide the physics rate (500 Hz). A controller with
      inner loops at lower rates runs them by decimation of its calls.
    output: ROTOR_THRUSTS or THRUST_TORQUES (see above); the simulator clips rotor thrusts to the
      rotors' range, or allocates thrust and torques with the mixer's saturation priority
      (roll/pitch > collective > yaw) when the rotors cannot give everything.
    """

    rate_hz: int
    output: ControllerOutput

    def reset(self, vehicle: VehicleParams, state: StateEstimate) -> None:
        """Start a flight: the airframe's parameters (mass, inertia, rotors, limits) and the start state."""

    def compute(self, t: float, state: StateEstimate, sp: Setpoints) -> np.ndarray:
        """Output (n, 4) for time t (s). sp.pos_sp is the planner's position setpoint extrapolated to t
        along its velocity and acceleration (the planner runs slower than the controller)."""


@runtime_checkable
class FusedController(Controller, Protocol):
    """A `Controller` that also offers a fused tick, which the simulator uses in place of `compute`.

    bind(out): the (n, 4) array of rotor commands the tick writes into (the simulator's own), once.
    tick(k, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, setpoint_age): the k-th call
      (k = 0, 1, ... at rate_hz) with the planner's own setpoints and their age in s (the controller
      extrapolates them itself); writes the rotor thrusts, already within the rotors' range, into `out`.
    target: (n, 3) m, the position setpoint it tracked at its last tick (the log's `pos_sp`).
    compiled(): optional; the state of its compiled tick for the simulator's compiled inner loop.
    """

    target: np.ndarray

    def bind(self, out: np.ndarray) -> None:
        """Write the rotor thrusts into `out` (n, 4) from now on."""

    def tick(self, k: int, pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, omega: np.ndarray,
             pos_sp: np.ndarray, vel_sp: np.ndarray, acc_sp: np.ndarray, yaw_sp: np.ndarray,
             setpoint_age: float) -> np.ndarray:
        """Rotor thrusts (n, 4) N for the k-th tick, written into the bound array."""
