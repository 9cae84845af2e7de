"""Point-mass dynamics (`--dynamics point*`): the paper's own setting, and the bridge to the rigid body.

No MuJoCo stepping: n points fly the same planner, scenario, seeds and goal check as the rigid X2,
and produce the same `RunResult` and `RunLog` (so the metrics, plots and video are the same code).
The points integrate at the physics step (0.002 s) between planner ticks, one numba kernel
(`advance`) per log sample. The models, one physical element at a time (docs/RESULTS.md, the bridge):

- ``point``: first order, the paper's point mass: x += v_sp h (v = the planner's velocity command);
- ``point-accel``: second order, a = acc_sp + kv (v_sp + kp (p_sp - x) - v), the cascade's position
  loop without its integrator, limited as the X2's thrust vector is (40 deg of tilt, 0.1 m g .. 90 %
  of the rotors' thrust);
- ``point-lag``: the same, the achieved acceleration lagging the command by the motor time constant.

A point collides when its centre enters an obstacle (or the ground): the run ends `collision`, the
contact named `uavK/centre` against the obstacle's geom. The log's qpos holds the positions with a
level attitude at the formation heading, so the renderer draws the X2 bodies where the points are;
rotor thrusts are NaN (no rotors: the energy metrics are then undefined, null in metrics.json).
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from swarm_mj.controllers.flight.position import PositionGains
from swarm_mj.controllers.flight.rates import LoopRates
from swarm_mj.controllers.flight.vehicle import GRAVITY, VehicleParams
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.loop.log import ContactEvent, RunLog
from swarm_mj.names import Dynamics, RunStatus, values
from swarm_mj.loop.sim import RunResult

DYNAMICS = values(Dynamics)  # rigid, then the points: first order; second order, limited; + motor lag
POINT_MODELS = DYNAMICS[1:]


class PointSimulation:
    """n points standing in for the `Simulation` in a `runner.Prepared` (the same run / reset calls)."""

    controller_name = "none"
    engine, engine_note = "point", ""

    def __init__(self, model_name: str, n: int, vehicle: VehicleParams, field: ObstacleField, nq: int,
                 rates: LoopRates, yaw: float) -> None:
        if model_name not in POINT_MODELS:
            raise ValueError(f"dynamics = {model_name!r}: one of {', '.join(DYNAMICS)}")
        self.model_name, self.order = model_name, POINT_MODELS.index(model_name)
        self.n, self.vehicle, self.field, self.nq, self.rates = n, vehicle, field, nq, rates
        g = PositionGains()
        self.kp, self.kv = np.array(g.kp), np.array(g.kv)
        self.tan_tilt = math.tan(math.radians(g.tilt_max_deg))
        self.az_min = g.thrust_frac_min * GRAVITY - GRAVITY  # m/s^2, vertical acceleration range
        self.a_max = g.thrust_frac_max * 4.0 * vehicle.thrust_max / vehicle.mass  # |thrust / m| at most
        self.tau = vehicle.motor_tau
        self.pos = np.zeros((n, 3))
        self.vel = np.zeros((n, 3))
        self.acc = np.zeros((n, 3))
        self.quat = np.zeros((n, 4))
        self.quat[:, 0], self.quat[:, 3] = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
        self.time = 0.0

    def reset(self, start_pos: np.ndarray, yaw=None) -> None:
        self.pos[:] = start_pos
        self.vel[:] = 0.0
        self.acc[:] = 0.0
        self.time = 0.0

    def schedule_faults(self, faults: list) -> None:
        if faults:
            raise ValueError("[[faults]] act on rotors: point dynamics have none (fly the rigid X2)")

    def run(self, source, duration_s: float, *, reached=None, stop_on_contact: bool = True,
            progress=None) -> RunResult:
        r = self.rates
        h = r.physics_dt
        per_log, per_tick = r.steps("log"), r.steps("planner")
        n_ticks = int(round(duration_s * r.planner_hz))
        log = RunLog(n_uav=self.n, nq=self.nq, dt=r.log_dt, capacity=n_ticks * per_tick // per_log + 2)
        contacts: list[ContactEvent] = []
        status, reason, t_goal = RunStatus.TIMEOUT, f"goal not reached within {duration_s:g} s", None
        sp = source.step(0.0, self.pos, self.vel)
        self._record(log, sp)
        t0 = time.perf_counter()
        done = 0  # physics steps flown
        for k in range(n_ticks):
            left = per_tick
            while left:  # this tick's steps, cut at the log samples
                chunk = min(left, per_log - done % per_log)
                advance(self.order, self.pos, self.vel, self.acc, sp.pos_sp, sp.vel_sp, sp.acc_sp,
                        (per_tick - left) * h, h, chunk, self.kp, self.kv, self.tan_tilt, self.az_min, self.a_max,
                        self.tau)
                done += chunk
                left -= chunk
                self.time = done * h
                if done % per_log:
                    continue
                self._record(log, sp)
                hit = self._hit()
                if hit is not None:
                    contacts.append(ContactEvent(t=self.time, a=f"uav{hit[0] + 1}/centre", b=hit[1]))
                    if stop_on_contact:
                        status, reason = RunStatus.COLLISION, f"uav{hit[0] + 1}'s centre entered {hit[1]} at t = {self.time:.3f} s"
                        break
            if status == RunStatus.COLLISION:
                break
            if progress is not None and (k + 1) % r.planner_hz == 0:
                progress(self.time)
            if reached is not None and reached(self.pos):
                status, reason, t_goal = RunStatus.REACHED, "goal reached", self.time
                break
            sp = source.step(self.time, self.pos, self.vel)
        if contacts and status != RunStatus.COLLISION:
            status, reason = RunStatus.COLLISION, f"{len(contacts)} contact(s), the first {contacts[0].a} / {contacts[0].b} " \
                f"at t = {contacts[0].t:.3f} s (the run went on: {reason})"
        return RunResult(status=status, sim_time_s=self.time, wall_time_s=time.perf_counter() - t0,
                         time_to_goal_s=t_goal, contacts=contacts, log=log.trimmed(), steps=done, reason=reason)

    def _hit(self) -> tuple[int, str] | None:
        """(UAV index, what it entered) for the first centre inside an obstacle or below the ground."""
        z = self.pos[:, 2]
        if z.min() <= 0.0:
            return int(z.argmin()), "ground"
        if not self.field.count:
            return None
        d = self.field.surface_distance(self.pos)[0]  # (n, k) signed surface distances
        inside = np.argwhere(d <= 0.0)
        if not len(inside):
            return None
        i, o = inside[0]
        return int(i), str(self.field.names[int(o)])

    def _record(self, log: RunLog, sp) -> None:
        if log.full:
            return
        i = log.count
        log.t[i] = self.time
        q = log.qpos[i].reshape(self.n, 7)
        q[:, :3], q[:, 3:] = self.pos, self.quat
        log.pos[i], log.vel[i], log.quat[i] = self.pos, self.vel, self.quat
        log.omega[i] = 0.0
        log.rotor_cmd[i] = np.nan
        log.rotor_thrust[i] = np.nan
        log.pos_sp[i], log.vel_sp[i], log.yaw_sp[i] = sp.pos_sp, sp.vel_sp, sp.yaw_sp
        for name in ("slots", "virtual_target", "vt_active", "formation_error"):
            v = getattr(sp, name, None)
            if v is not None:
                getattr(log, name)[i] = v
        log.count = i + 1


@njit(cache=True)
def advance(order, pos, vel, acc, pos_sp, vel_sp, acc_sp, age0, h, steps, kp, kv, tan_tilt, az_min, a_max, tau):
    """`steps` steps of h s of every point, the setpoint aged from age0 s (its position extrapolated along
    vel_sp, as the cascade's position loop does). order 0: first order; 1: second order, limited; 2: + lag."""
    n = pos.shape[0]
    lag = min(h / tau, 1.0) if tau > 0.0 else 1.0
    for s in range(steps):
        age = age0 + s * h
        for i in range(n):
            if order == 0:
                for c in range(3):
                    vel[i, c] = vel_sp[i, c]
                    pos[i, c] += vel_sp[i, c] * h
                continue
            a = np.empty(3)
            for c in range(3):
                p_sp = pos_sp[i, c] + vel_sp[i, c] * age
                a[c] = acc_sp[i, c] + kv[c] * (vel_sp[i, c] + kp[c] * (p_sp - pos[i, c]) - vel[i, c])
            # the thrust vector's limits: f/m = a + g z, f_z/m in [az_min + g, ...], tilt, |f/m| <= a_max
            fz = min(max(a[2] + GRAVITY, az_min + GRAVITY), a_max)
            hmax = min(tan_tilt * fz, math.sqrt(max(a_max * a_max - fz * fz, 0.0)))
            hn = math.sqrt(a[0] * a[0] + a[1] * a[1])
            sc = min(1.0, hmax / hn) if hn > 1e-12 else 1.0
            a[0] *= sc
            a[1] *= sc
            a[2] = fz - GRAVITY
            for c in range(3):
                acc[i, c] = acc[i, c] + (a[c] - acc[i, c]) * lag if order == 2 else a[c]
                vel[i, c] += acc[i, c] * h
                pos[i, c] += vel[i, c] * h
