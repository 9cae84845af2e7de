"""The closed loop: planner tick -> controller ticks -> rotor wrenches -> `mj_step`, with contacts and logs.

One policy, one engine per run. `Simulation.step(command)` is one planner tick: the controller
flies the command until the next tick (the physics steps between two ticks go to an inner-steps
object, `swarm_mj.loop.inner_steps`: compiled by default, `swarm_mj.loop.engine`, or interpreted), then the
policy judges what happened: contacts (classified, recorded once per touch), divergence, the time
limit, motor faults due by now, the goal. `Simulation.run(source, ...)` is a loop over `step` that
asks `source` for each command; `reset` / `step` / `result` give the same flight tick by tick. When
the source offers a fused planner tick and the compiled engine runs, `run` flies the ticks after the
first in the compiled loop (`_coast`: `swarm_mj.loop.engine.run_ticks`), which returns to the same
policy whenever it has work; the flight is the same bit for bit (tests/test_coast.py).

Rates come from one `swarm_mj.controllers.flight.rates.LoopRates` (`RATES` by default) and are set by decimation
of one physics step: the controller at its `rate_hz`, the planner at `planner_hz` and the log at
`log_hz`. State is read through (n, k) views of MjData's arrays, so the loop copies nothing; the
planner and the controller see it through `swarm_mj.loop.estimator` (the truth, or the truth plus noise).

The controller is any `swarm_mj.controllers.protocols.Controller` (the built-in "cascade", "se3", or a user's
object), called through `swarm_mj.loop.drives`: its fused tick when it offers one (the cascade: the
planner's own setpoints, rotor commands written in place; its compiled form runs in the compiled
engine), else `compute` with the setpoints extrapolated to the tick. The rotors are not MuJoCo
actuators: `swarm_mj.loop.rotors` integrates the motor lag and applies each UAV's rotor wrench through
`MjData.xfrc_applied` before every step (the model is built with ``actuators=False``).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import mujoco
import numpy as np

from swarm_mj.controllers.flight.cascade import CascadedController, ControllerGains
from swarm_mj.controllers.flight.rates import RATES, LoopRates
from swarm_mj.controllers.flight.vehicle import VehicleParams
from swarm_mj.controllers.protocols import Controller, Setpoints, StateEstimate
from swarm_mj import jit_notice
from swarm_mj.loop.drives import check_controller, drive_for
from swarm_mj.loop.estimator import Estimator
from swarm_mj.loop.health import ContactTracker, diverged_reason
from swarm_mj.loop.goal import GoalCheck
from swarm_mj.loop.inner_steps import CONTACT, DIVERGED, DONE, EVENT, TAIL
from swarm_mj.loop.log import ContactEvent, RunLog
from swarm_mj.plugins import BUILT_IN_CONTROLLERS  # the built-in controllers' names (swarm_mj.names)
from swarm_mj.loop.rotors import RotorLoop, RotorSet
from swarm_mj.loop.sensor_noise import SensorNoise
from swarm_mj.names import Engine, RunStatus

PHYSICS_HZ = RATES.physics_hz  # the default rates, for scripts; a Simulation uses its own `rates`
PLANNER_HZ = RATES.planner_hz
LOG_HZ = RATES.log_hz

# engine name -> "module:class" of its inner steps (imported when a run asks for it: numba loads only then)
INNER_STEPS = {Engine.COMPILED: "swarm_mj.loop.engine:CompiledSteps",
               Engine.NUMPY: "swarm_mj.loop.inner_steps:InterpretedSteps"}


class SetpointSource(Protocol):
    """What the loop flies: the swarm planner, or a reference trajectory in controller tests."""

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> object: ...


@dataclass
class RunResult:
    status: str  # "reached" | "timeout" | "collision" | "diverged"
    sim_time_s: float
    wall_time_s: float
    time_to_goal_s: float | None
    contacts: list[ContactEvent]
    log: RunLog  # trimmed to what was written
    steps: int
    reason: str = ""  # a sentence on why the run ended
    compile_s: float = 0.0  # numba compiling during the flight (a first run's kernels): not in wall_time_s


@dataclass
class Episode:
    """One flight from `Simulation.begin` to its end: what the policy keeps between two ticks."""

    duration_s: float
    n_steps: int  # physics steps of the time limit
    reached: Callable[[np.ndarray], bool] | None
    stop_on_contact: bool
    progress: Callable[[float], None] | None
    inner: object  # the inner steps (swarm_mj.loop.inner_steps)
    log: RunLog
    faults: list[tuple[float, int, float]]  # pending, in time order
    contacts: list[ContactEvent] = field(default_factory=list)
    k: int = 0  # physics steps flown
    sp: Setpoints | None = None  # the last command
    status: str | None = None  # None while flying
    reason: str = ""
    t_goal: float | None = None
    t0: float | None = None  # wall clock at the first step (after the inner loop is warm)
    wall_s: float = 0.0
    jit0: float = 0.0  # numba's compile seconds (jit_notice) at t0
    compile_s: float = 0.0  # compile seconds during the flight, left out of wall_s


class Simulation:
    """n quadrotors in one compiled MuJoCo model without actuators; UAV i's free joint is joint i, its
    rotors `ctrl[i]`, `act[i]`, `efficiency[i]` (the airframe's rotor order)."""

    def __init__(self, model: mujoco.MjModel, n_uav: int, vehicle: VehicleParams,
                 gains: ControllerGains | None = None, noise: SensorNoise = SensorNoise(),
                 seed: int = 0, rates: LoopRates = RATES, controller: str | Controller = "cascade",
                 engine: str = Engine.COMPILED) -> None:
        """controller: "cascade" (with `gains` and `rates`), "se3", or any `Controller` object. The
        built-ins' gains default to those derived from `vehicle` (`swarm_mj.model.airframe.derived_gains`,
        `derived_se3`: the X2's design scaled by time-scale similarity), so a Crazyflie's `vehicle`
        flies a Crazyflie's gains; pass `gains` to fly others.
        engine: "compiled" (the physics steps between two planner ticks in one numba call,
        `swarm_mj.loop.engine`; where it cannot run, the interpreted steps run and `engine_note` says why)
        or "numpy" (`swarm_mj.loop.inner_steps.InterpretedSteps`)."""
        self.model = model
        self.rates = rates
        # A blow-up must end the run as "diverged", not be papered over by MuJoCo's reset to qpos0.
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self.data = mujoco.MjData(model)
        self.n = n_uav
        self.vehicle = vehicle
        self._check_layout()
        if abs(model.opt.timestep * rates.physics_hz - 1.0) > 1e-9:
            raise ValueError(f"model timestep {model.opt.timestep} s does not match physics_hz = {rates.physics_hz}")
        d, n = self.data, n_uav
        self.qpos = d.qpos.reshape(n, 7)
        self.qvel = d.qvel.reshape(n, 6)
        self.pos = self.qpos[:, 0:3]  # m, world
        self.quat = self.qpos[:, 3:7]  # wxyz
        self.vel = self.qvel[:, 0:3]  # m/s, world
        self.omega = self.qvel[:, 3:6]  # rad/s, body
        self.rotors = RotorLoop(RotorSet.from_model(model, n, vehicle), d.xfrc_applied, self.quat, rates.physics_dt)
        self.ctrl = self.rotors.ctrl  # (n, 4) N, the rotor commands
        self.act = self.rotors.act  # (n, 4) N, the motor states (lagged thrusts before a fault's efficiency)
        self.efficiency = self.rotors.efficiency  # (n, 4), 1 = healthy
        # what the planner and the controller see: the truth, or the truth plus sensor noise
        self.estimator = Estimator(self.pos, self.vel, self.quat, self.omega, noise, seed)
        est = self.estimator
        self.state = StateEstimate(est.pos, est.vel, est.quat, est.omega)
        self.plan_every = rates.steps("planner")
        self.log_every = rates.steps("log")
        self._set_controller(controller, gains)
        self.contact_tracker = ContactTracker(model, n)
        self.faults: list[tuple[float, int, float]] = []  # (t, rotor index 4 uav + rotor, efficiency), time order
        self.thrust_scale = np.ones((n, 4))  # [mismatch] the true rotors' thrust per command (swarm_mj.loop.disturbances)
        self.gust = np.zeros((0, 3))  # [environment] turbulence: (steps, 3) m/s added to the steady wind per step
        self.wind_steady = model.opt.wind.copy()
        self.engine, self.engine_note = self._pick_engine(engine)
        self.flight = {"duration_s": 60.0, "reached": None, "stop_on_contact": True}  # `configure`
        self.episode: Episode | None = None
        self._start: tuple[np.ndarray, np.ndarray] | None = None

    # -- set-up -----------------------------------------------------------------------------------
    def _set_controller(self, controller: str | Controller, gains: ControllerGains | None) -> None:
        if isinstance(controller, str):
            if controller not in BUILT_IN_CONTROLLERS:
                raise ValueError(f"unknown controller {controller!r}: one of {', '.join(BUILT_IN_CONTROLLERS)} "
                                 "or an object with rate_hz, output, reset() and compute()")
            from swarm_mj.model.airframe import derived_gains, derived_se3

            if controller == "cascade":
                gains = derived_gains(self.vehicle) if gains is None else gains
                controller = CascadedController(self.vehicle, self.n, gains, rates=self.rates)
            else:
                controller = derived_se3(self.vehicle)
        self.ctl_every = check_controller(controller, self.rates.physics_hz)
        self.controller = controller
        self.controller_name = getattr(controller, "name", type(controller).__name__)
        self.drive = drive_for(controller, self.state, self.ctrl, self.vehicle)

    def _pick_engine(self, engine: str) -> tuple[str, str]:
        """(engine that runs, why the compiled one does not, or '')."""
        if engine not in INNER_STEPS:
            raise ValueError(f"engine = {engine!r}: 'compiled' or 'numpy'")
        if engine != Engine.COMPILED:
            return engine, ""
        if not callable(getattr(self.controller, "compiled", None)):
            return Engine.NUMPY, (f"the compiled loop flies controllers with a compiled fused tick (the built-in cascade): "
                             f"{self.controller_name} runs in the NumPy loop")
        if self.estimator.enabled:
            return Engine.NUMPY, "sensor noise is drawn by the estimator's NumPy stream: the NumPy loop runs"
        from swarm_mj.loop.engine import availability  # numba is imported only when the compiled loop is wanted
        why = availability()
        return (Engine.NUMPY, f"compiled loop unavailable ({why}): the NumPy loop runs") if why else (Engine.COMPILED, "")

    def _check_layout(self) -> None:
        m, n = self.model, self.n
        if m.njnt != n or any(m.jnt_type[i] != mujoco.mjtJoint.mjJNT_FREE for i in range(n)):
            raise ValueError(f"expected exactly {n} free joints (one per UAV), model has {m.njnt} joints")
        if m.nu or m.na:
            raise ValueError(f"expected a model without actuators (the loop applies the rotor forces: build the world "
                             f"with actuators=False), model has nu={m.nu}, na={m.na}")

    @property
    def pos_target(self) -> np.ndarray:
        """(n, 3) m: the position the controller tracks now (the planner's setpoint, extrapolated)."""
        return self.drive.target

    def set_thrust_scale(self, scale: np.ndarray) -> None:
        """Each rotor's true thrust per commanded thrust (n, 4), from now and after every reset."""
        self.thrust_scale[:] = scale
        self.efficiency[:] = self.thrust_scale

    def set_gusts(self, gust: np.ndarray) -> None:
        """Turbulence: gust[k] (m/s, world) is added to the steady wind during physics step k."""
        self.gust = np.ascontiguousarray(gust, dtype=float)
        self.wind_steady[:] = self.model.opt.wind  # the steady wind the gusts are added to

    def schedule_faults(self, faults: list[tuple[float, int, int, float]]) -> None:
        """Motor faults for the next runs: (t_s, uav index 0-based, rotor index 0..3, efficiency 0..1)."""
        self.faults = sorted((float(t), 4 * int(u) + int(r), float(e)) for t, u, r, e in faults)

    def configure(self, duration_s: float | None = None, reached: Callable[[np.ndarray], bool] | None = None,
                  stop_on_contact: bool | None = None) -> None:
        """The flight that `reset` + `step` fly: time limit (s; 60 until set), goal check (callable(pos) ->
        bool on the true positions, at the planner rate), whether a contact ends it."""
        for key, value in (("duration_s", duration_s), ("reached", reached), ("stop_on_contact", stop_on_contact)):
            if value is not None:
                self.flight[key] = value

    # -- a flight -------------------------------------------------------------------------------
    def reset(self, start_pos: np.ndarray | None = None, yaw: np.ndarray | float | None = None, *,
              seed: int | None = None) -> StateEstimate:
        """Every UAV hovering at rest at start_pos (n, 3), heading yaw (rad), rotors at hover thrust, the
        motor faults pending again; start_pos and yaw: those of the last reset when None. seed restarts
        the sensor-noise stream. The next `step` opens a new flight (`configure`). Returns the state."""
        if start_pos is None:
            if self._start is None:
                raise ValueError("reset(): no start positions yet (give start_pos the first time)")
            start_pos, yaw = self._start if yaw is None else (self._start[0], yaw)
        yaw = 0.0 if yaw is None else yaw
        self._start = (np.array(start_pos, float), np.array(np.broadcast_to(np.asarray(yaw, float), (self.n,))))
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        if self.gust.shape[0]:
            m.opt.wind[:] = self.wind_steady  # a turbulent run leaves its last gust in the model
        self.pos[:] = self._start[0]
        half = 0.5 * self._start[1]
        self.quat[:] = 0.0
        self.quat[:, 0] = np.cos(half)
        self.quat[:, 3] = np.sin(half)
        self.act[:] = self.vehicle.hover_thrust
        self.ctrl[:] = self.vehicle.hover_thrust
        self.efficiency[:] = self.thrust_scale  # healthy rotors again (1, or the [mismatch] scale)
        self.rotors.apply_wrench()
        if seed is not None:
            self.estimator.reseed(seed)
        self.reset_controller()
        self.episode = None
        return self.state

    def reset_controller(self) -> None:
        """Restart the controller from the current state (after `reset`, or after setting a state by hand)."""
        mujoco.mj_forward(self.model, self.data)
        self.estimator.update()
        self.controller.reset(self.vehicle, self.state)

    def begin(self, duration_s: float | None = None, *, reached: Callable[[np.ndarray], bool] | None = None,
              stop_on_contact: bool = True, progress: Callable[[float], None] | None = None,
              inner=None) -> Episode:
        """Open a flight from the current state: at most `duration_s` simulated s (None: `configure`'s),
        ended by `reached(pos)` (checked at the planner rate on the truth), a contact (unless
        `stop_on_contact` is False), divergence or the limit. inner: the inner steps to fly it with
        (None: this simulation's engine, `INNER_STEPS`)."""
        duration_s = self.flight["duration_s"] if duration_s is None else duration_s
        n_steps = int(round(duration_s * self.rates.physics_hz))
        log = RunLog(n_uav=self.n, nq=self.model.nq, dt=self.rates.log_dt, capacity=n_steps // self.log_every + 2)
        if inner is None:
            module, name = INNER_STEPS[self.engine].split(":")
            inner = getattr(importlib.import_module(module), name)(self)
        self.contact_tracker.clear()
        self.episode = Episode(duration_s, n_steps, reached, stop_on_contact, progress, inner, log, list(self.faults),
                               reason=f"goal not reached within {duration_s:g} s")
        return self.episode

    def step(self, command: Setpoints) -> str | None:
        """One planner tick: the controller flies `command` until the next tick; then the policy's checks.
        Returns None while the flight goes on, else its status ("reached", "timeout", "collision",
        "diverged"). Opens the `configure`d flight when none is open."""
        ep = self.episode
        if ep is None:
            ep = self.begin(self.flight["duration_s"], reached=self.flight["reached"],
                            stop_on_contact=self.flight["stop_on_contact"])
        if ep.status is not None:
            raise RuntimeError(f"the flight has ended ({ep.status}: {ep.reason}); reset() or begin() first")
        if ep.t0 is None:
            ep.inner.warm(command, ep.log)
            ep.t0, ep.jit0 = time.perf_counter(), jit_notice.compiled()[1]
        return self._period(ep, command)

    def _period(self, ep: Episode, command: Setpoints, first: tuple[int, int] | None = None,
                c0: int | None = None) -> str | None:
        """The physics steps of the planner period that begins at ep.k, flying `command`, then the policy's
        checks. first: what the compiled loop's `ticks` already flew of this period (its code and step,
        the log row c0 the period began at), which the policy takes over from there."""
        d, log, inner = self.data, ep.log, ep.inner
        ep.sp = command
        k = ep.k
        k_end = min((k // self.plan_every + 1) * self.plan_every, ep.n_steps)
        c0 = log.count if c0 is None else c0
        while k < k_end:
            code, kr = inner.steps(k, k_end, command, log) if first is None else first
            first = None
            if code == DIVERGED:
                self._finish(ep, RunStatus.DIVERGED, self._diverged() or f"diverged at t = {d.time:.3f} s")
                break
            if (kr if code == CONTACT else k_end) > k:  # the steps before were free of contacts
                self.contact_tracker.clear()
            if code == DONE:
                k = k_end
                break
            bad = self._diverged()  # a NaN state makes contacts of its own: diverged wins
            if bad:
                self._finish(ep, RunStatus.DIVERGED, bad)
                break
            if self.contact_tracker.check(d, ep.contacts) and ep.stop_on_contact:
                c = ep.contacts[0]  # the first event, as the video names it (several may start in one step)
                self._finish(ep, RunStatus.COLLISION, f"contact {c.a} / {c.b} at t = {d.time:.3f} s")
                self._record_row(log)
                break
            k = kr + 1
        ep.k = k
        log.fill_setpoints(c0, log.count, command)
        if ep.progress is not None and log.count // self.rates.log_hz > c0 // self.rates.log_hz:
            ep.progress(d.time)
        if ep.status is None:
            if k >= ep.n_steps:
                self._finish(ep, RunStatus.TIMEOUT, ep.reason)
            else:
                self._apply_faults(ep.faults)
                if ep.reached is not None and ep.reached(self.pos):  # judged on the truth
                    ep.t_goal = float(d.time)
                    self._finish(ep, RunStatus.REACHED, "goal reached")
        return ep.status

    def run(self, source: SetpointSource, duration_s: float, *, reached=None, stop_on_contact: bool = True,
            progress=None) -> RunResult:
        """Fly `source` for at most `duration_s` simulated seconds: `begin`, then `step` with
        `source.step(t, pos, vel)` at every planner tick until the flight ends.

        reached: optional callable(pos) -> bool, checked at the planner rate; True ends the run ("reached").
        progress: optional callable(sim_time_s) called about once per simulated second.
        """
        ep = self.begin(duration_s, reached=reached, stop_on_contact=stop_on_contact, progress=progress)
        d, pos, vel = self.data, self.estimator.pos, self.estimator.vel
        tick = self._coasting(source, ep)
        status = self.step(source.step(d.time, pos, vel))
        if tick is not None and status is None:
            status = self._coast(ep, tick)
        while status is None:
            status = self.step(source.step(d.time, pos, vel))
        return self.result()

    def _coasting(self, source: SetpointSource, ep: Episode):
        """The planner's fused tick when the compiled loop can fly the flight after its first tick itself,
        planner ticks included (`_coast`), else None: it needs the compiled inner steps, the built-in
        goal check (or none), and a planner whose `fused_tick()` offers one."""
        offer = getattr(type(source), "fused_tick", None)  # its class's own: a wrapper's __getattr__ (the safety
        if not callable(offer) or not hasattr(ep.inner, "ticks"):  # filter, the comms link) must not skip its step
            return None
        if ep.reached is not None and not isinstance(ep.reached, GoalCheck):
            return None
        tick = offer(source)
        if tick is not None:
            ep.inner.warm_ticks(ep.log)  # before the flight's clock starts, as the inner steps' own `warm`
        return tick

    def _coast(self, ep: Episode, tick) -> str | None:
        """The flight from ep.k on through the compiled loop's `ticks`: planner periods, each opened by
        the planner's fused tick, in one numba call for as long as the policy has nothing to do; at
        each return the policy acts exactly as `step` would (`_period`)."""
        d, out = self.data, tick.st.out
        rows = self.rates.log_hz if ep.progress is not None else 0
        status = None
        while status is None:
            k_in = ep.k
            code, k, ev, c0 = ep.inner.ticks(ep.k, ep.n_steps, tick, ep.reached, rows, ep.faults, ep.log)
            start = k if code == EVENT else ((k - 1 if code == TAIL else k) // self.plan_every) * self.plan_every
            if start > k_in:  # whole periods flew without a contact: every touch has ended, as the per-tick
                self.contact_tracker.clear()  # path's `_period` says after each of them
            ep.k = start
            if code == EVENT:  # the tick at k returned events: Python's part of the tick, then the period
                tick.after(d.time, ev)
                status = self._period(ep, out)
            else:  # inside (CONTACT, DIVERGED) or at the end (TAIL: flown) of the period that began at row c0
                status = self._period(ep, out, first=(DONE, k) if code == TAIL else (code, k), c0=c0)
        return status

    def result(self) -> RunResult:
        """The flight's result (a flight still in progress reads as a timeout at the current time)."""
        ep, d = self.episode, self.data
        if ep is None:
            raise RuntimeError("no flight yet: step() or run() first")
        status, reason = ep.status, ep.reason
        wall, jit = ep.wall_s, ep.compile_s
        if status is None:
            status, reason = RunStatus.TIMEOUT, f"stopped by the caller at t = {d.time:.3f} s"
            wall, jit = self._flight_wall(ep) if ep.t0 is not None else (0.0, 0.0)
        contacts = ep.contacts
        if contacts and status in (RunStatus.REACHED, RunStatus.TIMEOUT):  # only with stop_on_contact=False
            status, reason = RunStatus.COLLISION, f"{len(contacts)} contact(s), the first {contacts[0].a} / {contacts[0].b} " \
                f"at t = {contacts[0].t:.3f} s (the run went on: {reason})"
        log, c = ep.log, ep.log.count
        if c == 0 or log.t[c - 1] < d.time - 1e-9:  # the final state, once
            self._record_row(log)
            if ep.sp is not None:
                log.fill_setpoints(c, log.count, ep.sp)
        return RunResult(status=status, sim_time_s=float(d.time), wall_time_s=wall, time_to_goal_s=ep.t_goal,
                         contacts=list(contacts), log=log.trimmed(),
                         steps=int(round(d.time * self.rates.physics_hz)), reason=reason, compile_s=jit)

    # -- the policy's parts -----------------------------------------------------------------------
    def _finish(self, ep: Episode, status: str, reason: str) -> None:
        ep.status, ep.reason = status, reason
        ep.wall_s, ep.compile_s = self._flight_wall(ep)

    @staticmethod
    def _flight_wall(ep: Episode) -> tuple[float, float]:
        """(wall seconds since the first step less numba's compiling in them, those compile seconds)."""
        jit = jit_notice.compiled()[1] - ep.jit0
        return time.perf_counter() - ep.t0 - jit, jit

    def _apply_faults(self, faults: list[tuple[float, int, float]]) -> None:
        """Apply (and pop) the pending faults that are due by now."""
        while faults and self.data.time >= faults[0][0] - 1e-9:
            _, rotor, eff = faults.pop(0)
            self.efficiency.flat[rotor] = eff * self.thrust_scale.flat[rotor]

    def _record_row(self, log: RunLog) -> None:
        log.record(self.data.time, self.data.qpos, self.pos, self.vel, self.quat, self.omega, self.ctrl, self.act,
                   self.drive.target)

    def _diverged(self) -> str:
        return diverged_reason(self.data, self.pos, self.vel)
