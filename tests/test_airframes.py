"""The second airframe (models/crazyflie2.toml) and the gains derived from the airframe
(controllers/flight/gains.py): published parameters, the X2's gains unchanged bit for bit, the
Crazyflie's flight tests under both controllers, [airframe] in scenario files, the compiled cascade."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.flight.cascade import ControllerGains
from swarm_mj.controllers.flight.gains import cascade_gains, se3_gains, time_scales
from swarm_mj.controllers.flight.se3 import SE3Controller, SE3Gains
from swarm_mj import flight_tests as ft
from swarm_mj.run import runner
from swarm_mj.model.airframe import airframe_named, controller_for, shipped_airframes
from swarm_mj.loop.arena import arena_simulation
from swarm_mj.errors import InputError
from swarm_mj.scenario import list_scenarios, load_scenario

X2, CF = airframe_named("x2"), airframe_named("crazyflie2")


def test_the_x2_gains_are_the_reference_design_bit_for_bit():
    assert cascade_gains(X2.vehicle, X2.vehicle) == ControllerGains()
    assert se3_gains(X2.vehicle, X2.vehicle) == SE3Gains()
    ctl, gains = controller_for(X2, "se3")
    assert gains == ControllerGains() and ctl.gains == SE3Gains()


def test_the_crazyflie_is_built_from_its_published_parameters():
    v = CF.vehicle
    assert shipped_airframes() == ("x2", "crazyflie2")
    assert v.mass == pytest.approx(0.027)  # Bitcraze: 27 g
    assert v.inertia == (16.571710e-6, 16.655602e-6, 29.261652e-6)  # Foerster 2015
    np.testing.assert_allclose(np.hypot(*v.rotor_pos.T), 0.046, rtol=1e-3)  # 92 mm motor-to-motor diagonal
    assert v.yaw_coeff == 0.005964552 and v.thrust_max == 0.159
    assert 2.3 < 4 * v.thrust_max / v.weight < 2.5  # thrust-to-weight 2.4 (X2: 4.0)
    assert CF.radius < 0.07 and 2 * CF.radius < 0.14  # 0.14 m tip to tip (X2: 0.72 m)
    # Bitcraze's motor map: diagonals alike, and the other way round from the X2's
    assert v.spin[0] == v.spin[3] == -v.spin[1] == -v.spin[2] == -X2.vehicle.spin[0]


def test_the_crazyflie_gains_are_the_reference_design_twice_as_fast_inside():
    s = time_scales(CF.vehicle, X2.vehicle)
    assert s.inner == (2.0, 2.0, 2.0)  # motor lag 0.03 / 0.015 s; the rotors' angular authority allows more
    assert s.outer == (1.0, 1.0, 1.0)  # same tilt limit, same outer bandwidth
    g = cascade_gains(CF.vehicle, X2.vehicle)
    assert g.rate.kp == (44.0, 44.0, 28.0) and g.rate.ki == (32.0, 32.0, 16.0) and g.rate.kd == (0.25, 0.25, 0.0)
    assert g.attitude.kp == (16.0, 16.0, 6.0) and g.position == ControllerGains().position
    s3 = se3_gains(CF.vehicle, X2.vehicle)
    assert s3.kR == (600.0, 600.0, 48.0) and s3.kW == (40.0, 40.0, 12.0) and s3.kx == SE3Gains().kx
    slow = airframe_named("x2").vehicle
    from dataclasses import replace

    sluggish = replace(slow, motor_tau=0.06)  # a slower motor slows every loop
    assert time_scales(sluggish, X2.vehicle).outer == (0.5, 0.5, 0.5)


@pytest.fixture(scope="module", params=["cascade", pytest.param("se3", marks=pytest.mark.slow)])  # se3: NumPy loop
def cf_sim(request):
    return arena_simulation([ft.P0], controller=request.param, airframe=CF)


def test_crazyflie_hover_steps_and_yaw(cf_sim):
    h = ft.hover(cf_sim)
    assert h["contacts"] == 0 and h["drift_max_m"] < 0.01 and h["tilt_max_deg"] < 0.5, h
    assert abs(h["thrust_over_weight"] - 1.0) < 0.01, h
    for axis in (0, 2):
        s = ft.position_step(cf_sim, axis)
        assert s.settle_s <= 2.0 and s.overshoot_pct <= 10.0 and s.final_error < 0.02 and not s.wrong_way, s
    s = ft.yaw_step(cf_sim, -np.pi / 2)
    assert not s.wrong_way and s.settle_s <= 1.0 and s.overshoot_pct < 1.0, s  # twice the X2's attitude bandwidth


def test_crazyflie_tracking_recovery_and_saturation(cf_sim):
    r = ft.line(cf_sim, speed=3.0)  # its cruise-speed cap
    assert r["rms_m"] < 0.05 and abs(r["mean_speed_mps"] - 3.0) < 0.05, r
    r = ft.circle(cf_sim)
    assert r["rms_m"] < 0.06 and r["radius_error_max_m"] < 0.06, r
    r = ft.recovery(cf_sim)
    assert r["contacts"] == 0 and r["time_to_level_s"] < 1.0 and r["min_altitude_m"] > 1.9, r
    r, _ = ft.saturation(cf_sim)
    assert r["finite"] and 0.0 <= r["rotor_cmd_min_n"] and r["rotor_cmd_max_n"] <= CF.vehicle.thrust_max, r
    assert r["saturated_fraction"] > 0.0 and r["tilt_max_deg"] < 45.0 and r["final_error_m"] < 0.05, r


def test_a_scenario_file_chooses_the_airframe(tmp_path):
    sc = tmp_path / "cf.toml"
    sc.write_text('name = "cf"\n[swarm]\nstart = [0, 0, 2]\ngoal = [30, 0, 2]\n[airframe]\nmodel = "crazyflie2"\n')
    p = runner.prepare(str(sc), duration_s=1.0)
    assert p.airframe.name == "crazyflie2" and p.planner_config.cruise_speed == 3.0  # the airframe's cap
    assert p.sim.controller.rate.K[0, 0] == pytest.approx(44.0 * CF.vehicle.inertia[0])  # the derived gains fly
    m = runner.metrics_of(p, runner.fly(p))
    assert m["airframe"] == "crazyflie2" and m["contacts"] == 0
    from swarm_mj.run.resolved import tables_of

    assert tables_of(p)["airframe"] == {"model": "crazyflie2"}  # the run folder's scenario.toml re-flies it
    own = tmp_path / "params" / "heavy.toml"  # a parameter file of one's own, relative to the scenario
    own.parent.mkdir()
    own.write_text(CF_TOML.replace('name = "crazyflie2"', 'name = "heavy_cf"').replace("mass_kg = 0.017", "mass_kg = 0.022"))
    sc.write_text(sc.read_text().replace('"crazyflie2"', '"params/heavy.toml"'))
    assert runner.prepare(str(sc), duration_s=1.0).airframe.vehicle.mass == pytest.approx(0.032)
    sc.write_text(sc.read_text().replace('"params/heavy.toml"', '"crazyfly2"'))
    with pytest.raises(InputError, match=r"key 'airframe.model': no shipped airframe 'crazyfly2' .*did you mean 'crazyflie2'"):
        load_scenario(sc)
    assert runner.prepare("open_field", airframe="x2", duration_s=1.0).planner_config.cruise_speed == 6.0


CF_TOML = (airframe_named.__globals__["MODELS_DIR"] / "crazyflie2.toml").read_text()


def test_the_compiled_cascade_flies_the_crazyflie_as_the_numpy_one():
    runs = {}
    for engine in ("compiled", "numpy"):
        p = runner.prepare("sparse_columns", airframe="crazyflie2", duration_s=1.0, engine=engine)
        assert p.sim.engine == engine
        runs[engine] = runner.fly(p).log.pos
    np.testing.assert_allclose(runs["compiled"], runs["numpy"], atol=1e-9)
    assert np.ptp(runs["numpy"][:, 0, 0]) > 0.3  # it flew


# goal_near_obstacles timed out with the Crazyflie (0 contacts) from the single-file goal stage (GoalFit) until
# the leader's slow-down ignored the followers settling into their fitted goal slots (leader_follower.py):
# at 3 m/s the slowed leader was overtaken and shut out of its goal. Now it arrives as the others do.
@pytest.mark.slow
@pytest.mark.parametrize("scenario", [s.name for s in list_scenarios()])
def test_the_crazyflie_flies_every_shipped_scenario(scenario):
    p = runner.prepare(scenario, seed=0, airframe="crazyflie2")
    m = runner.metrics_of(p, runner.fly(p))
    assert m["contacts"] == 0, m  # never a contact, arrived or not
    assert m["airframe"] == "crazyflie2" and m["status"] == "reached", m["end_reason"]
    # the Crazyflie's cruise is 3 m/s; the vehicle overshoots its reference in turns (3.55 m/s is the most
    # measured over these scenarios at seed 0, 18 % over): bounded here at 3.6, 20 % over cruise
    assert m["max_speed_mps"] < 3.6, m
    assert m["min_obstacle_clearance_m"] is None or m["min_obstacle_clearance_m"] >= 0.4, m


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["target_behind_obstacle"])  # every scenario: the campaign in docs/airframes.md
def test_the_crazyflie_flies_the_paper_scenarios_with_se3(scenario):
    p = runner.prepare(scenario, seed=0, airframe="crazyflie2", controller="se3")
    assert isinstance(p.sim.controller, SE3Controller) and p.sim.controller.gains.kR[0] == 600.0
    m = runner.metrics_of(p, runner.fly(p))
    assert m["status"] == "reached" and m["contacts"] == 0, m["end_reason"]


def test_a_sweep_varies_the_airframe(tmp_path):
    from swarm_mj.campaign.sweep import plan, run_sweep

    items = plan(["open_field"], [0], ["improved"], [None], 1.0, airframes=["x2", "crazyflie2"])
    assert [it.airframe for it in items] == ["x2", "crazyflie2"] and items[1].key.endswith("|crazyflie2")
    run_sweep(items, tmp_path, jobs=1, progress=False)
    recs = [__import__("json").loads(x) for x in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert sorted(r["airframe"] for r in recs) == ["crazyflie2", "x2"] and all(r["contacts"] == 0 for r in recs)
    assert "(crazyflie2)" in (tmp_path / "summary.md").read_text()
    with pytest.raises(InputError, match="--airframes 'cf3': no shipped airframe"):
        plan(["open_field"], [0], ["improved"], [None], 1.0, airframes=["cf3"])


@pytest.mark.slow
def test_the_controller_report_gives_the_crazyflies_numbers(tmp_path):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "cf.json"
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, str(root / "scripts" / "controller_report.py"), "--airframe", "crazyflie2",
                        "--out", str(out)], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    rep = json.loads(out.read_text())
    assert rep["hover"]["drift_max_m"] < 0.01 and rep["step_x"]["settle_s"] < 2.0, rep
    assert rep["line_3mps"]["rms_m"] < 0.05 and rep["recovery_45deg_2rads"]["contacts"] == 0, rep
    assert "line_3mps" in r.stdout and "rotor_fault_50pct" in r.stdout
