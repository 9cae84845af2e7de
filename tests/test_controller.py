"""The cascaded controller flying the X2 model in MuJoCo: hover, steps, tracking, recovery, saturation."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.flight.mixer import Mixer
from swarm_mj import flight_tests as ft
from swarm_mj.model.airframe import load_airframe
from swarm_mj.loop.arena import arena_simulation


@pytest.fixture(scope="module")
def sim():
    return arena_simulation([ft.P0])


@pytest.mark.parametrize("wind", [(0.0, 0.0, 0.0), (4.0, -2.0, 0.0)])
def test_hover_holds_position_and_thrust(sim, wind):
    """Start 0.4 m off the hover point; hold it for 10 s within 2 cm and 1 deg, in still air and in wind."""
    h = ft.hover(sim, wind=wind)
    assert h["status"] == "timeout" and h["contacts"] == 0 and h["held_s"] >= 9.99
    assert h["drift_max_m"] < 0.02, h
    if not any(wind):
        assert h["tilt_max_deg"] < 1.0, h
        assert abs(h["thrust_over_weight"] - 1.0) < 0.01, h
    else:  # leaning into the wind (drag balance, ~2 deg at 4.5 m/s) but holding the attitude steady
        assert 0.5 < h["tilt_max_deg"] < 5.0 and h["tilt_spread_deg"] < 1.0, h


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("size", [1.0, -1.0])
def test_position_step_settles_without_overshoot(sim, axis, size):
    s = ft.position_step(sim, axis, size)
    assert s.settle_s <= 2.5, s
    assert s.overshoot_pct <= 15.0, s
    assert s.final_error < 0.05 and not s.wrong_way, s
    assert s.max_cross_m < 0.1, s  # no cross-coupling to speak of


@pytest.mark.parametrize("yaw1", [np.pi / 2, -np.pi / 2])
def test_yaw_step_turns_the_commanded_way(sim, yaw1):
    s = ft.yaw_step(sim, yaw1)
    assert not s.wrong_way, "yaw turned the wrong way (yaw gear sign?)"
    assert s.settle_s <= 2.5 and s.overshoot_pct <= 15.0, s
    assert s.max_cross_m < 0.05, s


def test_straight_line_at_cruise_speed(sim):
    r = ft.line(sim, speed=6.0)
    assert r["rms_m"] <= 0.25, r
    assert abs(r["mean_speed_mps"] - 6.0) < 0.1, r


def test_circle_tracking(sim):
    r = ft.circle(sim, radius=3.0, speed=3.0)
    assert r["rms_m"] <= 0.2, r
    assert r["radius_error_max_m"] < 0.3, r


def test_recovers_from_45_degree_roll_and_spin(sim):
    r = ft.recovery(sim, roll_deg=45.0, rate=2.0)
    assert r["status"] == "timeout" and r["contacts"] == 0, r
    assert r["final_tilt_max_deg"] < 2.0 and r["final_pos_error_m"] < 0.2, r
    assert r["min_altitude_m"] > 1.0, r  # lost less than 1 m of height on the way


def test_commands_beyond_the_rotors_stay_finite_and_controlled(sim):
    """A 30 m sideways + 15 m up step with a 180 deg yaw at once: thrust limits, tilt limit, priorities."""
    r, _ = ft.saturation(sim)
    assert r["status"] == "timeout" and r["finite"], r
    assert r["rotor_cmd_min_n"] >= 0.0 and r["rotor_cmd_max_n"] <= load_airframe().vehicle.thrust_max, r
    assert r["saturated_fraction"] > 0.0, "the test did not saturate the rotors"
    assert r["tilt_max_deg"] < 50.0, r  # 40 deg tilt limit, plus transients
    assert r["final_error_m"] < 0.5, r


@pytest.mark.parametrize(("efficiency", "max_err", "final_err"), [(0.7, 0.2, 0.03), (0.5, 0.45, 0.05)])
def test_holds_hover_through_a_rotor_losing_thrust(sim, efficiency, max_err, final_err):
    r = ft.rotor_fault(sim, efficiency=efficiency)
    assert r["status"] == "timeout" and r["contacts"] == 0, r
    assert r["max_error_m"] < max_err and r["final_error_m"] < final_err, r
    assert r["rotor_cmd_max_n"] > 3.25 / efficiency * 0.95, r  # the weak rotor is commanded up to make up
    # and the fault is cleared for the next test: a healthy hover again
    h = ft.hover(sim)
    assert h["drift_max_m"] < 0.02, h


def test_mixer_keeps_roll_pitch_before_yaw():
    v = load_airframe().vehicle
    mixer = Mixer(v, 3)
    collective = np.array([4 * v.thrust_max * 0.95, v.weight, v.weight])
    torque = np.array([[0.8, 0.0, 0.5], [0.0, 0.0, 2.0], [0.2, -0.1, 0.05]])
    f = mixer.allocate(collective, torque).copy()
    assert np.isfinite(f).all() and f.min() >= 0.0 and f.max() <= v.thrust_max
    got = f @ v.allocation.T  # [T, Mx, My, Mz]
    # UAV 0: near full collective + roll + yaw: roll kept exactly, collective lowered until the
    # high rotors sit at 13 N, and no headroom is left for yaw (a left rotor at its limit)
    roll_share = 0.8 / (4 * 0.18)
    assert got[0, 1] == pytest.approx(0.8, rel=1e-9)
    assert got[0, 0] == pytest.approx(4 * (v.thrust_max - roll_share), rel=1e-9)
    assert abs(got[0, 3]) < 1e-9
    # UAV 1: a huge yaw demand at hover: collective kept, yaw clipped to what the rotors allow
    assert got[1, 0] == pytest.approx(v.weight, rel=1e-6)
    assert 0.0 < got[1, 3] < 2.0
    # UAV 2: within limits: exact allocation
    np.testing.assert_allclose(got[2], [v.weight, 0.2, -0.1, 0.05], rtol=1e-9, atol=1e-12)


def test_mixer_never_returns_nan_for_absurd_commands():
    v = load_airframe().vehicle
    mixer = Mixer(v, 4)
    collective = np.array([1e6, -5.0, 0.0, 30.0])
    torque = np.array([[1e3, -1e3, 1e3], [5.0, 5.0, -5.0], [0.0, 0.0, 0.0], [-50.0, 0.0, 0.0]])
    f = mixer.allocate(collective, torque)
    assert np.isfinite(f).all() and f.min() >= 0.0 and f.max() <= v.thrust_max
    assert (f @ v.allocation.T)[3, 1] < 0.0  # roll authority kept, the right way
