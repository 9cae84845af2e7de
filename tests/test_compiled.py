"""The cascade's one body (`swarm_mj.controllers.flight.cascade.cascade_tick` and its loops' kernels) against its
independent NumPy derivation (tests/oracles/cascade_numpy.py): the same rotor commands to 1e-9 N on
inputs recorded in flight (hover, steps, a saturating manoeuvre, a swarm run) and on random states far
from hover (every limit and the mixer's priorities); then the compiled closed loop against the
interpreted one."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.flight.cascade import CascadedController
from swarm_mj.controllers.protocols import ROTOR_THRUSTS, StateEstimate
from swarm_mj import flight_tests as ft
from swarm_mj.model.airframe import load_airframe
from swarm_mj.loop.arena import arena_simulation
from oracles.cascade_numpy import NumpyCascade

TOL_N = 1e-9


class _Recorder:
    """A fused controller around the real cascade, flown by the simulation: ticks it and keeps every
    input and output."""

    output = ROTOR_THRUSTS

    def __init__(self, ctl: CascadedController) -> None:
        self.ctl, self.rows = ctl, []
        self.rate_hz, self.target = ctl.rate_hz, ctl.target

    def bind(self, out):
        self.ctl.bind(out)

    def reset(self, vehicle=None, state=None):
        self.ctl.reset(vehicle, state)
        self.omega0 = None if state is None else np.array(state.omega)

    def compute(self, t, state, sp):
        raise AssertionError("the simulation calls the fused tick of a fused controller")

    def tick(self, k, *args):
        f = self.ctl.tick(k, *args)
        self.rows.append((k, tuple(np.array(a, copy=True) for a in args[:-1]), float(args[-1]), f.copy()))
        return f


def _omega_state(omega):
    return None if omega is None else StateEstimate(None, None, None, omega)


def _recorded_flight(fly) -> tuple[list, np.ndarray | None, int]:
    rec = _Recorder(CascadedController(load_airframe().vehicle, 1))
    sim = arena_simulation([ft.P0], controller=rec, engine="numpy")
    assert sim.drive.controller is rec
    fly(sim)
    return rec.rows, rec.omega0, sim.n


def _replay(rows, omega0, n):
    vehicle = load_airframe().vehicle
    ref, ctl = NumpyCascade(vehicle, n), CascadedController(vehicle, n)
    ref.reset(omega0)
    ctl.reset(state=_omega_state(omega0))
    worst, worst_rec, saturated = 0.0, 0.0, 0
    for k, args, age, f_rec in rows:
        f_np = ref.tick(k, *args, age)
        f_c = ctl.tick(k, *args, age)
        worst = max(worst, float(np.abs(f_c - f_np).max()))
        worst_rec = max(worst_rec, float(np.abs(f_c - f_rec).max()))
        saturated += int(f_np.min() <= 0.0 or f_np.max() >= vehicle.thrust_max)
    return worst, worst_rec, saturated


@pytest.mark.parametrize("name", ["hover", "step_z", "saturation"])
def test_same_rotor_commands_on_recorded_flights(name):
    flights = {"hover": lambda s: ft.hover(s, settle_s=1.0, hold_s=2.0),
               "step_z": lambda s: ft.position_step(s, 2, 1.0),
               "saturation": lambda s: ft.saturation(s, duration=4.0)}
    rows, omega0, n = _recorded_flight(flights[name])
    assert len(rows) > 1000
    worst, worst_rec, saturated = _replay(rows, omega0, n)
    assert worst_rec == 0.0  # the replay is the recording itself
    assert worst <= TOL_N, f"the cascade and its NumPy derivation differ by {worst:.3g} N"
    if name == "saturation":
        assert saturated > 50  # the mixer's priority path was exercised


def test_same_rotor_commands_on_random_states_far_from_hover():
    """20 UAVs, random attitudes/rates/setpoints (tilt and thrust limits, rotor saturation), 400 ticks."""
    rng = np.random.default_rng(7)
    vehicle = load_airframe().vehicle
    n = 20
    ref, ctl = NumpyCascade(vehicle, n), CascadedController(vehicle, n)
    ref.reset(), ctl.reset()
    worst, sat = 0.0, 0
    for k in range(400):
        pos, vel = rng.normal(0, 3, (n, 3)), rng.normal(0, 4, (n, 3))
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1)[:, None]
        omega = rng.normal(0, 3, (n, 3))
        pos_sp, vel_sp, acc_sp = rng.normal(0, 5, (n, 3)), rng.normal(0, 3, (n, 3)), rng.normal(0, 3, (n, 3))
        yaw = rng.uniform(-np.pi, np.pi, n)
        age = float(rng.choice([0.0, 0.004, 0.018]))
        f_np = ref.tick(k, pos, vel, q, omega, pos_sp, vel_sp, acc_sp, yaw, age)
        f_c = ctl.tick(k, pos, vel, q, omega, pos_sp, vel_sp, acc_sp, yaw, age)
        worst = max(worst, float(np.abs(f_c - f_np).max()))
        sat += int(ref.saturated.any())
    assert sat > 100
    assert worst <= TOL_N, worst
    for a, b in ((ref.rate_i, ctl.rate.integral), (ref.prev, ctl.rate.prev), (ref.integral, ctl.position.integral)):
        assert np.abs(a - b).max() <= 1e-9


# --- the compiled closed loop (swarm_mj.loop.engine) against the NumPy loop: same runs for a seed ---------

TRAJ_TOL_M = 1e-9  # measured ~1e-12 m over a 19 s swarm flight: rounding in the matrix products only


def _same_run(a, b, tol=TRAJ_TOL_M):
    assert (a.status, a.reason, a.steps, a.time_to_goal_s) == (b.status, b.reason, b.steps, b.time_to_goal_s)
    assert [(c.a, c.b, round(c.t, 9)) for c in a.contacts] == [(c.a, c.b, round(c.t, 9)) for c in b.contacts]
    assert len(a.log.t) == len(b.log.t)
    # The row after a contact step is compared loosely: a first touch of two rotor disks resolves a
    # 1e-15 m difference into ~1e-5 m in one step (the NumPy loop does the same to a 1e-13 m nudge of
    # the start: tests show 4e-5 m), so only the rows before it carry the 1e-9 tolerance.
    last = -1 if a.contacts else len(a.log.t)
    for name in ("t", "qpos", "pos_sp", "vel_sp", "rotor_thrust"):
        x, y = getattr(a.log, name), getattr(b.log, name)
        assert np.abs(x[:last] - y[:last]).max() <= tol, (name, float(np.abs(x[:last] - y[:last]).max()))
        assert np.abs(x - y).max() <= 1e-3, (name, float(np.abs(x - y).max()))
    assert np.abs(a.log.rotor_cmd[:last] - b.log.rotor_cmd[:last]).max() <= 1e3 * tol  # N; rounding x gains


def _both_engines(starts, ref, duration, obstacles=(), faults=(), **kw):
    runs = []
    for engine in ("numpy", "compiled"):
        sim = arena_simulation(starts, obstacles=obstacles, engine=engine)
        assert sim.engine == engine
        sim.schedule_faults(list(faults))
        runs.append(sim.run(ref(), duration, **kw))
    return runs


@pytest.mark.parametrize("case", ["column", "ground_keep_going", "two_uavs", "fault", "nan"])
def test_compiled_loop_flies_the_same_run(case):
    from swarm_mj.controllers.flight.trajectories import LineReference, StepReference
    from swarm_mj.scenario import CylinderSpec
    p = [[0.0, 0.0, 2.0]]
    if case == "column":  # a contact that ends the run
        col = CylinderSpec(name="obstacle_00", center=(6.0, 0.0), radius=0.5, height=5.0)
        a, b = _both_engines(p, lambda: LineReference(p, [1.0, 0.0, 0.0], speed=3.0, accel=2.0, t_start=0.2),
                             10.0, obstacles=(col,))
        assert a.status == "collision"
    elif case == "ground_keep_going":  # contacts that persist, recorded once per touch
        a, b = _both_engines(p, lambda: StepReference(p, [[0.0, 0.0, -1.0]], t_step=0.2), 4.0, stop_on_contact=False)
        assert len(a.contacts) >= 1 and "went on" in a.reason
    elif case == "two_uavs":
        s = np.array([[0.0, 0.0, 2.0], [4.0, 0.0, 2.0]])
        a, b = _both_engines(s, lambda: StepReference(s, s[::-1].copy(), t_step=0.2), 6.0)
        assert a.status == "collision"
    elif case == "fault":  # a motor fault (actuator gain) applied at a planner tick
        a, b = _both_engines(p, lambda: StepReference(p, p), 3.0, faults=[(1.0, 0, 0, 0.7)])
        assert a.status == "timeout" and np.abs(a.log.rotor_cmd[-1, 0, 0] - a.log.rotor_cmd[0, 0, 0]) > 0.1
    else:  # a NaN state mid-run: diverged at the same log tick
        class Saboteur(StepReference):
            def step(self, t, pos, vel):
                if t >= 1.0:
                    vel[0, 0] = np.nan
                return super().step(t, pos, vel)
        with np.errstate(invalid="ignore"):
            a, b = _both_engines(p, lambda: Saboteur(p, p), 3.0)
        assert a.status == "diverged"
        a.log.qpos[~np.isfinite(a.log.qpos)] = 0.0
        b.log.qpos[~np.isfinite(b.log.qpos)] = 0.0
        for lg in (a.log, b.log):
            for name in ("rotor_cmd", "rotor_thrust"):
                v = getattr(lg, name)
                v[~np.isfinite(v)] = 0.0
    _same_run(a, b)


def test_noise_falls_back_to_the_numpy_loop_and_says_why():
    from swarm_mj.loop.estimator import SensorNoise
    from swarm_mj.loop.sim import Simulation
    base = arena_simulation([ft.P0])
    sim = Simulation(base.model, 1, base.vehicle, noise=SensorNoise(position_m=0.01))
    assert sim.engine == "numpy" and "noise" in sim.engine_note
    with pytest.raises(ValueError, match="'compiled' or 'numpy'"):
        Simulation(base.model, 1, base.vehicle, engine="fast")


@pytest.mark.slow
def test_a_swarm_scenario_flies_the_same_with_both_engines():
    """target_behind_obstacle, seed 0, five UAVs with the improved planner: the same run to 1e-9 m."""
    from swarm_mj.run.runner import fly, prepare
    a, b = (fly(prepare("target_behind_obstacle", engine=e)) for e in ("numpy", "compiled"))
    assert a.status == "reached"
    _same_run(a, b)
