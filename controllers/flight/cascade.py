"""The cascaded flight controller: position -> velocity -> attitude -> body rate -> rotor thrusts.

Loop rates come from `controllers.flight.rates` (`RATES` unless a `LoopRates` is handed in) and are
set by decimation of the rate loop, which runs every physics step by default:

    rate_hz = 500       body-rate PID and mixer (every step)
    attitude_hz = 250   attitude P (every 2nd step)
    position_hz = 100   position P + velocity PID (every 5th step)

Everything is vectorised over n UAVs. The rate PID is linear in its feature buffer X (n, 12) and
the allocation is linear too, so a rate-loop step is one (n, 13) @ (13, 4) product straight into
the rotor commands, a range check, and the integrator update (one more small product). Only when a
rotor limit is hit are the roll/pitch + collective and yaw shares formed separately for the mixer's
priorities. The attitude setpoint (thrust direction
and yaw) is formed with the position loop; the attitude loop only closes the quaternion error. The saturation priority runs only when a rotor limit
is hit (`controllers.flight.mixer`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controllers.flight.attitude import AttitudeController, AttitudeGains
from controllers.flight.mixer import Mixer
from controllers.flight.position import PositionController, PositionGains
from controllers.flight.rate import RateController, RateGains
from controllers.flight.rates import RATES, LoopRates
from controllers.flight.vehicle import VehicleParams


@dataclass(frozen=True)
class ControllerGains:
    position: PositionGains = field(default_factory=PositionGains)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    rate: RateGains = field(default_factory=RateGains)


class CascadedController:
    """Call `tick(k, ...)` once per rate-loop step k = 0, 1, 2, ...; it runs the outer loops when due."""

    def __init__(self, vehicle: VehicleParams, n: int, gains: ControllerGains = ControllerGains(),
                 out: np.ndarray | None = None, rates: LoopRates = RATES) -> None:
        """out: optional (n, 4) array the rotor thrusts are written into (e.g. the simulation's rotor commands).
        rates: the loop rates; `tick` is called at rates.rate_hz."""
        self.vehicle = vehicle
        self.n = n
        self.rates = rates
        self.dt = rates.rate_dt
        self.att_every = rates.rate_hz // rates.attitude_hz
        self.pos_every = rates.rate_hz // rates.position_hz
        self.position = PositionController(vehicle, n, gains.position)
        self.attitude = AttitudeController(n, gains.attitude)
        self.rate = RateController(vehicle, n, self.dt, gains.rate)
        self.mixer = Mixer(vehicle, n, out)
        # the attitude stage writes straight into the rate PID's feature buffer
        self.attitude.rate_sp = self.rate.rate_sp
        self.attitude.collective = self.rate.collective
        self._w_rp = self.rate.K[:, 0:2] @ self.mixer.rp  # (13, 4)
        self._w_rp[12, :] = self.mixer.share  # collective thrust, shared evenly
        self._w_y = self.rate.K[:, 2:3] @ self.mixer.yaw  # (13, 4)
        self._w_f = self._w_rp + self._w_y  # (13, 4): X -> rotor thrusts when nothing saturates
        self._f_rp = np.zeros((n, 4))
        self._f_y = np.zeros((n, 4))
        self._pos_dt = self.pos_every * self.dt

    def reset(self, omega: np.ndarray | None = None) -> None:
        self.position.reset()
        self.attitude.reset()
        self.rate.reset(omega)
        self.attitude.collective[:] = self.vehicle.weight

    def tick(self, k: int, pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, omega: np.ndarray,
             pos_sp: np.ndarray, vel_sp: np.ndarray, acc_sp: np.ndarray, yaw_sp: np.ndarray,
             setpoint_age: float = 0.0) -> np.ndarray:
        """States (n, 3)/(n, 4) from the estimator, setpoints from the planner -> rotor thrusts (n, 4) N.

        setpoint_age: s since the planner produced the setpoints; the position loop extrapolates the
        position setpoint along the planner's velocity and acceleration by that much.
        """
        if k % self.pos_every == 0:
            f = self.position.compute(pos, vel, pos_sp, vel_sp, acc_sp, self._pos_dt, setpoint_age)
            self.attitude.set_target(f, yaw_sp)
        if k % self.att_every == 0:
            self.attitude.compute(quat)
        x = self.rate.measure(omega)
        f = np.matmul(x, self._w_f, out=self.mixer.thrust)
        if f.min() < 0.0 or f.max() > self.mixer.f_max:  # a rotor limit: shares, then the priorities
            np.matmul(x, self._w_rp, out=self._f_rp)
            np.matmul(x, self._w_y, out=self._f_y)
            self.mixer.combine(self.attitude.collective, self._f_rp, self._f_y)
            self.rate.advance(hold=self.mixer.saturated)
        else:
            self.rate.advance()
        return f
