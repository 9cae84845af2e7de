"""The cascaded flight controller: position -> velocity -> attitude -> body rate -> rotor thrusts.

A `swarm_mj.controllers.protocols.Controller` (``rate_hz``, ``output``, ``reset``, ``compute``) that also
offers the fused tick of `swarm_mj.controllers.protocols.FusedController`: the simulator calls `tick` with
the planner's own setpoints and their age, the rotor thrusts go straight into its rotor commands
(`bind`), and `compiled()` hands the same arrays to the simulator's compiled loop.

One body: `cascade_tick` (numba) composes the loops' kernels (`position_compute`, `attitude_target`,
`attitude_compute`, `rate_step` with the mixer's `combine`), each in its loop's own module, on the
loops' own arrays and public parameter records; `tick` calls it, and so does `swarm_mj.loop.engine` from
inside its compiled physics loop. The independent derivation the tests check it against (vectorised
NumPy, matrix products) is tests/oracles/cascade_numpy.py.

Loop rates come from `swarm_mj.controllers.flight.rates` (`RATES` unless a `LoopRates` is handed in) and are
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
is hit (`swarm_mj.controllers.flight.mixer`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .attitude import AttitudeController, AttitudeGains, attitude_compute, attitude_target
from .mixer import Mixer
from .position import PositionController, PositionGains, position_compute
from .rate import RateController, RateGains, rate_step
from .rates import RATES, LoopRates
from .vehicle import VehicleParams
from ..protocols import ROTOR_THRUSTS, Setpoints, StateEstimate


# the cascade's own parameter record (`CompiledCascade.params[2]`): indices of its float slots
C_POS_DT, C_FMAX, C_SHARE, C_IMAX = 0, 1, 2, 3
S_TARGET = 12  # the position loop's target in `CompiledCascade.state`


@njit(cache=True)
def cascade_tick(k, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, age, P, I, S):
    """Rate-loop step k of the cascade, in place on the arrays of S (`CompiledCascade.state`):
    P = (position params, attitude params, cascade params), I = (att_every, pos_every)."""
    (X, w_f, w_rp, w_y, w_i, f_rp, f_y, mix_sat, out, p_int, p_force, p_sat, p_target, p_free, p_ev,
     q_sp, thrust_norm) = S
    pos_p, att_p, c = P
    if k % I[1] == 0:
        position_compute(pos, vel, pos_sp, vel_sp, acc_sp, age, c[C_POS_DT], pos_p, p_int, p_force, p_sat,
                         p_target, p_free, p_ev)
        attitude_target(p_force, yaw_sp, q_sp, thrust_norm)
    if k % I[0] == 0:
        attitude_compute(quat, q_sp, thrust_norm, att_p, X[:, 0:3], X[:, 12])
    rate_step(omega, X, w_f, w_rp, w_y, w_i, f_rp, f_y, c[C_FMAX], c[C_SHARE], c[C_IMAX], mix_sat, out)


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
        w_rp = self.rate.K[:, 0:2] @ self.mixer.rp  # (13, 4)
        w_rp[12, :] = self.mixer.share  # collective thrust, shared evenly
        w_y = self.rate.K[:, 2:3] @ self.mixer.yaw  # (13, 4)
        self.thrust_maps = (w_rp + w_y, w_rp, w_y)  # X -> rotor thrusts; its roll/pitch + collective and yaw parts
        self.pos_dt = self.pos_every * self.dt
        c = np.zeros(4)  # the cascade's parameter record
        c[C_POS_DT], c[C_FMAX], c[C_SHARE], c[C_IMAX] = self.pos_dt, self.mixer.f_max, self.mixer.share, self.rate.i_max
        self.params = c
        self._fused = None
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
        self._fused = None

    def compiled(self) -> "CompiledCascade":
        """The arguments of `cascade_tick` on this controller's own arrays (the simulator's compiled loop
        calls `cascade_tick` with them)."""
        if self._fused is None:
            self._fused = CompiledCascade(self)
        return self._fused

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
        return self.compiled().tick(k, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, setpoint_age)


class CompiledCascade:
    """`cascade_tick`'s parameter records (each loop's own `params`), decimation and state arrays (the
    loops' own), for a `CascadedController`; `state[S_TARGET]` is the position loop's target."""

    def __init__(self, ctl: CascadedController) -> None:
        self.ctl = ctl
        pc, ac, rc, mx = ctl.position, ctl.attitude, ctl.rate, ctl.mixer
        self.params = (pc.params, ac.params, ctl.params)
        self.ints = np.array([ctl.att_every, ctl.pos_every], np.int64)
        # The attitude stage's outputs are views of the rate PID's X (columns 0:3 and 12): X carries them.
        assert ac.rate_sp.base is rc.X and ac.collective.base is rc.X
        w_f, w_rp, w_y = ctl.thrust_maps
        self.state = (rc.X, w_f, w_rp, w_y, rc.W_I, mx.f_rp, mx.f_y, mx.saturated, mx.thrust,
                      pc.integral, pc.force, pc.saturated, pc.target, pc.free, pc.vel_error, ac.q_sp, ac.thrust_norm)
        assert self.state[S_TARGET] is pc.target

    def tick(self, k: int, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, setpoint_age: float = 0.0):
        cascade_tick(k, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, float(setpoint_age),
                     self.params, self.ints, self.state)
        return self.ctl.mixer.thrust
