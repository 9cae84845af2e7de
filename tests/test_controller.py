"""The cascaded controller flying the X2 model in MuJoCo: hover, steps, tracking, recovery, saturation."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.mixer import Mixer
from controllers.rotations import tilt_of, yaw_of
from controllers.trajectories import CircleReference, LineReference, Setpoints, StepReference
from swarm_mj.airframe import load_airframe
from swarm_mj.compile import arena_simulation

P0 = np.array([0.0, 0.0, 2.0])


@pytest.fixture(scope="module")
def sim():
    return arena_simulation([P0])


def step_metrics(t: np.ndarray, y: np.ndarray, y0: float, y1: float) -> tuple[float, float]:
    """Settling time (last exit from the 5 % band) and overshoot (%) of a step from y0 to y1 at t = 0."""
    err = np.abs(y - y1) / abs(y1 - y0)
    outside = np.nonzero((err > 0.05) & (t >= 0))[0]
    settle = float(t[outside[-1]]) if len(outside) else 0.0
    overshoot = float(max(0.0, np.max((y[t >= 0] - y0) / (y1 - y0)) - 1.0) * 100)
    return settle, overshoot


def test_hover_holds_position_and_thrust(sim):
    sim.reset(P0[None], 0.0)
    r = sim.run(StepReference(P0, P0), 13.0)
    log = r.log
    hold = log.t >= 3.0  # settled by then; hold for 10 s
    drift = np.linalg.norm(log.pos[hold, 0] - P0, axis=1)
    tilt = np.degrees(tilt_of(log.quat[hold, 0]))
    thrust = log.rotor_thrust[hold, 0].sum(axis=1)
    weight = sim.vehicle.weight
    assert r.status == "timeout" and not r.contacts
    assert drift.max() < 0.02, f"hover drift {drift.max():.4f} m"
    assert tilt.max() < 1.0, f"hover tilt {tilt.max():.3f} deg"
    assert abs(thrust.mean() - weight) / weight < 0.01, f"thrust {thrust.mean():.3f} N vs m g {weight:.3f} N"
    assert log.t[hold][-1] - log.t[hold][0] >= 9.99


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_position_step_settles_without_overshoot(sim, axis):
    p1 = P0.copy()
    p1[axis] += 1.0
    sim.reset(P0[None], 0.0)
    r = sim.run(StepReference(P0, p1, t_step=0.5), 4.5)
    t = r.log.t - 0.5
    settle, overshoot = step_metrics(t, r.log.pos[:, 0, axis], P0[axis], p1[axis])
    assert settle <= 2.5, f"axis {axis}: settling {settle:.2f} s"
    assert overshoot <= 15.0, f"axis {axis}: overshoot {overshoot:.1f} %"
    others = [a for a in range(3) if a != axis]
    assert np.abs(r.log.pos[:, 0, others] - P0[others]).max() < 0.1  # no cross-coupling to speak of


@pytest.mark.parametrize("yaw1", [np.pi / 2, -np.pi / 2])
def test_yaw_step_turns_the_commanded_way(sim, yaw1):
    sim.reset(P0[None], 0.0)
    r = sim.run(StepReference(P0, P0, 0.0, yaw1, t_step=0.5), 4.5)
    t = r.log.t - 0.5
    yaw = yaw_of(r.log.quat[:, 0])
    settle, overshoot = step_metrics(t, yaw, 0.0, yaw1)
    early = (t > 0.05) & (t < 0.3)
    assert np.all(np.sign(yaw[early]) == np.sign(yaw1)), "yaw turned the wrong way (yaw gear sign?)"
    assert settle <= 2.5 and overshoot <= 15.0, f"yaw settle {settle:.2f} s overshoot {overshoot:.1f} %"
    assert np.linalg.norm(r.log.pos[:, 0] - P0, axis=1).max() < 0.05


def test_straight_line_at_cruise_speed(sim):
    sim.reset(P0[None], 0.0)
    ref = LineReference(P0, [1.0, 0.0, 0.0], speed=6.0, accel=3.0, t_start=0.5)
    r = sim.run(ref, 10.0)
    cruise = r.log.t > 0.5 + ref.t_ramp + 1.0
    err = np.linalg.norm(r.log.pos[cruise, 0] - r.log.pos_sp[cruise, 0], axis=1)
    speed = np.linalg.norm(r.log.vel[cruise, 0], axis=1)
    assert np.sqrt(np.mean(err**2)) <= 0.25, f"line RMS {np.sqrt(np.mean(err**2)):.3f} m"
    assert abs(speed.mean() - 6.0) < 0.1


def test_circle_tracking(sim):
    centre = P0 - (3.0, 0.0, 0.0)
    sim.reset(P0[None], 0.0)
    ref = CircleReference(centre, 3.0, 3.0, ramp_s=2.0)
    r = sim.run(ref, 12.0)
    steady = r.log.t > 4.0
    err = np.linalg.norm(r.log.pos[steady, 0] - r.log.pos_sp[steady, 0], axis=1)
    radius = np.linalg.norm(r.log.pos[steady, 0, :2] - centre[:2], axis=1)
    assert np.sqrt(np.mean(err**2)) <= 0.2, f"circle RMS {np.sqrt(np.mean(err**2)):.3f} m"
    assert np.abs(radius - 3.0).max() < 0.3


def test_recovers_from_45_degree_roll_and_spin(sim):
    sim.reset(P0[None], 0.0)
    half = np.radians(45.0) / 2
    sim.quat[0] = (np.cos(half), np.sin(half), 0.0, 0.0)
    sim.omega[0] = (2.0, 0.0, 0.0)
    sim.controller.reset(sim.omega)
    r = sim.run(StepReference(P0, P0), 5.0)
    assert r.status == "timeout" and not r.contacts, r.contacts
    end = r.log.t > 3.0
    assert np.degrees(tilt_of(r.log.quat[end, 0])).max() < 2.0
    assert np.linalg.norm(r.log.pos[end, 0] - P0, axis=1).max() < 0.2
    assert r.log.pos[:, 0, 2].min() > 1.0  # lost less than 1 m of height on the way


def test_commands_beyond_the_rotors_stay_finite_and_controlled(sim):
    """A 30 m sideways + 15 m up step with a 180 deg yaw at once: thrust limits, tilt limit, priorities."""
    sim.reset(P0[None], 0.0)
    p1 = P0 + (30.0, 0.0, 15.0)
    r = sim.run(StepReference(P0, p1, 0.0, np.pi * 0.99, t_step=0.2), 12.0)
    log = r.log
    assert r.status == "timeout" and np.isfinite(log.qpos).all()
    assert log.rotor_cmd.min() >= 0.0 and log.rotor_cmd.max() <= load_airframe().vehicle.thrust_max
    assert (log.rotor_cmd.max(axis=(1, 2)) >= 12.99).any(), "the test did not saturate the rotors"
    assert np.degrees(tilt_of(log.quat[:, 0])).max() < 55.0  # 40 deg tilt limit, plus transients
    assert np.linalg.norm(log.pos[-1, 0] - p1) < 0.5


def test_mixer_keeps_roll_pitch_before_yaw():
    v = load_airframe().vehicle
    mixer = Mixer(v, 3)
    collective = np.array([4 * v.thrust_max * 0.95, v.weight, v.weight])
    torque = np.array([[0.8, 0.0, 0.5], [0.0, 0.0, 2.0], [0.2, -0.1, 0.05]])
    f = mixer.allocate(collective, torque).copy()
    assert np.isfinite(f).all() and f.min() >= 0.0 and f.max() <= v.thrust_max
    got = f @ v.allocation.T  # [T, Mx, My, Mz]
    # UAV 0: near full collective + roll + yaw: roll kept, yaw given up first
    assert got[0, 1] == pytest.approx(0.8, rel=1e-6)
    assert abs(got[0, 3]) < 0.5
    # UAV 1: a huge yaw demand at hover: collective kept, yaw clipped to what the rotors allow
    assert got[1, 0] == pytest.approx(v.weight, rel=1e-6)
    assert 0.0 < got[1, 3] < 2.0
    # UAV 2: within limits: exact allocation
    np.testing.assert_allclose(got[2], [v.weight, 0.2, -0.1, 0.05], rtol=1e-9, atol=1e-12)
