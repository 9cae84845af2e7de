"""The loop's rates counted, not inferred from flight quality, and the divergence checks each tripped.

Rates (docs: README, controllers/flight/cascade.py, swarm_mj/loop/sim.py): physics and the rate loop at
500 Hz (every step), attitude at 250 Hz (every 2nd step), position at 100 Hz (every 5th), the planner
at 50 Hz (every 10th). A loop run at the wrong rate flies almost as well, so only counting finds it.
The cascade is one compiled tick (`cascade_tick`), so its loops are counted by their outputs: after
every rate-loop tick of the NumPy loop, a loop ran where its output changed (the position loop's thrust
vector, the attitude loop's rate setpoint, the rate loop's rotor commands), flying a step that keeps
every output moving. The compiled loop takes its decimations from the same CascadedController and is
checked against the NumPy loop in tests/test_compiled.py.
The divergence checks are tripped in both loops: each has its own.
"""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.flight.trajectories import StepReference
from swarm_mj.loop.arena import arena_simulation
from swarm_mj.limits import MAX_ALTITUDE_M, MAX_SPEED_MPS

STEPS = 100  # 0.2 s


class _Counted:
    """Wraps a bound method; records the physics step index at each call."""

    def __init__(self, sim, fn) -> None:
        self.sim, self.fn, self.steps = sim, fn, []

    def __call__(self, *args, **kwargs):
        self.steps.append(int(round(self.sim.data.time * 500)))
        return self.fn(*args, **kwargs)


@pytest.fixture(scope="module")
def counted():
    starts = [[0.0, 0.0, 2.0], [0.0, 3.0, 2.0]]
    sim = arena_simulation(starts, engine="numpy")
    sim.omega[:] = (0.4, -0.3, 0.2)  # rad/s: the body rates move from the first step (the motors lag)
    ctl, drive = sim.controller, sim.drive
    outputs = {"position": ctl.position.force, "attitude": ctl.attitude.rate_sp, "rate": ctl.mixer.thrust}
    assert ctl.mixer.thrust is sim.ctrl  # bound: the rotor commands
    last = {name: a.copy() for name, a in outputs.items()}
    calls = {name: [] for name in outputs}
    tick = drive.tick

    def recorded_tick(i, t, sp, age):
        step = int(round(sim.data.time * 500))
        tick(i, t, sp, age)
        for name, a in outputs.items():
            if not np.array_equal(a, last[name]):
                calls[name].append(step)
                last[name][:] = a

    drive.tick = recorded_tick
    ref = StepReference(starts, [[0.3, -0.2, 2.2], [0.3, 2.8, 2.2]], yaw1=0.1)  # every output moves; no rotor saturates
    calls["planner"] = _Counted(sim, ref.step)
    ref.step = calls["planner"]
    result = sim.run(ref, STEPS / 500)
    return result, {name: c if name == "planner" else _Steps(c) for name, c in calls.items()}


class _Steps:
    def __init__(self, steps) -> None:
        self.steps = steps


def test_the_run_takes_the_steps_asked_for(counted):
    result, _ = counted
    assert result.steps == STEPS and result.status == "timeout"


@pytest.mark.parametrize("loop,every", [("rate", 1), ("attitude", 2), ("position", 5)])
def test_each_controller_loop_runs_at_its_rate(counted, loop, every):
    _, calls = counted
    assert calls[loop].steps == list(range(0, STEPS, every))


def test_the_planner_runs_every_10th_step(counted):
    _, calls = counted
    assert calls["planner"].steps == list(range(0, STEPS, 10))  # at t = 0, then every planner tick


# -- divergence ------------------------------------------------------------------------------------
def _hover_from(engine, pos, vel=(0.0, 0.0, 0.0), duration=0.2):
    sim = arena_simulation([pos], engine=engine)
    sim.vel[0] = vel
    return sim.run(StepReference([pos], [pos]), duration)


ENGINES = pytest.mark.parametrize("engine", ["numpy", "compiled"])


@ENGINES
def test_a_uav_faster_than_the_bound_is_diverged_at_once(engine):
    r = _hover_from(engine, [0.0, 0.0, 20.0], vel=(MAX_SPEED_MPS + 5.0, 0.0, 0.0))
    assert r.status == "diverged" and "speed" in r.reason, r.reason
    assert r.sim_time_s < 0.011


@ENGINES
def test_a_uav_just_under_the_speed_bound_is_not(engine):
    r = _hover_from(engine, [0.0, 0.0, 20.0], vel=(MAX_SPEED_MPS - 5.0, 0.0, 0.0), duration=0.1)
    assert r.status == "timeout", r.reason


@ENGINES
def test_a_uav_above_the_ceiling_is_diverged_at_once(engine):
    r = _hover_from(engine, [0.0, 0.0, MAX_ALTITUDE_M + 1.0])
    assert r.status == "diverged" and "above" in r.reason, r.reason
    assert r.sim_time_s < 0.011


@ENGINES
def test_a_uav_under_the_ceiling_is_not(engine):
    r = _hover_from(engine, [0.0, 0.0, MAX_ALTITUDE_M - 2.0], duration=0.1)
    assert r.status == "timeout", r.reason
    assert np.isfinite(r.log.pos).all()
