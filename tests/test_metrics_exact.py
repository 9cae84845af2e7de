"""metrics.json from a synthetic log whose answers are known exactly (not bounds on clean runs).

Three UAVs over five samples: the closest pair is UAV2-UAV3 (not the first pair) at sample 3, two
contacts are recorded, and one column stands at a known distance. Every number is derived by hand.
"""

from __future__ import annotations

import json
import math
import numpy as np
import pytest

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.loop.log import ContactEvent, RunLog
from swarm_mj.run.metrics import RunIdentity, compute_metrics, pair_distances
from swarm_mj.run.runner import metrics_of, prepare
from swarm_mj.run.rundir import write_json_atomic
from swarm_mj.loop.sim import RunResult

T = 5
# pair (1, 2) is always 3 m apart; pair (2, 3) closes to 0.9 m at sample 3; pair (1, 3) stays > 3 m
Y3 = np.array([-2.0, -1.6, -1.2, -0.9, -1.5])
CONTACTS = [ContactEvent(0.02, "uav2/rotor_fl", "uav3/rotor_fr"), ContactEvent(0.03, "uav1/body", "ground")]
COLUMN = ObstacleField(np.array([[10.0, 5.0, 1.0, 5.0]]), np.zeros((0, 7)), np.zeros((0, 4)), ("c0",))


def synthetic_log() -> RunLog:
    log = RunLog(n_uav=3, nq=21, dt=0.01, capacity=T)
    x = np.arange(T) * 1.0  # the leader flies +x at 1 m per sample (100 m/s: the log is synthetic)
    log.t[:] = np.arange(T) * 0.01
    log.pos[:, 0] = np.column_stack([x, np.zeros(T), np.full(T, 2.0)])
    log.pos[:, 1] = np.column_stack([x, np.full(T, 3.0), np.full(T, 2.0)])  # 3 m from UAV1, always
    log.pos[:, 2] = np.column_stack([x, 3.0 + Y3, np.full(T, 2.0)])  # 2.0 .. 0.9 m from UAV2
    log.pos_sp[:] = log.pos
    log.pos_sp[2, 0, 0] += 0.3  # one tracking error of 0.3 m
    log.vel[:, :, 0] = 2.0
    log.vel[4, 1, 1] = 4.0  # the fastest: |(2, 4, 0)| = sqrt(20)
    log.count = T
    return log.trimmed()


def _metrics(contacts=CONTACTS) -> dict:
    return compute_metrics(RunIdentity("synthetic", "improved", 0), "collision", None, contacts, synthetic_log(),
                           COLUMN, np.array([0.0, 0.0, 2.0]), np.array([40.0, 0.0, 2.0]), 0.04, 0.01)


def test_the_closest_pair_is_found_wherever_it_is():
    m = _metrics()
    assert m["min_inter_uav_distance_m"] == 0.9  # UAV2-UAV3 at sample 3; the first pair never closes below 3 m
    d = pair_distances(synthetic_log().pos)
    assert d.shape == (T, 3) and d[:, 0].min() == 3.0


def test_contacts_are_counted_and_listed():
    m = _metrics()
    assert m["contacts"] == 2
    assert m["contact_events"] == [{"t": 0.02, "a": "uav2/rotor_fl", "b": "uav3/rotor_fr"},
                                   {"t": 0.03, "a": "uav1/body", "b": "ground"}]
    assert _metrics([])["contacts"] == 0


def test_the_other_metrics_have_their_exact_values():
    m = _metrics()
    # the column's surface at (10, 5), r = 1: UAV2 at (4, 3) is sqrt(36 + 4) - 1 away, the nearest of all
    assert m["min_obstacle_clearance_m"] == round(math.sqrt(40.0) - 1.0, 4)
    assert m["max_speed_mps"] == round(math.sqrt(20.0), 3)
    assert m["tracking_error_max_m"] == 0.3
    assert m["tracking_error_rms_m"] == round(math.sqrt(0.09 / 12), 4)  # one 0.3 m error among 4 x 3 samples
    assert m["path_length_m"] == [4.0, 4.0, round(float(np.sum(np.hypot(1.0, np.diff(Y3)))), 3)]
    assert m["path_length_ratio"] == 0.1  # 4 m of a 40 m straight line
    assert m["final_goal_distance_m"] == 36.0


def test_metrics_json_of_a_run_carries_the_counts(tmp_path):
    """Through runner.metrics_of and the atomic writer: what metrics.json says."""
    result = RunResult(status="collision", sim_time_s=0.04, wall_time_s=0.01, time_to_goal_s=None,
                       contacts=CONTACTS, log=synthetic_log(), steps=20, reason="contact")
    prep = prepare("open_field", duration_s=1.0)  # a real run's context, the synthetic log's result
    write_json_atomic(tmp_path / "metrics.json", metrics_of(prep, result))
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["contacts"] == 2 and len(m["contact_events"]) == 2
    assert m["min_inter_uav_distance_m"] == 0.9
    assert m["status"] == "collision" and m["end_reason"] == "contact" and m["scenario"] == "open_field"


@pytest.mark.parametrize("n", [2, 5])
def test_pair_distances_cover_every_pair(n):
    rng = np.random.default_rng(n)
    pos = rng.uniform(-5, 5, size=(7, n, 3))
    d = pair_distances(pos)
    brute = [[np.linalg.norm(pos[t, i] - pos[t, j]) for i in range(n) for j in range(i + 1, n)] for t in range(7)]
    assert np.allclose(d, brute)
