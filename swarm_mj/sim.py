"""The closed loop: planner tick -> controller ticks -> rotor wrenches -> `mj_step`, with contacts and logs.

Rates come from one `controllers.flight.rates.LoopRates` (`RATES` by default) and are set by decimation
of one physics step: the rate loop runs every step, the attitude and position loops as
`controllers.flight.cascade` says, the planner at `planner_hz` and the log at `log_hz`. State is read through (n, k) views of MjData's arrays, so the loop copies nothing; the planner
and the controller see it through `swarm_mj.estimator` (the truth, or the truth plus sensor noise).

The planner (anything with `step(t, pos, vel) -> setpoints`) gets positions and velocities only,
never MuJoCo state. The controller is the built-in cascade (its fused fast path writes the rotor
commands in place), or any `controllers.protocols.Controller` (the built-in "se3" or a user's object): called
at its `rate_hz` with the state estimate and the setpoints, its rotor thrusts are clipped to the
rotor range, or its collective thrust and body torques allocated by the mixer. The rotors are not
MuJoCo actuators: `swarm_mj.rotors` integrates the motor lag and applies each UAV's rotor wrench
through `MjData.xfrc_applied` before every step (the model is built with ``actuators=False``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from controllers.flight.cascade import CascadedController, ControllerGains
from controllers.flight.mixer import Mixer
from controllers.flight.rates import RATES, LoopRates
from controllers.flight.se3 import SE3Controller
from controllers.flight.vehicle import VehicleParams
from controllers.protocols import ROTOR_THRUSTS, THRUST_TORQUES, Controller, Setpoints, StateEstimate
from swarm_mj.estimator import Estimator
from swarm_mj.rotors import RotorLoop, RotorSet
from swarm_mj.limits import MAX_ALTITUDE_M, MAX_SPEED_MPS  # beyond these a UAV has diverged
from swarm_mj.sensor_noise import SensorNoise
from swarm_mj.log import ContactEvent, RunLog

PHYSICS_HZ = RATES.physics_hz  # the default rates, for scripts; a Simulation uses its own `rates`
PLANNER_HZ = RATES.planner_hz
LOG_HZ = RATES.log_hz

BUILT_IN_CONTROLLERS = ("cascade", "se3")


_INSTABILITY = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)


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


class Simulation:
    """n quadrotors in one compiled MuJoCo model without actuators; UAV i's free joint is joint i, its
    rotors `ctrl[i]`, `act[i]`, `efficiency[i]` (the airframe's rotor order)."""

    def __init__(self, model: mujoco.MjModel, n_uav: int, vehicle: VehicleParams,
                 gains: ControllerGains = ControllerGains(), noise: SensorNoise = SensorNoise(),
                 seed: int = 0, rates: LoopRates = RATES, controller: str | Controller = "cascade",
                 engine: str = "compiled") -> None:
        """controller: "cascade" (with `gains` and `rates`), "se3", or any `Controller` object.
        engine: "compiled" (the built-in cascade and mj_step in one numba call per planner tick,
        `swarm_mj.engine`; where it cannot run, the NumPy loop runs and `engine_note` says why) or "numpy"."""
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
        self._set_controller(controller, gains)
        self.plan_every = rates.steps("planner")
        self.log_every = rates.steps("log")
        self.rate_every = rates.steps("rate")
        # geom id -> UAV index (or -1), for contact classification
        root = model.body_rootid[model.geom_bodyid]
        self._uav_of_body = {model.jnt_bodyid[i]: i for i in range(n)}
        self.geom_uav = np.array([self._uav_of_body.get(int(r), -1) for r in root])
        self.geom_names = [model.geom(i).name or f"geom{i}" for i in range(model.ngeom)]
        self.faults: list[tuple[float, int, float]] = []  # (t, rotor index 4 uav + rotor, efficiency), time order
        self.thrust_scale = np.ones((n, 4))  # [mismatch] the true rotors' thrust per command (swarm_mj.disturbances)
        self.gust = np.zeros((0, 3))  # [environment] turbulence: (steps, 3) m/s added to the steady wind per step
        self.wind_steady = model.opt.wind.copy()
        self.engine, self.engine_note = self._pick_engine(engine)

    def _pick_engine(self, engine: str) -> tuple[str, str]:
        """(engine that runs, why the compiled one does not, or '')."""
        if engine not in ("compiled", "numpy"):
            raise ValueError(f"engine = {engine!r}: 'compiled' or 'numpy'")
        if engine == "numpy":
            return "numpy", ""
        if not self.fast:
            return "numpy", f"the compiled loop flies the built-in cascade only: {self.controller_name} runs in the NumPy loop"
        if self.estimator.enabled:
            return "numpy", "sensor noise is drawn by the estimator's NumPy stream: the NumPy loop runs"
        from swarm_mj.engine import availability  # numba is imported only when the compiled loop is wanted
        why = availability()
        return ("numpy", f"compiled loop unavailable ({why}): the NumPy loop runs") if why else ("compiled", "")

    def _set_controller(self, controller: str | Controller, gains: ControllerGains) -> None:
        self.fast = isinstance(controller, str) and controller == "cascade"
        if self.fast:  # the built-in cascade: fused rate loop + mixer writing the rotor commands in place
            self.controller = CascadedController(self.vehicle, self.n, gains, out=self.ctrl, rates=self.rates)
            self.controller_name = "cascade"
            return
        if isinstance(controller, str):
            if controller != "se3":
                raise ValueError(f"unknown controller {controller!r}: one of {', '.join(BUILT_IN_CONTROLLERS)} "
                                 "or an object with rate_hz, output, reset() and compute()")
            controller = SE3Controller()
        missing = [a for a in ("rate_hz", "output", "reset", "compute") if not hasattr(controller, a)]
        if missing:
            raise ValueError(f"the controller {type(controller).__name__} lacks {', '.join(missing)} "
                             "(see controllers.protocols.Controller)")
        rate, hz = controller.rate_hz, self.rates.physics_hz
        if not (isinstance(rate, (int, float)) and rate > 0 and abs(hz / rate - round(hz / rate)) < 1e-9):
            raise ValueError(f"controller rate_hz = {rate!r} must divide the physics rate {hz} Hz")
        if controller.output not in (ROTOR_THRUSTS, THRUST_TORQUES):
            raise ValueError(f"controller output = {controller.output!r}: {ROTOR_THRUSTS!r} or {THRUST_TORQUES!r}")
        self.controller = controller
        self.controller_name = getattr(controller, "name", type(controller).__name__)
        self.ctl_every = int(round(hz / rate))
        self.mixer = Mixer(self.vehicle, self.n, out=self.ctrl)
        self._sp_now = Setpoints.zeros(self.n, overlays=False)  # the setpoints extrapolated to the tick

    def reset_controller(self) -> None:
        """Restart the controller from the current state (after `reset`, or after setting a state by hand)."""
        mujoco.mj_forward(self.model, self.data)
        self.estimator.update()
        if self.fast:
            self.controller.reset(self.estimator.omega)
        else:
            self.controller.reset(self.vehicle, self.state)

    def _user_tick(self, t: float, sp, age: float) -> None:
        """A protocol controller's tick: setpoints extrapolated by `age` s, output into the rotor commands."""
        now = self._sp_now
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
            raise ValueError(f"{self.controller_name}.compute returned shape {u.shape}, expected ({self.n}, 4)")
        if self.controller.output == THRUST_TORQUES:
            self.mixer.allocate(u[:, 0], u[:, 1:4])
        else:
            np.clip(u, 0.0, self.vehicle.thrust_max, out=self.ctrl)

    @property
    def pos_target(self) -> np.ndarray:
        """(n, 3) m: the position the controller tracks now (the planner's setpoint, extrapolated)."""
        return self.controller.position.target if self.fast else self._sp_now.pos_sp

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

    def _check_layout(self) -> None:
        m, n = self.model, self.n
        if m.njnt != n or any(m.jnt_type[i] != mujoco.mjtJoint.mjJNT_FREE for i in range(n)):
            raise ValueError(f"expected exactly {n} free joints (one per UAV), model has {m.njnt} joints")
        if m.nu or m.na:
            raise ValueError(f"expected a model without actuators (the loop applies the rotor forces: build the world "
                             f"with actuators=False), model has nu={m.nu}, na={m.na}")

    def reset(self, start_pos: np.ndarray, yaw: np.ndarray | float = 0.0) -> None:
        """Every UAV hovering at rest at start_pos (n, 3), heading yaw (rad), rotors at hover thrust."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        if self.gust.shape[0]:
            m.opt.wind[:] = self.wind_steady  # a turbulent run leaves its last gust in the model
        self.pos[:] = start_pos
        half = 0.5 * np.broadcast_to(np.asarray(yaw, float), (self.n,))
        self.quat[:] = 0.0
        self.quat[:, 0] = np.cos(half)
        self.quat[:, 3] = np.sin(half)
        self.act[:] = self.vehicle.hover_thrust
        self.ctrl[:] = self.vehicle.hover_thrust
        self.efficiency[:] = self.thrust_scale  # healthy rotors again (1, or the [mismatch] scale)
        self.rotors.apply_wrench()
        self.reset_controller()

    def run(self, source: SetpointSource, duration_s: float, *, reached=None, stop_on_contact: bool = True,
            progress=None) -> RunResult:
        """Fly `source` for at most `duration_s` simulated seconds.

        reached: optional callable(pos) -> bool, checked at the planner rate; True ends the run ("reached").
        progress: optional callable(sim_time_s) called about once per simulated second.
        """
        if self.engine == "compiled":
            from swarm_mj.engine import run_compiled
            return run_compiled(self, source, duration_s, reached=reached, stop_on_contact=stop_on_contact,
                                progress=progress)
        m, d, ctl, n = self.model, self.data, self.controller, self.n
        fast = self.fast
        ctl_every = self.rate_every if fast else self.ctl_every
        hz = self.rates.physics_hz
        n_steps = int(round(duration_s * hz))
        log = RunLog(n_uav=n, nq=m.nq, dt=self.rates.log_dt, capacity=n_steps // self.log_every + 2)
        est = self.estimator
        pos, vel, quat, omega = est.pos, est.vel, est.quat, est.omega  # estimates (MjData views if noise-free)
        truth = self.pos
        noisy = est.enabled
        step = mujoco.mj_step
        rotors = self.rotors
        plan_every, log_every, rate_every = self.plan_every, self.log_every, self.rate_every
        dt = self.rates.physics_dt
        contacts: list[ContactEvent] = []
        active: set[tuple[int, int]] = set()
        status, reason, t_goal = "timeout", f"goal not reached within {duration_s:g} s", None
        sp = source.step(d.time, pos, vel)
        faults = list(self.faults)  # pending, in time order; applied at the planner ticks they fall in
        gust, n_gust = self.gust, self.gust.shape[0]
        t0 = time.perf_counter()
        for k in range(n_steps):
            if noisy:
                est.update()
            if k % plan_every == 0 and k > 0:
                self._apply_faults(faults)
                if reached is not None and reached(truth):  # judged on the truth
                    status, reason, t_goal = "reached", "goal reached", float(d.time)
                    break
                sp = source.step(d.time, pos, vel)
            # writes self.ctrl; the setpoint's age lets the position loop extrapolate it between planner ticks
            if k % ctl_every == 0:
                if fast:
                    ctl.tick(k // rate_every, pos, vel, quat, omega, sp.pos_sp, sp.vel_sp, sp.acc_sp, sp.yaw_sp,
                             (k % plan_every) * dt)
                else:
                    self._user_tick(d.time, sp, (k % plan_every) * dt)
            if k % log_every == 0:  # the state at t_k with the targets the controller just formed for t_k
                self._record(log, sp)
                if progress is not None and log.count % self.rates.log_hz == 0:
                    progress(d.time)
                bad = self._diverged()
                if bad:
                    status, reason = "diverged", bad
                    break
            rotors.step()
            if k < n_gust:  # turbulence: the steady wind plus this step's gust (swarm_mj.dryden)
                np.add(self.wind_steady, gust[k], out=m.opt.wind)
            step(m, d)
            if d.ncon:
                bad = self._diverged()  # a NaN state makes contacts of its own: diverged wins
                if bad:
                    status, reason = "diverged", bad
                    break
                new = self._contacts(active, contacts)
                if new and stop_on_contact:
                    status, reason = "collision", f"contact {contacts[-1].a} / {contacts[-1].b} at t = {d.time:.3f} s"
                    self._record(log, sp)
                    break
            elif active:
                active.clear()
        return self._result(status, reason, t_goal, contacts, log, sp, time.perf_counter() - t0)

    def _apply_faults(self, faults: list[tuple[float, int, float]]) -> None:
        """Apply (and pop) the pending faults that are due by now."""
        while faults and self.data.time >= faults[0][0] - 1e-9:
            _, rotor, eff = faults.pop(0)
            self.efficiency.flat[rotor] = eff * self.thrust_scale.flat[rotor]

    def _result(self, status: str, reason: str, t_goal, contacts: list[ContactEvent], log: RunLog, sp,
                wall: float) -> RunResult:
        d = self.data
        if contacts and status in ("reached", "timeout"):  # only with stop_on_contact=False
            status, reason = "collision", f"{len(contacts)} contact(s), the first {contacts[0].a} / {contacts[0].b} " \
                f"at t = {contacts[0].t:.3f} s (the run went on: {reason})"
        if log.count == 0 or log.t[log.count - 1] < d.time - 1e-9:
            self._record(log, sp)
        return RunResult(status=status, sim_time_s=float(d.time), wall_time_s=wall, time_to_goal_s=t_goal,
                         contacts=contacts, log=log.trimmed(), steps=int(round(d.time * self.rates.physics_hz)),
                         reason=reason)

    def _contacts(self, active: set[tuple[int, int]], events: list[ContactEvent]) -> bool:
        """Record contacts that start this step and involve a UAV geom; True if any started."""
        d, gu, names = self.data, self.geom_uav, self.geom_names
        now: set[tuple[int, int]] = set()
        started = False
        for g1, g2, dist in _iter_contacts(d):
            if dist > 0.0 or (gu[g1] < 0 and gu[g2] < 0):
                continue
            key = (g1, g2) if g1 < g2 else (g2, g1)
            now.add(key)
            if key not in active:
                a, b = (g1, g2) if gu[g1] >= 0 else (g2, g1)
                events.append(ContactEvent(t=float(d.time), a=names[a], b=names[b]))
                started = True
        active.clear()
        active.update(now)
        return started

    def _record(self, log: RunLog, sp) -> None:
        if log.full:
            return
        i = log.count
        log.t[i] = self.data.time
        log.qpos[i] = self.data.qpos
        log.pos[i] = self.pos
        log.vel[i] = self.vel
        log.quat[i] = self.quat
        log.omega[i] = self.omega
        log.rotor_cmd[i] = self.ctrl
        log.rotor_thrust[i] = self.act
        if sp is not None:
            log.pos_sp[i] = self.pos_target  # the planner's setpoint, extrapolated to now
            log.vel_sp[i] = sp.vel_sp
            log.yaw_sp[i] = sp.yaw_sp
            for name in ("slots", "virtual_target", "vt_active", "formation_error"):
                v = getattr(sp, name, None)
                if v is not None:
                    getattr(log, name)[i] = v
        log.count = i + 1

    def _diverged(self) -> str:
        """A reason when the state is no longer physical, else ''."""
        d = self.data
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return f"non-finite state at t = {d.time:.3f} s"
        speed = np.sqrt(np.einsum("ij,ij->i", self.vel, self.vel))
        if speed.max() > MAX_SPEED_MPS:
            return f"uav{int(speed.argmax()) + 1} speed {speed.max():.1f} m/s > {MAX_SPEED_MPS} m/s at t = {d.time:.3f} s"
        if self.pos[:, 2].max() > MAX_ALTITUDE_M:
            return f"uav{int(self.pos[:, 2].argmax()) + 1} above {MAX_ALTITUDE_M} m at t = {d.time:.3f} s"
        for w in _INSTABILITY:
            if d.warning[w].number > 0:
                # MuJoCo resets the state when it meets NaN/Inf, so its warning counter is the evidence
                return f"MuJoCo found the simulation unstable ({w.name}) at t = {d.time:.3f} s"
        return ""


def _iter_contacts(d: mujoco.MjData):
    con = d.contact
    g1, g2, dist = con.geom1, con.geom2, con.dist
    for j in range(d.ncon):
        yield int(g1[j]), int(g2[j]), float(dist[j])
