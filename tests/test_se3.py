"""The geometric SE(3) controller (controllers/flight/se3.py) flying the X2 model: the cascade's battery."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.flight.se3 import SE3Controller
from swarm_mj.controllers.protocols import Setpoints, StateEstimate
from swarm_mj import flight_tests as ft
from swarm_mj.run import runner
from swarm_mj.model.airframe import load_airframe
from swarm_mj.loop.arena import arena_simulation
from swarm_mj.scenario import list_scenarios


@pytest.fixture(scope="module")
def sim():
    return arena_simulation([ft.P0], controller="se3")


def _state(quat=(1.0, 0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)) -> StateEstimate:
    return StateEstimate(np.array([ft.P0]), np.zeros((1, 3)), np.array([quat], float), np.array([omega], float))


def test_hover_output_is_weight_and_no_torque_and_a_tilt_is_righted():
    vehicle = load_airframe().vehicle
    ctl = SE3Controller()
    sp = Setpoints.zeros(1, overlays=False)
    sp.pos_sp[:] = ft.P0
    ctl.reset(vehicle, _state())
    u = ctl.compute(0.0, _state(), sp)
    assert u[0, 0] == pytest.approx(vehicle.weight, rel=1e-9) and np.abs(u[0, 1:]).max() < 1e-12
    half = np.radians(10.0) / 2  # rolled 10 deg right-wing-down about body x: the torque rolls it back
    u = ctl.compute(0.0, _state((np.cos(half), np.sin(half), 0.0, 0.0)), sp)
    assert u[0, 1] < 0.0 and abs(u[0, 2]) < 1e-9 and u[0, 0] == pytest.approx(vehicle.weight * np.cos(2 * half))
    u = ctl.compute(0.0, _state(omega=(0.0, 0.0, 1.0)), sp)  # spinning in yaw: damped
    assert u[0, 3] < 0.0


@pytest.mark.parametrize("wind", [(0.0, 0.0, 0.0), (4.0, -2.0, 0.0)])
def test_hover_holds_position_and_attitude(sim, wind):
    h = ft.hover(sim, wind=wind)
    assert h["status"] == "timeout" and h["contacts"] == 0 and h["held_s"] >= 9.99
    assert h["drift_max_m"] <= 0.02, h
    if not any(wind):
        assert h["tilt_max_deg"] <= 1.0 and abs(h["thrust_over_weight"] - 1.0) < 0.01, h
    else:
        assert 0.5 < h["tilt_max_deg"] < 5.0 and h["tilt_spread_deg"] < 1.0, h


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("size", [1.0, -1.0])
def test_position_step_settles_within_2_5_s_and_15_percent(sim, axis, size):
    s = ft.position_step(sim, axis, size)
    assert s.settle_s <= 2.5 and s.overshoot_pct <= 15.0, s
    assert s.final_error < 0.05 and not s.wrong_way and s.max_cross_m < 0.1, s


@pytest.mark.parametrize("yaw1", [np.pi / 2, -np.pi / 2])
def test_yaw_step_turns_the_commanded_way(sim, yaw1):
    s = ft.yaw_step(sim, yaw1)
    assert not s.wrong_way and s.settle_s <= 2.5 and s.overshoot_pct <= 15.0 and s.max_cross_m < 0.05, s


def test_straight_line_at_6_mps(sim):
    r = ft.line(sim, speed=6.0)
    assert r["rms_m"] <= 0.25 and abs(r["mean_speed_mps"] - 6.0) < 0.1, r


def test_circle_3_m_at_3_mps(sim):
    r = ft.circle(sim, radius=3.0, speed=3.0)
    assert r["rms_m"] <= 0.2 and r["radius_error_max_m"] < 0.3, r


def test_recovers_from_45_degree_roll_without_ground_contact(sim):
    r = ft.recovery(sim, roll_deg=45.0, rate=2.0)
    assert r["status"] == "timeout" and r["contacts"] == 0, r
    assert r["min_altitude_m"] > 1.0 and r["final_tilt_max_deg"] < 2.0 and r["final_pos_error_m"] < 0.2, r


def test_commands_beyond_the_rotors_stay_finite_and_within_the_tilt_limit(sim):
    r, _ = ft.saturation(sim)
    assert r["status"] == "timeout" and r["finite"], r
    assert r["rotor_cmd_min_n"] >= 0.0 and r["rotor_cmd_max_n"] <= load_airframe().vehicle.thrust_max, r
    assert r["tilt_max_deg"] < 50.0 and r["final_error_m"] < 0.5, r


@pytest.mark.parametrize(("efficiency", "max_err", "final_err"), [(0.7, 0.2, 0.03), (0.5, 0.45, 0.08)])
def test_holds_hover_through_a_rotor_losing_thrust(sim, efficiency, max_err, final_err):
    r = ft.rotor_fault(sim, efficiency=efficiency)
    assert r["status"] == "timeout" and r["contacts"] == 0, r
    assert r["max_error_m"] < max_err and r["final_error_m"] < final_err, r
    assert ft.hover(sim)["drift_max_m"] < 0.02  # the fault is cleared for the next test


@pytest.mark.slow
@pytest.mark.parametrize("scenario", [s.name for s in list_scenarios()])
def test_flies_every_shipped_scenario_without_contact(scenario):
    p = runner.prepare(scenario, seed=0, controller="se3")
    m = runner.metrics_of(p, runner.fly(p))
    assert m["controller"] == "se3"
    assert m["status"] == "reached" and m["contacts"] == 0, m["end_reason"]
    assert m["min_inter_uav_distance_m"] > 2 * p.airframe.radius, m  # never within a rotor disk of each other
    assert m["min_obstacle_clearance_m"] is None or m["min_obstacle_clearance_m"] >= 0.4, m
