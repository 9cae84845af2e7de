"""Standard controller flight tests under the full MuJoCo dynamics, each returning its numbers.

Hover drift and thrust, per-axis step responses (settling time, overshoot), a yaw step and its sign,
straight-line and circle tracking, recovery from a large tilt, saturation. The regression tests in
`tests/test_controller.py` assert on these numbers; `scripts/controller_report.py` prints them.
A controller under test is anything `Simulation` flies (pass `controller=` or `gains=` to `arena_simulation`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from swarm_mj.controllers.flight.rotations import tilt_of, yaw_of
from swarm_mj.controllers.flight.trajectories import CircleReference, LineReference, StepReference
from swarm_mj.loop.log import RunLog
from swarm_mj.loop.sim import RunResult, Simulation

P0 = np.array([0.0, 0.0, 2.0])


@dataclass(frozen=True)
class StepResponse:
    settle_s: float  # last exit from the 5 % band after the step
    overshoot_pct: float
    final_error: float  # |y(end) - y1|, in the step's unit
    max_cross_m: float  # largest excursion of the other position axes
    wrong_way: bool  # moved against the command in the first 0.3 s (a yaw-gear sign error, say)

    def as_dict(self) -> dict:
        return asdict(self)


def step_metrics(t: np.ndarray, y: np.ndarray, y0: float, y1: float) -> tuple[float, float]:
    """Settling time (last exit from the 5 % band) and overshoot (%) of a step from y0 to y1 at t = 0."""
    err = np.abs(y - y1) / abs(y1 - y0)
    outside = np.nonzero((err > 0.05) & (t >= 0))[0]
    settle = float(t[outside[-1]]) if len(outside) else 0.0
    overshoot = float(max(0.0, np.max((y[t >= 0] - y0) / (y1 - y0)) - 1.0) * 100)
    return settle, overshoot


def _fly(sim: Simulation, ref, duration: float, p0: np.ndarray = P0) -> RunResult:
    sim.reset(p0[None], 0.0)
    return sim.run(ref, duration)


def hover(sim: Simulation, settle_s: float = 4.0, hold_s: float = 10.0, offset=(0.3, -0.2, 0.2),
          wind=(0.0, 0.0, 0.0)) -> dict:
    """Start `offset` m away from P0 (and in a steady `wind`, m/s), hold P0.

    Returns the drift (m), tilt (deg) and mean thrust / m g over `hold_s` after `settle_s`.
    """
    saved = sim.model.opt.wind.copy()
    sim.model.opt.wind[:] = wind
    try:
        r = _fly(sim, StepReference(P0, P0), settle_s + hold_s, p0=P0 + np.asarray(offset, float))
    finally:
        sim.model.opt.wind[:] = saved
    log = r.log
    hold = log.t >= settle_s
    drift = np.linalg.norm(log.pos[hold, 0] - P0, axis=1)
    thrust = log.rotor_thrust[hold, 0].sum(axis=1)
    tilt = np.degrees(tilt_of(log.quat[hold, 0]))
    return {
        "status": r.status, "contacts": len(r.contacts), "held_s": float(log.t[hold][-1] - log.t[hold][0]),
        "drift_max_m": float(drift.max()), "tilt_max_deg": float(tilt.max()),
        "tilt_spread_deg": float(tilt.max() - tilt.min()),
        "thrust_over_weight": float(thrust.mean() / sim.vehicle.weight),
    }


def position_step(sim: Simulation, axis: int, size: float = 1.0, t_step: float = 0.5,
                  duration: float = 4.5) -> StepResponse:
    p1 = P0.copy()
    p1[axis] += size
    r = _fly(sim, StepReference(P0, p1, t_step=t_step), duration)
    t = r.log.t - t_step
    y = r.log.pos[:, 0, axis]
    settle, overshoot = step_metrics(t, y, P0[axis], p1[axis])
    others = [a for a in range(3) if a != axis]
    early = (t > 0.05) & (t < 0.3)
    return StepResponse(settle, overshoot, float(abs(y[-1] - p1[axis])),
                        float(np.abs(r.log.pos[:, 0, others] - P0[others]).max()),
                        bool(np.any(np.sign(y[early] - P0[axis]) == -np.sign(size))))


def yaw_step(sim: Simulation, yaw1: float, t_step: float = 0.5, duration: float = 4.5) -> StepResponse:
    r = _fly(sim, StepReference(P0, P0, 0.0, yaw1, t_step=t_step), duration)
    t = r.log.t - t_step
    yaw = yaw_of(r.log.quat[:, 0])
    settle, overshoot = step_metrics(t, yaw, 0.0, yaw1)
    early = (t > 0.05) & (t < 0.3)
    return StepResponse(settle, overshoot, float(abs(yaw[-1] - yaw1)),
                        float(np.linalg.norm(r.log.pos[:, 0] - P0, axis=1).max()),
                        bool(np.any(np.sign(yaw[early]) != np.sign(yaw1))))


def line(sim: Simulation, speed: float = 6.0, accel: float = 3.0, duration: float = 10.0) -> dict:
    """Straight line at `speed`: RMS/max position error during cruise (from 1 s after the ramp)."""
    ref = LineReference(P0, [1.0, 0.0, 0.0], speed=speed, accel=accel, t_start=0.5)
    r = _fly(sim, ref, duration)
    cruise = r.log.t > 0.5 + ref.t_ramp + 1.0
    return _tracking(r.log, cruise) | {"mean_speed_mps": float(np.linalg.norm(r.log.vel[cruise, 0], axis=1).mean())}


def circle(sim: Simulation, radius: float = 3.0, speed: float = 3.0, duration: float = 12.0) -> dict:
    """Horizontal circle: RMS/max error after the ramp, and the worst radius error."""
    centre = P0 - (radius, 0.0, 0.0)
    r = _fly(sim, CircleReference(centre, radius, speed, ramp_s=2.0), duration)
    steady = r.log.t > 4.0
    rad = np.linalg.norm(r.log.pos[steady, 0, :2] - centre[:2], axis=1)
    return _tracking(r.log, steady) | {"radius_error_max_m": float(np.abs(rad - radius).max())}


def recovery(sim: Simulation, roll_deg: float = 45.0, rate: float = 2.0, duration: float = 5.0) -> dict:
    """Start rolled by roll_deg and spinning at `rate` rad/s about body x; back to hover at P0?"""
    sim.reset(P0[None], 0.0)
    half = np.radians(roll_deg) / 2
    sim.quat[0] = (np.cos(half), np.sin(half), 0.0, 0.0)
    sim.omega[0] = (rate, 0.0, 0.0)
    sim.reset_controller()
    r = sim.run(StepReference(P0, P0), duration)
    end = r.log.t > duration - 2.0
    tilt = np.degrees(tilt_of(r.log.quat[:, 0]))
    level = np.nonzero(tilt > 2.0)[0]
    return {
        "status": r.status, "contacts": len(r.contacts), "min_altitude_m": float(r.log.pos[:, 0, 2].min()),
        "final_tilt_max_deg": float(tilt[end].max()), "final_pos_error_m": float(np.linalg.norm(r.log.pos[end, 0] - P0, axis=1).max()),
        "time_to_level_s": float(r.log.t[level[-1]]) if len(level) else 0.0,
    }


def rotor_fault(sim: Simulation, efficiency: float = 0.7, rotor: int = 0, t_fault: float = 1.0,
                duration: float = 8.0) -> dict:
    """Hover, then rotor `rotor` keeps only `efficiency` of its thrust from t_fault on."""
    sim.schedule_faults([(t_fault, 0, rotor, efficiency)])
    try:
        r = _fly(sim, StepReference(P0, P0), duration)
    finally:
        sim.schedule_faults([])
    err = np.linalg.norm(r.log.pos[:, 0] - P0, axis=1)
    end = r.log.t > duration - 1.0
    return {"status": r.status, "contacts": len(r.contacts), "max_error_m": float(err.max()),
            "final_error_m": float(err[end].max()), "rotor_cmd_max_n": float(r.log.rotor_cmd[:, 0, rotor].max()),
            "yaw_final_deg": float(np.degrees(yaw_of(r.log.quat[-1:, 0]))[0])}


def saturation(sim: Simulation, duration: float = 12.0) -> tuple[dict, RunLog]:
    """A 30 m sideways + 15 m up step with a near-180 deg yaw at once."""
    p1 = P0 + (30.0, 0.0, 15.0)
    r = _fly(sim, StepReference(P0, p1, 0.0, np.pi * 0.99, t_step=0.2), duration)
    log = r.log
    return {
        "status": r.status, "finite": bool(np.isfinite(log.qpos).all()),
        "rotor_cmd_min_n": float(log.rotor_cmd.min()), "rotor_cmd_max_n": float(log.rotor_cmd.max()),
        "saturated_fraction": float((log.rotor_cmd.max(axis=(1, 2)) >= sim.vehicle.thrust_max - 0.01).mean()),
        "tilt_max_deg": float(np.degrees(tilt_of(log.quat[:, 0])).max()),
        "final_error_m": float(np.linalg.norm(log.pos[-1, 0] - p1)),
    }, log


def _tracking(log: RunLog, mask: np.ndarray) -> dict:
    err = np.linalg.norm(log.pos[mask, 0] - log.pos_sp[mask, 0], axis=1)
    return {"rms_m": float(np.sqrt(np.mean(err**2))), "max_m": float(err.max())}
