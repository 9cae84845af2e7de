"""One source for the loop rates: the model timestep, the simulator's decimations and the cascade's
loop periods all come from `swarm_mj.controllers.flight.rates`, and a rate that does not divide its base is refused."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.flight.rates import RATES, LoopRates
from swarm_mj import flight_tests as ft
from swarm_mj.loop.arena import arena_simulation
from swarm_mj.model.world import TIMESTEP_S


def test_defaults_are_the_documented_rates():
    assert (RATES.physics_hz, RATES.rate_hz, RATES.attitude_hz, RATES.position_hz, RATES.planner_hz,
            RATES.log_hz) == (500, 500, 250, 100, 50, 100)
    assert TIMESTEP_S == RATES.physics_dt == 0.002
    assert [RATES.steps(k) for k in ("rate", "attitude", "position", "planner", "log")] == [1, 2, 5, 10, 5]


@pytest.mark.parametrize("kwargs, words", [
    ({"planner_hz": 30}, ["planner_hz = 30 Hz", "physics_hz = 500 Hz", "use one of"]),
    ({"log_hz": 300}, ["log_hz = 300 Hz", "physics_hz = 500 Hz"]),
    ({"rate_hz": 400}, ["rate_hz = 400 Hz"]),
    ({"rate_hz": 250, "attitude_hz": 250, "position_hz": 50, "planner_hz": 50}, None),  # valid
    ({"rate_hz": 250, "attitude_hz": 500}, ["attitude_hz = 500 Hz", "rate_hz = 250 Hz"]),
    ({"position_hz": 0}, ["position_hz = 0", "whole number"]),
    ({"physics_hz": 500.0}, ["physics_hz = 500.0", "whole number"]),
])
def test_a_rate_that_does_not_divide_its_base_is_refused(kwargs, words):
    if words is None:
        LoopRates(**kwargs)
        return
    with pytest.raises(ValueError) as e:
        LoopRates(**kwargs)
    for w in words:
        assert w in str(e.value)


def test_simulation_and_cascade_derive_from_the_rates():
    sim = arena_simulation([ft.P0])
    assert sim.model.opt.timestep == RATES.physics_dt
    assert (sim.plan_every, sim.log_every, sim.ctl_every) == (10, 5, 1)
    c = sim.controller
    assert c.dt == RATES.rate_dt and (c.att_every, c.pos_every) == (2, 5)
    assert c.rate.dt == RATES.rate_dt


def test_a_model_with_another_timestep_is_refused():
    sim = arena_simulation([ft.P0])
    from swarm_mj.loop.sim import Simulation
    with pytest.raises(ValueError, match="does not match physics_hz = 250"):
        Simulation(sim.model, 1, sim.vehicle, rates=LoopRates(physics_hz=250, rate_hz=250, attitude_hz=125, position_hz=50, planner_hz=50,
                                                      log_hz=50))


def test_slower_outer_loops_still_hover():
    """The cascade at other (valid) rates: position 50 Hz, attitude 100 Hz still holds a hover to 5 cm."""
    from swarm_mj.controllers.flight.trajectories import StepReference
    from swarm_mj.loop.sim import Simulation
    base = arena_simulation([ft.P0])
    rates = LoopRates(attitude_hz=100, position_hz=50)
    sim = Simulation(base.model, 1, base.vehicle, rates=rates)
    assert (sim.controller.att_every, sim.controller.pos_every) == (5, 10)
    p0 = np.array([ft.P0])
    sim.reset(p0 + (0.3, 0.0, 0.0))
    r = sim.run(StepReference(p0, p0, 0.0), 6.0)
    assert r.status == "timeout" and not r.contacts
    assert np.abs(r.log.pos[-100:, 0] - p0[0]).max() < 0.05
