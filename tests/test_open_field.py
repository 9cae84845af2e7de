"""The swarm flying the paper's V 40 m over an open field, and determinism for a fixed seed."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.run.runner import fly, metrics_of, prepare


@pytest.fixture(scope="module")
def open_field():
    p = prepare("open_field", planner="improved", seed=0)
    return metrics_of(p, fly(p))


def test_open_field_reaches_in_formation(open_field):
    m = open_field
    assert m["status"] == "reached", m["end_reason"]
    assert m["contacts"] == 0
    assert m["min_inter_uav_distance_m"] >= 1.0
    assert m["max_speed_mps"] <= 1.1 * 6.0
    assert m["tracking_error_rms_m"] < 0.15


@pytest.mark.parametrize("planner", ["improved", "traditional"])
def test_open_field_traditional_also_reaches(planner):
    p = prepare("open_field", planner=planner, seed=0)
    m = metrics_of(p, fly(p))
    assert m["status"] == "reached" and m["contacts"] == 0


def test_same_seed_same_trajectory_and_metrics():
    def run():
        p = prepare("open_field", planner="improved", seed=3, duration_s=6.0)
        r = fly(p)
        m = metrics_of(p, r)
        return {k: v for k, v in m.items() if k not in ("wall_time_s", "realtime_factor")}, r.log

    (ma, la), (mb, lb) = run(), run()
    assert ma == mb
    assert np.array_equal(la.qpos, lb.qpos) and np.array_equal(la.rotor_cmd, lb.rotor_cmd)


def test_crosswind_open_field_still_reaches(tmp_path):
    """[environment] wind_mps: a 4 m/s crosswind acts through the drag model; the integrators hold the line."""
    from swarm_mj.scenario import SCENARIO_DIR

    text = (SCENARIO_DIR / "open_field.toml").read_text().replace('name = "open_field"', 'name = "windy"')
    f = tmp_path / "windy.toml"
    f.write_text(text + "\n[environment]\nwind_mps = [0.0, 4.0, 0.0]\n")
    p = prepare(f, planner="improved", seed=0)
    assert tuple(p.model.opt.wind) == (0.0, 4.0, 0.0)
    r = fly(p)
    m = metrics_of(p, r)
    assert m["status"] == "reached" and m["contacts"] == 0, m["end_reason"]
    assert m["min_inter_uav_distance_m"] >= 1.0
    assert m["tracking_error_rms_m"] < 0.2
    # the air moves toward +y, so drag pushes +y and the swarm leans into the wind: thrust axis toward -y
    from swarm_mj.controllers.flight.rotations import quat_to_body_z

    bz = quat_to_body_z(r.log.quat[len(r.log.t) // 2:, 0])
    assert bz[:, 1].mean() < -0.01


NOISY = """
[sensors]
position_noise_m = 0.005
velocity_noise_mps = 0.05
attitude_noise_deg = 0.5
gyro_noise_dps = 1.0
"""


def _noisy_scenario(tmp_path):
    from swarm_mj.scenario import SCENARIO_DIR

    text = (SCENARIO_DIR / "open_field.toml").read_text().replace('name = "open_field"', 'name = "noisy"')
    f = tmp_path / "noisy.toml"
    f.write_text(text + NOISY)
    return f


def test_sensor_noise_is_flown_through_and_replayed_by_the_seed(tmp_path):
    f = _noisy_scenario(tmp_path)

    def run(seed):
        p = prepare(f, planner="improved", seed=seed, duration_s=12.0)
        r = fly(p)
        return metrics_of(p, r), r.log

    (ma, la), (_, lb), (_, lc) = run(0), run(0), run(1)
    assert ma["status"] == "reached" and ma["contacts"] == 0, ma["end_reason"]
    assert ma["min_inter_uav_distance_m"] >= 1.0
    assert np.array_equal(la.qpos, lb.qpos)  # the same seed replays the same noise
    assert not np.array_equal(la.qpos, lc.qpos)  # another seed draws other noise
    # the noise is felt: the thrust commands jitter far more than in a noise-free flight
    p0 = prepare("open_field", planner="improved", seed=0, duration_s=12.0)
    quiet = fly(p0).log
    jitter = lambda log: np.abs(np.diff(log.rotor_cmd[50:300], axis=0)).mean()  # noqa: E731
    assert jitter(la) > 3 * jitter(quiet)


def test_a_motor_fault_in_flight_is_survived(tmp_path):
    """[[faults]]: UAV3's front-left rotor keeps 60 % of its thrust from t = 3 s; the swarm still arrives."""
    from swarm_mj.scenario import SCENARIO_DIR

    text = (SCENARIO_DIR / "open_field.toml").read_text().replace('name = "open_field"', 'name = "faulty"')
    f = tmp_path / "faulty.toml"
    f.write_text(text + '\n[[faults]]\nuav = 3\nrotor = "fl"\nt_s = 3.0\nefficiency = 0.6\n')
    p = prepare(f, planner="improved", seed=0)
    r = fly(p)
    m = metrics_of(p, r)
    assert m["status"] == "reached" and m["contacts"] == 0, m["end_reason"]
    assert m["min_inter_uav_distance_m"] >= 1.0
    assert p.sim.efficiency[2, 0] == pytest.approx(0.6) and (p.sim.efficiency == 1.0).sum() == 4 * 5 - 1
    late = r.log.t > 4.0
    assert r.log.rotor_cmd[late, 2, 0].mean() > 1.3 * r.log.rotor_cmd[late, 1, 0].mean()  # UAV3 works harder
