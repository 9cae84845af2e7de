"""The cascaded flight controller: position -> velocity -> attitude -> body rate -> rotor thrusts.

A `controllers.protocols.Controller` (``rate_hz``, ``output``, ``reset``, ``compute``) that also
offers the fused tick of `controllers.protocols.FusedController`: the simulator calls `tick` with
the planner's own setpoints and their age, the rotor thrusts go straight into its rotor commands
(`bind`), and `compiled()` hands the same arrays to the compiled tick (`controllers.flight.compiled`).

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
from controllers.protocols import ROTOR_THRUSTS, Setpoints, StateEstimate


@dataclass(frozen=True)
class ControllerGains:
    position: PositionGains = field(default_factory=PositionGains)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    rate: RateGains = field(default_factory=RateGains)


class CascadedController:
    """Call `tick(k, ...)` once per rate-loop step k = 0, 1, 2, ...; it runs the outer loops when due."""

    name = "cascade"
    output = ROTOR_THRUSTS

    def __init__(self, vehicle: VehicleParams, n: int, gains: ControllerGains = ControllerGains(),
                 out: np.ndarray | None = None, rates: LoopRates = RATES) -> None:
        """out: optional (n, 4) array the rotor thrusts are written into (e.g. the simulation's rotor commands).
        rates: the loop rates; `tick` is called at rates.rate_hz."""
        self.vehicle = vehicle
        self.n = n
        self.gains = gains  # the design flown (read-only: the loops below hold their own parts of it)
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
        self._k = 0  # `compute`'s own tick count

    @property
    def rate_hz(self) -> int:
        return self.rates.rate_hz

    @property
    def target(self) -> np.ndarray:
        """(n, 3) m: the position setpoint the position loop tracked at its last tick."""
        return self.position.target

    def bind(self, out: np.ndarray) -> None:
        """Write the rotor thrusts into `out` (n, 4) from now on (the simulation's rotor commands)."""
        self.mixer.thrust = out

    def compiled(self):
        """The compiled tick on this controller's own arrays (`controllers.flight.compiled`; loads numba)."""
        from controllers.flight.compiled import CompiledCascade

        return CompiledCascade(self)

    def reset(self, vehicle: VehicleParams | None = None, state: StateEstimate | None = None) -> None:
        """Start a flight from `state` (its body rates seed the rate loop's derivative); the
        airframe is the one the controller was built for."""
        self.position.reset()
        self.attitude.reset()
        self.rate.reset(None if state is None else state.omega)
        self.attitude.collective[:] = self.vehicle.weight
        self._k = 0

    def compute(self, t: float, state: StateEstimate, sp: Setpoints) -> np.ndarray:
        """The protocol's call: the next tick with setpoints already extrapolated to t."""
        f = self.tick(self._k, state.pos, state.vel, state.quat, state.omega, sp.pos_sp, sp.vel_sp, sp.acc_sp,
                      sp.yaw_sp, 0.0)
        self._k += 1
        return f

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
