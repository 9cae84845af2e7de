"""How the loop calls a flight controller: through its fused tick when it offers one, else `compute`.

A drive is chosen once, when the simulation is made, so the loop itself has one controller path:
`drive.tick(i, t, sp, age)` at the controller's rate writes the rotor commands, and `drive.target`
is the position setpoint being tracked (the log's `pos_sp`).

- `FusedDrive`: a `swarm_mj.controllers.protocols.FusedController` (the built-in cascade) gets the planner's
  own setpoints and their age, extrapolates them itself and writes the rotor commands in place.
- `ComputeDrive`: any `swarm_mj.controllers.protocols.Controller` gets the setpoints extrapolated to t, and
  its output is clipped to the rotor range or allocated by the mixer.
"""

from __future__ import annotations

import numpy as np

from swarm_mj.controllers.flight.mixer import Mixer
from swarm_mj.controllers.flight.vehicle import VehicleParams
from swarm_mj.controllers.protocols import ROTOR_THRUSTS, THRUST_TORQUES, FusedController, Setpoints, StateEstimate


class FusedDrive:
    def __init__(self, controller: FusedController, state: StateEstimate, ctrl: np.ndarray) -> None:
        controller.bind(ctrl)
        self.controller, self.state = controller, state
        self.target = controller.target

    def tick(self, i: int, t: float, sp: Setpoints, age: float) -> None:
        s = self.state
        self.controller.tick(i, s.pos, s.vel, s.quat, s.omega, sp.pos_sp, sp.vel_sp, sp.acc_sp, sp.yaw_sp, age)


class ComputeDrive:
    def __init__(self, controller, state: StateEstimate, ctrl: np.ndarray, vehicle: VehicleParams) -> None:
        self.controller, self.state, self.ctrl, self.vehicle = controller, state, ctrl, vehicle
        self.name = getattr(controller, "name", type(controller).__name__)
        self.n = ctrl.shape[0]
        self.mixer = Mixer(vehicle, self.n, out=ctrl)
        self.now = Setpoints.zeros(self.n, overlays=False)  # the setpoints extrapolated to the tick
        self.target = self.now.pos_sp

    def tick(self, i: int, t: float, sp: Setpoints, age: float) -> None:
        """Setpoints extrapolated by `age` s, the controller's output into the rotor commands."""
        now = self.now
        if age > 0.0:  # as the cascade's position loop: pos_sp + vel_sp age + acc_sp age^2 / 2
            np.multiply(sp.acc_sp, 0.5 * age, out=now.pos_sp)
            now.pos_sp += sp.vel_sp
            now.pos_sp *= age
            now.pos_sp += sp.pos_sp
        else:
            now.pos_sp[:] = sp.pos_sp
        now.vel_sp[:] = sp.vel_sp
        now.acc_sp[:] = sp.acc_sp
        now.yaw_sp[:] = sp.yaw_sp
        u = np.asarray(self.controller.compute(t, self.state, now), float)
        if u.shape != (self.n, 4):
            raise ValueError(f"{self.name}.compute returned shape {u.shape}, expected ({self.n}, 4)")
        if self.controller.output == THRUST_TORQUES:
            self.mixer.allocate(u[:, 0], u[:, 1:4])
        else:
            np.clip(u, 0.0, self.vehicle.thrust_max, out=self.ctrl)


def check_controller(controller, physics_hz: int) -> int:
    """Physics steps between two calls of a protocol controller; ValueError naming what it lacks."""
    missing = [a for a in ("rate_hz", "output", "reset", "compute") if not hasattr(controller, a)]
    if missing:
        raise ValueError(f"the controller {type(controller).__name__} lacks {', '.join(missing)} "
                         "(see swarm_mj.controllers.protocols.Controller)")
    rate = controller.rate_hz
    if not (isinstance(rate, (int, float)) and rate > 0 and abs(physics_hz / rate - round(physics_hz / rate)) < 1e-9):
        raise ValueError(f"controller rate_hz = {rate!r} must divide the physics rate {physics_hz} Hz")
    if controller.output not in (ROTOR_THRUSTS, THRUST_TORQUES):
        raise ValueError(f"controller output = {controller.output!r}: {ROTOR_THRUSTS!r} or {THRUST_TORQUES!r}")
    return int(round(physics_hz / rate))


def drive_for(controller, state: StateEstimate, ctrl: np.ndarray, vehicle: VehicleParams):
    """The fused drive when the controller offers a fused tick, else the `compute` drive."""
    if isinstance(controller, FusedController):
        return FusedDrive(controller, state, ctrl)
    return ComputeDrive(controller, state, ctrl, vehicle)
