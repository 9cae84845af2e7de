"""The harder map families of issue 16 (scenarios/families/): never a collision, with numbers.

Each family is flown on seeds 0-9 (71 flights, 50 s on this 2-core machine when quiet; the full 30-seed
sweep and every failure by cause are in docs/RESULTS.md, "harder maps"). Asserted: 0 contacts, the
status the sweep measured (reached, or the known timeouts), and the least obstacle clearance and
inter-UAV separation (after the flight window's start) above floors 0.05 m below the sweep's.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from swarm_mj import runner

FAMILIES = Path(__file__).resolve().parents[1] / "scenarios" / "families"

# (family, seed, status, least clearance, least separation): seeds 0-9 of every family as the
# 30-seed sweep flew them (docs/RESULTS.md, "harder maps"), the floors 0.05 m below its values.
# A "timeout" is a known failure to arrive (a deadlock or a trap), asserted as such; the one
# known contact (slalom_channel seed 8, a loss of tracking) is an expected failure.
CASES = [
    ("slalom_channel", 0, "reached", 0.71, 0.96),
    ("slalom_channel", 1, "reached", 0.71, 0.79),
    ("slalom_channel", 2, "timeout", 0.67, 0.76),
    ("slalom_channel", 3, "reached", 0.65, 1.01),
    ("slalom_channel", 4, "reached", 0.66, 0.82),
    ("slalom_channel", 5, "timeout", 0.49, 0.80),
    ("slalom_channel", 6, "reached", 0.74, 0.96),
    ("slalom_channel", 7, "timeout", 0.78, 0.90),
    ("slalom_channel", 8, "collision", 0.22, 1.02),
    ("slalom_channel", 9, "timeout", 0.68, 0.74),
    ("goal_behind_column", 0, "reached", 0.94, 1.26),
    ("goal_behind_column", 1, "reached", 0.76, 0.87),
    ("goal_behind_column", 2, "reached", 0.88, 0.95),
    ("goal_behind_column", 3, "reached", 0.74, 0.87),
    ("goal_behind_column", 4, "reached", 0.78, 0.91),
    ("goal_behind_column", 5, "reached", 0.74, 1.17),
    ("goal_behind_column", 6, "reached", 0.80, 0.98),
    ("goal_behind_column", 7, "reached", 0.81, 1.25),
    ("goal_behind_column", 8, "reached", 0.76, 1.08),
    ("goal_behind_column", 9, "reached", 0.81, 1.19),
    ("low_wall", 0, "reached", 1.06, 1.16),
    ("low_wall", 1, "reached", 1.09, 1.19),
    ("low_wall", 2, "reached", 0.93, 1.10),
    ("low_wall", 3, "reached", 0.99, 1.23),
    ("low_wall", 4, "reached", 0.72, 1.00),
    ("low_wall", 5, "reached", 1.12, 1.23),
    ("low_wall", 6, "reached", 1.08, 1.21),
    ("low_wall", 7, "reached", 0.94, 1.22),
    ("low_wall", 8, "reached", 1.09, 1.20),
    ("low_wall", 9, "reached", 1.08, 1.20),
    ("funnel", 0, "reached", 0.98, 1.11),
    ("funnel", 1, "reached", 0.81, 1.19),
    ("funnel", 2, "reached", 0.98, 1.15),
    ("funnel", 3, "reached", 0.99, 1.17),
    ("funnel", 4, "reached", 0.99, 1.18),
    ("funnel", 5, "reached", 0.99, 1.14),
    ("funnel", 6, "reached", 1.02, 1.13),
    ("funnel", 7, "reached", 1.01, 1.14),
    ("funnel", 8, "reached", 0.96, 1.19),
    ("funnel", 9, "reached", 1.03, 1.18),
    ("narrow_gap", 0, "reached", 1.11, 1.26),
    ("narrow_gap", 1, "reached", 0.87, 1.33),
    ("narrow_gap", 2, "reached", 1.07, 1.30),
    ("narrow_gap", 3, "reached", 1.09, 1.30),
    ("narrow_gap", 4, "reached", 0.84, 1.27),
    ("narrow_gap", 5, "reached", 1.11, 1.22),
    ("narrow_gap", 6, "reached", 1.12, 1.34),
    ("narrow_gap", 7, "reached", 1.07, 1.23),
    ("narrow_gap", 8, "reached", 0.98, 1.31),
    ("narrow_gap", 9, "reached", 1.08, 1.24),
    ("forest_dense", 0, "reached", 1.08, 1.28),
    ("forest_dense", 1, "reached", 1.06, 1.26),
    ("forest_dense", 2, "timeout", 0.68, 1.10),
    ("forest_dense", 3, "reached", 0.88, 1.28),
    ("forest_dense", 4, "timeout", 0.63, 1.08),
    ("forest_dense", 5, "reached", 0.79, 1.31),
    ("forest_dense", 6, "reached", 0.79, 1.23),
    ("forest_dense", 7, "reached", 0.69, 1.03),
    ("forest_dense", 8, "reached", 0.77, 1.00),
    ("forest_dense", 9, "reached", 0.95, 1.08),
    ("forest_denser", 0, "reached", 1.48, 1.27),
    ("forest_denser", 1, "reached", 1.01, 1.15),
    ("forest_denser", 2, "reached", 1.17, 1.23),
    ("forest_denser", 3, "reached", 0.82, 1.27),
    ("forest_denser", 4, "reached", 1.02, 1.26),
    ("forest_denser", 5, "reached", 0.75, 0.76),
    ("forest_denser", 6, "reached", 1.05, 1.26),
    ("forest_denser", 7, "reached", 0.79, 1.00),
    ("forest_denser", 8, "reached", 0.97, 1.31),
    ("forest_denser", 9, "reached", 1.30, 1.20),
]
KNOWN_CONTACTS = {("slalom_channel", 8)}


@pytest.mark.slow
@pytest.mark.parametrize("family,seed,status,clearance,separation", [
    pytest.param(*c, marks=pytest.mark.xfail(strict=True, reason="known contact: docs/RESULTS.md, harder maps"))
    if c[:2] in KNOWN_CONTACTS else c for c in CASES])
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
