"""The swarm flying the paper's V 40 m over an open field, and determinism for a fixed seed."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.runner import fly, metrics_of, prepare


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
