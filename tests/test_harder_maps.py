"""The harder map families of issue 16 (scenarios/families/): never a collision, with numbers.

Each family is flown on two seeds (the full 30-seed sweep and every failure by cause are in
docs/RESULTS.md, "harder maps"). Asserted: reached, 0 contacts, and the least obstacle clearance
and inter-UAV separation (after the flight window's start) above pinned floors, 0.05 m below the
values the sweep measured.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm_mj import runner

FAMILIES = Path(__file__).resolve().parents[1] / "scenarios" / "families"

# (family, seed, least clearance, least separation): every case reached in the 30-seed sweep
# (docs/RESULTS.md, "harder maps"; measured 0.05 m above each floor). Seeds 0 and 1 of each family:
# seeds 0-9 of all seven (70 flights, ~5 min) do not fit the slow suite's ~90 s.
CASES = [
    ("slalom_channel", 0, 0.71, 0.96),
    ("slalom_channel", 1, 0.71, 0.79),
    ("goal_behind_column", 0, 0.94, 1.26),
    ("goal_behind_column", 1, 0.76, 0.87),
    ("low_wall", 0, 1.06, 1.16),
    ("low_wall", 1, 1.09, 1.19),
    ("funnel", 0, 0.98, 1.11),
    ("funnel", 1, 0.81, 1.19),
    ("narrow_gap", 0, 1.11, 1.26),
    ("narrow_gap", 1, 0.87, 1.33),
    ("forest_dense", 0, 1.08, 1.28),
    ("forest_dense", 1, 1.06, 1.26),
    ("forest_denser", 0, 1.48, 1.27),
    ("forest_denser", 1, 1.01, 1.15),
]


@pytest.mark.slow
@pytest.mark.parametrize("family,seed,clearance,separation", CASES)
def test_family_flies_without_contact(family, seed, clearance, separation):
    p = runner.prepare(FAMILIES / f"{family}.toml", seed=seed)
    m = runner.metrics_of(p, runner.fly(p))
    assert m["contacts"] == 0 and m["status"] == "reached", m["end_reason"]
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
