"""A regression test of the kind you keep beside your maps: "no contacts on my maps".

    python -m pytest examples/test_my_maps.py

`assert_flies` flies a scenario and fails with the first contact's time and geoms (or the status
and its reason). Point MAPS at your own scenario files; the planner and controller may be yours.
"""

import pytest

from custom_planner import StraightLinePlanner  # examples/custom_planner.py (pytest puts examples/ on sys.path)
from swarm_mj.testing import assert_flies

MAPS = ["sparse_columns", "goal_near_obstacles"]  # shipped names or paths: "maps/warehouse.toml", ...


@pytest.mark.parametrize("scenario", MAPS)
def test_no_contacts_on_my_maps(scenario):
    assert_flies(scenario, planner="improved", controller="se3", seed=0, min_clearance_m=0.5)


def test_my_planner_keeps_its_distance_on_open_field():
    assert_flies("open_field", planner=StraightLinePlanner([40.0, 0.0, 0.0]), seed=0, min_separation_m=1.0)
