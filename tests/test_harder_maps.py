"""The harder map families of issue 16 (scenarios/families/): never a collision, with numbers.

Each family is flown on a few seeds (the full 30-seed sweep and every failure by cause are in
docs/RESULTS.md, "harder maps"). Asserted: 0 contacts, and the least obstacle clearance and
inter-UAV separation (t > 0.5 s) above pinned floors, below the values measured at delivery.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm_mj import runner

FAMILIES = Path(__file__).resolve().parents[1] / "scenarios" / "families"

# (family, seed, must reach): measured at delivery (docs/RESULTS.md)
CASES = [
    ("slalom_channel", 0, True),
    ("slalom_channel", 1, True),
    ("goal_behind_column", 0, True),
    ("goal_behind_column", 2, True),
    ("low_wall", 1, True),
    ("low_wall", 2, True),
]
CLEARANCE_FLOOR_M = 0.7  # least measured on these: 0.77 (slalom_channel seed 1)
SEPARATION_FLOOR_M = 0.8  # least measured on these: 0.85 (slalom_channel seed 1)


@pytest.mark.slow
@pytest.mark.parametrize("family,seed,reach", CASES)
def test_family_flies_without_contact(family, seed, reach):
    p = runner.prepare(FAMILIES / f"{family}.toml", seed=seed)
    m = runner.metrics_of(p, runner.fly(p))
    assert m["contacts"] == 0 and m["status"] != "collision", m["end_reason"]
    if reach:
        assert m["status"] == "reached", m["end_reason"]
    assert m["min_obstacle_clearance_m"] >= CLEARANCE_FLOOR_M, m
    assert m["min_inter_uav_distance_flight_m"] >= SEPARATION_FLOOR_M, m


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
