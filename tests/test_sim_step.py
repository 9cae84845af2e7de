"""The step-wise simulation: `Simulation.reset` / `step` fly what `Simulation.run` flies, tick by tick."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarm_mj.controllers.flight.trajectories import LineReference
from swarm_mj.run.runner import prepare
from swarm_mj.scenario import load_scenario
from swarm_mj.loop.sensor_noise import SensorNoise

NOISE = SensorNoise(position_m=0.02, velocity_mps=0.02, attitude_rad=0.002, gyro_rads=0.01)


def _noisy(name="open_field"):
    return dataclasses.replace(load_scenario(name), sensor_noise=NOISE)


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_reset_and_step_fly_the_run_bit_for_bit(engine):
    """2 s of open_field with the APF planner: `run`, and `reset` + `step` with the planner's setpoints."""
    a = prepare("open_field", duration_s=2.0, engine=engine)
    ra = a.sim.run(a.planner, 2.0, reached=a.sim.flight["reached"])
    b = prepare("open_field", duration_s=2.0, engine=engine)
    sim = b.sim
    sim.reset(seed=b.seed)  # back to the start it was prepared at
    b.planner.reset(sim.pos.copy())
    status, ticks = None, 0
    while status is None:
        status = sim.step(b.planner.step(sim.data.time, sim.state.pos, sim.state.vel))
        ticks += 1
    rb = sim.result()
    assert (rb.status, rb.steps, ticks) == (ra.status, ra.steps, 100) == ("timeout", 1000, 100)
    for name in ("qpos", "pos_sp", "vel_sp", "rotor_cmd", "slots"):
        assert np.array_equal(getattr(ra.log, name), getattr(rb.log, name)), name
    with pytest.raises(RuntimeError, match="has ended"):
        sim.step(b.planner.step(sim.data.time, sim.state.pos, sim.state.vel))


def test_with_sensor_noise_planner_and_controller_of_one_tick_see_one_estimate():
    """The estimate is refreshed after every physics step: at a planner tick the planner and the
    controller's first call of that tick read the same noisy state."""
    p = prepare(_noisy(), duration_s=0.5)
    sim = p.sim
    seen_planner, seen_ctl = [], []
    ctl = sim.controller
    tick = ctl.tick

    def recording_tick(k, pos, *args):
        if k % sim.plan_every == 0:
            seen_ctl.append(pos.copy())
        return tick(k, pos, *args)

    ctl.tick = recording_tick
    status = None
    while status is None:
        seen_planner.append(sim.state.pos.copy())
        status = sim.step(p.planner.step(sim.data.time, sim.state.pos, sim.state.vel))
    assert len(seen_planner) == len(seen_ctl) == 25
    # from the second tick on (the first planner call reads the estimate `reset` drew, the first
    # controller call the flight's first own draw: as the loop always did)
    for a, b in zip(seen_planner[1:], seen_ctl[1:]):
        assert np.array_equal(a, b)
    assert np.abs(seen_planner[3] - sim.pos).max() > 0.0  # the noise is on


def test_reset_with_a_seed_replays_the_noise():
    p = prepare(_noisy(), duration_s=1.0, seed=4)
    sim = p.sim
    runs = []
    for _ in range(2):
        sim.reset(seed=4)
        runs.append(sim.run(LineReference(sim.pos.copy(), [1.0, 0.0, 0.0], speed=2.0, accel=2.0), 1.0).log.qpos)
    sim.reset(seed=5)
    other = sim.run(LineReference(sim.pos.copy(), [1.0, 0.0, 0.0], speed=2.0, accel=2.0), 1.0).log.qpos
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], other)


class _ComputeOnly:
    """The cascade seen through the protocol's `compute` alone (no fused tick offered)."""

    output = "rotor_thrusts"

    def __init__(self, cascade) -> None:
        self.cascade, self.rate_hz = cascade, cascade.rate_hz

    def reset(self, vehicle, state):
        self.cascade.reset(vehicle, state)

    def compute(self, t, state, sp):
        return self.cascade.compute(t, state, sp)


def test_the_cascade_is_a_controller_whose_fused_tick_flies_as_its_compute():
    """Through `compute` the simulator extrapolates the setpoints and clips the output; through the fused
    tick the cascade does both itself: the same 3 s line flight, bit for bit."""
    from swarm_mj.controllers.flight.cascade import CascadedController
    from swarm_mj.controllers.protocols import Controller, FusedController
    from swarm_mj.loop.arena import arena_simulation
    from swarm_mj.model.airframe import load_airframe

    p0 = [[0.0, 0.0, 2.0], [0.0, 2.0, 2.0]]
    fused = arena_simulation(p0, engine="numpy")
    assert isinstance(fused.controller, FusedController) and type(fused.drive).__name__ == "FusedDrive"
    cascade = CascadedController(load_airframe().vehicle, 2)
    plain = arena_simulation(p0, controller=_ComputeOnly(cascade), engine="numpy")
    assert isinstance(plain.controller, Controller) and type(plain.drive).__name__ == "ComputeDrive"
    runs = [s.run(LineReference(np.array(p0), [1.0, 0.5, 0.2], speed=3.0, accel=2.0, t_start=0.2), 3.0)
            for s in (fused, plain)]
    for name in ("qpos", "rotor_cmd"):
        assert np.array_equal(getattr(runs[0].log, name), getattr(runs[1].log, name)), name
    # the tracked position at every log row but the final one (recorded after the last step: the cascade's
    # position loop last ran 4 steps before it, `compute` ran at the step before it)
    assert np.array_equal(runs[0].log.pos_sp[:-1], runs[1].log.pos_sp[:-1])
    assert np.abs(runs[0].log.vel[-1, 0]).max() > 1.0  # it did fly the line


def test_numba_compiling_during_the_flight_is_not_flight_time(monkeypatch):
    """A first run compiles kernels mid-flight (a rare path's first call): those seconds, as jit_notice
    counts them, are the result's compile_s and are left out of its wall_time_s."""
    import time

    from swarm_mj import jit_notice

    p = prepare("open_field", duration_s=1.0)
    seconds = iter([0.0] + [1000.0] * 10)  # at the first step: 0 s so far; at the end: 1000 s compiled
    monkeypatch.setattr(jit_notice, "compiled", lambda: (0, next(seconds)))
    t0 = time.perf_counter()
    r = p.sim.run(p.planner, 1.0, reached=p.sim.flight["reached"])
    outer = time.perf_counter() - t0
    assert r.compile_s == 1000.0
    assert r.wall_time_s < 0 < r.wall_time_s + r.compile_s <= outer  # the flight's own time = wall + compile
