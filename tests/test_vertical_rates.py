"""The climb and descent rates the airframe holds (models/<name>.toml [flight], controllers/planning/
vertical_rates.py): the kernel's scaling, the airframes' declared rates against momentum theory, the
runner's cap, and a low wall flown over by both airframes within their rates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_mj.controllers.planning.vertical_rates import vertical_rate_limit
from swarm_mj.model.airframe import airframe_named
from swarm_mj.run import runner

GRAVITY = 9.81


@pytest.mark.parametrize("fn", [vertical_rate_limit, vertical_rate_limit.py_func], ids=["compiled", "numpy"])
def test_the_limit_scales_the_command_in_its_own_direction(fn):
    v = np.array([[4.0, 0.0, 3.0], [0.0, 3.0, -4.0], [6.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    lim = np.full(4, 6.0)
    fn(v, 2.0, 1.5, lim)
    # |v| = 5 climbing at 3: 5 x 2 / 3; |v| = 5 descending at 4: 5 x 1.5 / 4; within the rates: untouched
    assert lim == pytest.approx([5.0 * 2.0 / 3.0, 5.0 * 1.5 / 4.0, 6.0, 6.0], abs=1e-12)
    sat = v * np.minimum(1.0, lim / np.maximum(np.linalg.norm(v, axis=1), 1e-12))[:, None]
    assert sat[0, 2] == pytest.approx(2.0) and sat[1, 2] == pytest.approx(-1.5)
    assert sat[0, 0] / sat[0, 2] == pytest.approx(4.0 / 3.0)  # the direction is kept


def _hover_induced_velocity(frame) -> float:
    """Momentum theory: v_h = sqrt(T / (2 rho A)) per rotor at hover, A the disk area."""
    thrust = frame.vehicle.mass * GRAVITY / 4.0
    return math.sqrt(thrust / (2.0 * frame.air_density * math.pi * frame.disk_radius**2))


@pytest.mark.parametrize("name, climb, descent, v_h", [("x2", 2.0, 1.5, 5.04), ("crazyflie2", 1.0, 1.0, 3.98)])
def test_the_airframes_declare_rates_below_the_vortex_ring_region(name, climb, descent, v_h):
    frame = airframe_named(name)
    assert (frame.climb_rate_mps, frame.descent_rate_mps) == (climb, descent)
    assert _hover_induced_velocity(frame) == pytest.approx(v_h, abs=0.01)
    assert frame.descent_rate_mps <= 0.35 * v_h  # the vortex-ring region opens at about 0.5 v_h


def test_the_runner_takes_the_airframes_rates_and_a_scenario_may_only_lower_them(tmp_path):
    sc = tmp_path / "cf.toml"
    base = 'name = "cf"\n[swarm]\nstart = [0, 0, 2]\ngoal = [30, 0, 2]\n'
    sc.write_text(base + '[airframe]\nmodel = "crazyflie2"\n')
    cfg = runner.prepare(str(sc), duration_s=0.1).planner_config
    assert (cfg.climb_rate, cfg.descent_rate) == (1.0, 1.0)
    sc.write_text(base + '[planner]\nclimb_rate = 5.0\ndescent_rate = 0.5\n[airframe]\nmodel = "crazyflie2"\n')
    cfg = runner.prepare(str(sc), duration_s=0.1).planner_config
    assert (cfg.climb_rate, cfg.descent_rate) == (1.0, 0.5)
    sc.write_text(base)
    cfg = runner.prepare(str(sc), duration_s=0.1).planner_config
    assert (cfg.climb_rate, cfg.descent_rate, cfg.vertical_rates) == (2.0, 1.5, True)


@pytest.mark.slow
@pytest.mark.parametrize("airframe, rate_up, rate_down", [("x2", 2.0, 1.5), ("crazyflie2", 1.0, 1.0)])
def test_a_low_wall_is_flown_over_within_the_airframes_rates(tmp_path, airframe, rate_up, rate_down):
    from swarm_mj.scenario.load import SCENARIO_DIR

    text = (SCENARIO_DIR / "families" / "low_wall.toml").read_text() + f'\n[airframe]\nmodel = "{airframe}"\n'
    sc = tmp_path / "low_wall.toml"
    sc.write_text(text)
    p = runner.prepare(str(sc), seed=0)
    res = runner.fly(p)
    log = res.log
    c = log.count
    assert res.status == "reached" and not res.contacts
    assert log.pos[:c, :, 2].max() > 3.8  # it went over the 3 m wall, not round it
    vz_sp = log.vel_sp[:c, :, 2]
    # the commands keep the airframe's rates (without the limit the X2's followers were asked 1.80 m/s
    # down, the Crazyflie's 1.44 m/s), and the flown vertical speeds stay within 30 % of them
    assert vz_sp.max() <= rate_up + 1e-9 and -vz_sp.min() <= rate_down + 1e-9
    vz = log.vel[:c, :, 2]
    assert vz.max() <= 1.3 * rate_up and -vz.min() <= 1.3 * rate_down
