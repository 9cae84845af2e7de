"""The harder map families of issue 16 (scenarios/families/): never a collision, with numbers.

Each family is flown on seeds 0-9 (71 flights, 50 s on this 2-core machine when quiet; the full 30-seed
sweep and every failure by cause are in docs/RESULTS.md, "harder maps"). Asserted: 0 contacts, the
status the sweep measured (reached, all 70), and the least obstacle clearance and
inter-UAV separation (after the flight window's start) above floors 0.05 m below the sweep's.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm_mj.run import runner

FAMILIES = Path(__file__).resolve().parents[1] / "scenarios" / "families"

# (family, seed, status, least clearance, least separation): seeds 0-9 of every family as the
# 30-seed sweep flew them (docs/RESULTS.md, "harder maps"), the floors 0.05 m below its values.
# Every one now arrives: slalom_channel 8 and 9, forest_dense 2 and 4, forest_denser 0, 5 and 7
# timed out (deadlocks) until the followers' trap windows held samples of the V only and the
# safety filter's obstacle limit kept the way between surfaces (tests/test_formation_cycle.py).
# No run touches anything (slalom_channel seed 8's contact, a loss of tracking, was an expected
# failure until the reference's feed-forward and braking-first slew: docs/planner.md, section 5).
CASES = [
    ("slalom_channel", 0, "reached", 0.65, 1.17),
    ("slalom_channel", 1, "reached", 0.64, 0.85),
    ("slalom_channel", 2, "reached", 0.70, 1.01),
    ("slalom_channel", 3, "reached", 0.59, 0.91),
    ("slalom_channel", 4, "reached", 0.74, 0.81),
    ("slalom_channel", 5, "reached", 0.72, 1.09),
    ("slalom_channel", 6, "reached", 0.70, 1.07),
    ("slalom_channel", 7, "reached", 0.51, 0.81),
    ("slalom_channel", 8, "reached", 0.73, 0.98),
    ("slalom_channel", 9, "reached", 0.63, 0.95),
    ("goal_behind_column", 0, "reached", 0.93, 1.25),
    ("goal_behind_column", 1, "reached", 0.76, 1.27),
    ("goal_behind_column", 2, "reached", 0.89, 1.18),
    ("goal_behind_column", 3, "reached", 0.68, 1.19),
    ("goal_behind_column", 4, "reached", 0.73, 1.20),
    ("goal_behind_column", 5, "reached", 0.73, 1.29),
    ("goal_behind_column", 6, "reached", 0.82, 1.30),
    ("goal_behind_column", 7, "reached", 0.78, 1.17),
    ("goal_behind_column", 8, "reached", 0.75, 1.29),
    ("goal_behind_column", 9, "reached", 0.92, 1.20),
    ("low_wall", 0, "reached", 1.03, 1.28),
    ("low_wall", 1, "reached", 1.06, 1.30),
    ("low_wall", 2, "reached", 1.03, 1.05),
    ("low_wall", 3, "reached", 1.00, 1.31),
    ("low_wall", 4, "reached", 0.75, 1.00),
    ("low_wall", 5, "reached", 0.99, 1.29),
    ("low_wall", 6, "reached", 1.07, 1.32),
    ("low_wall", 7, "reached", 0.95, 1.30),
    ("low_wall", 8, "reached", 1.09, 1.31),
    ("low_wall", 9, "reached", 1.02, 1.30),
    ("funnel", 0, "reached", 0.90, 1.25),
    ("funnel", 1, "reached", 0.87, 1.25),
    ("funnel", 2, "reached", 0.88, 1.27),
    ("funnel", 3, "reached", 0.88, 1.26),
    ("funnel", 4, "reached", 0.91, 1.25),
    ("funnel", 5, "reached", 0.87, 1.26),
    ("funnel", 6, "reached", 0.93, 1.26),
    ("funnel", 7, "reached", 0.88, 1.25),
    ("funnel", 8, "reached", 0.90, 1.25),
    ("funnel", 9, "reached", 0.91, 1.25),
    ("narrow_gap", 0, "reached", 1.09, 1.29),
    ("narrow_gap", 1, "reached", 0.87, 1.30),
    ("narrow_gap", 2, "reached", 1.06, 1.29),
    ("narrow_gap", 3, "reached", 1.08, 1.31),
    ("narrow_gap", 4, "reached", 0.87, 1.31),
    ("narrow_gap", 5, "reached", 1.14, 1.29),
    ("narrow_gap", 6, "reached", 1.10, 1.32),
    ("narrow_gap", 7, "reached", 1.12, 1.30),
    ("narrow_gap", 8, "reached", 1.00, 1.30),
    ("narrow_gap", 9, "reached", 1.06, 1.30),
    ("forest_dense", 0, "reached", 0.83, 1.32),
    ("forest_dense", 1, "reached", 1.03, 1.23),
    ("forest_dense", 2, "reached", 0.87, 1.25),
    ("forest_dense", 3, "reached", 0.86, 1.18),
    ("forest_dense", 4, "reached", 0.93, 1.31),
    ("forest_dense", 5, "reached", 0.95, 1.31),
    ("forest_dense", 6, "reached", 1.06, 1.32),
    ("forest_dense", 7, "reached", 0.91, 1.26),
    ("forest_dense", 8, "reached", 0.89, 1.28),
    ("forest_dense", 9, "reached", 0.94, 1.26),
    ("forest_denser", 0, "reached", 1.52, 1.05),
    ("forest_denser", 1, "reached", 0.90, 1.21),
    ("forest_denser", 2, "reached", 1.06, 0.88),
    ("forest_denser", 3, "reached", 0.82, 1.20),
    ("forest_denser", 4, "reached", 0.97, 1.07),
    ("forest_denser", 5, "reached", 0.86, 1.15),
    ("forest_denser", 6, "reached", 0.82, 1.17),
    ("forest_denser", 7, "reached", 0.83, 1.25),
    ("forest_denser", 8, "reached", 0.95, 1.20),
    ("forest_denser", 9, "reached", 1.10, 1.22),
]


@pytest.mark.slow
@pytest.mark.parametrize("family,seed,status,clearance,separation", CASES)
def test_family_flies_without_contact(family, seed, status, clearance, separation):
    p = runner.prepare(FAMILIES / f"{family}.toml", seed=seed)
    m = runner.metrics_of(p, runner.fly(p))
    assert m["contacts"] == 0 and m["status"] == status, m["end_reason"]
    assert m["min_obstacle_clearance_m"] >= clearance, m
    assert m["min_inter_uav_distance_flight_m"] >= separation, m


def test_goal_too_close_for_any_formation_is_refused():
    """A goal in a closed pocket 3.1 m x 5 m: the V's outer slots 0.5 m from its walls, no free place."""
    from swarm_mj.errors import InputError
    from swarm_mj.scenario import Scenario, resolve

    walls = [((31.0, 0.0), (0.4, 3.0)), ((27.1, 0.0), (0.4, 3.0)), ((29.05, 2.9), (1.95, 0.4)),
             ((29.05, -2.9), (1.95, 0.4))]
    cols = [{"shape": "box", "center": [x, y, 2.5], "size": [hx, hy, 2.5]} for (x, y), (hx, hy) in walls]
    with pytest.raises(InputError) as e:
        resolve(Scenario.from_dict({"name": "ringed", "swarm": {"start": [0.0, 0.0, 2.0], "goal": [30.0, 0.0, 2.0]},
                                    "obstacles": cols}))
    msg = str(e.value)
    assert "swarm.goal" in msg and "does not fit" in msg and "\n" not in msg, msg
