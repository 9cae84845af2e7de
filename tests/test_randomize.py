"""[randomize]: the shipped paper maps vary with the seed within their stated ranges (drawn layouts
only, no flights), seed 0 is the file's map, the same seed gives the same map, bad tables are refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarm_mj.errors import InputError
from swarm_mj.scenario import load_scenario, resolve

SEEDS = range(30)


def _walls(name: str, seeds=SEEDS) -> list:
    sc = load_scenario(name)
    return [resolve(sc, s) for s in seeds]


def test_target_behind_obstacle_wall_varies_and_the_goal_stays_behind_it() -> None:
    layouts = _walls("target_behind_obstacle")
    cx = np.array([lay.obstacles[0].center[0] for lay in layouts])
    cy = np.array([lay.obstacles[0].center[1] for lay in layouts])
    thick = np.array([2 * lay.obstacles[0].size[0] for lay in layouts])
    width = np.array([2 * lay.obstacles[0].size[1] for lay in layouts])
    # uniform over the stated ranges: sd = range / sqrt(12) (x 4 m -> 1.15, y 2 m -> 0.58, ...)
    assert cx.std() > 0.7 and cy.std() > 0.3 and thick.std() > 0.2 and width.std() > 0.6
    assert 28.0 <= cx.min() and cx.max() <= 32.0 and 0.5 <= thick.min() and thick.max() <= 2.0
    assert 8.0 <= width.min() and width.max() <= 12.0
    assert len({(round(a, 6), round(b, 6)) for a, b in zip(cx, width)}) == 30  # 30 different maps
    for lay in layouts:
        wall = lay.obstacles[0]
        goal = np.asarray(lay.scenario.swarm.goal)
        start = lay.start_positions[0]
        # the goal hides behind the wall: the straight start-goal line crosses it ...
        y_at_wall = start[1] + (goal[1] - start[1]) * (wall.center[0] - start[0]) / (goal[0] - start[0])
        assert abs(y_at_wall - wall.center[1]) < wall.size[1] - 2.0  # ... at least 2 m inside its ends
        # ... and every goal slot is beyond its far face, the tallest UAV path below its top
        assert lay.goal_slots[:, 0].min() > wall.center[0] + wall.size[0] + 4.0
        assert wall.center[2] - wall.size[2] == 0.0 and 2 * wall.size[2] > goal[2] + 3.0


def test_dense_gap_corridor_varies_and_always_forces_single_file() -> None:
    layouts = _walls("dense_gap")
    left = [lay.obstacles[0] for lay in layouts]
    right = [lay.obstacles[1] for lay in layouts]
    width = np.array([(a.center[1] - a.size[1]) - (b.center[1] + b.size[1]) for a, b in zip(left, right)])
    centre = np.array([((a.center[1] - a.size[1]) + (b.center[1] + b.size[1])) / 2 for a, b in zip(left, right)])
    x = np.array([a.center[0] for a in left])
    assert width.std() > 0.08 and centre.std() > 0.2 and x.std() > 0.7
    # below 2.0 m two UAVs abreast break the 1.0 m / 0.5 m safe distances; the V's row needs 3.0 m
    assert 1.8 - 1e-9 <= width.min() and width.max() <= 2.4 + 1e-9
    assert np.allclose([a.center[0] for a in left], [b.center[0] for b in right])  # one corridor


def test_seed_0_is_the_file_map_and_a_seed_always_gives_the_same_map() -> None:
    sc = load_scenario("target_behind_obstacle")
    assert resolve(sc, 0).obstacles == sc.obstacles and resolve(sc, 0).scenario.swarm.goal == sc.swarm.goal
    a, b = resolve(sc, 7), resolve(sc, 7)
    assert a.obstacles == b.obstacles and np.array_equal(a.start_positions, b.start_positions)
    assert a.obstacles != sc.obstacles
    # the drawn map is a fixed map: resolving it again draws nothing more
    assert resolve(a.scenario, 7).obstacles == a.obstacles


def test_wind_and_random_fields_follow_the_drawn_map(tmp_path: Path) -> None:
    f = tmp_path / "windy.toml"
    f.write_text("""name = "windy"
[swarm]
start = [0.0, 0.0, 2.0]
goal = [30.0, 0.0, 2.0]
[[obstacles]]
shape = "cylinder"
center = [15.0, 3.0]
radius = 0.5
height = 6.0
[randomize]
wind_mps = [[-2.0, -1.0, 0.0], [2.0, 1.0, 0.0]]
[[randomize.obstacles]]
index = 0
radius = [0.3, 1.0]
height = [4.0, 8.0]
""")
    sc = load_scenario(f)
    winds = np.array([resolve(sc, s).scenario.wind_mps for s in range(20)])
    assert winds[:, 0].std() > 0.5 and np.all(np.abs(winds[:, 1]) <= 1.0) and np.all(winds[:, 2] == 0.0)
    radii = [resolve(sc, s).obstacles[0].radius for s in range(20)]
    assert 0.3 <= min(radii) and max(radii) <= 1.0 and np.std(radii) > 0.1


@pytest.mark.parametrize("table, key, words", [
    ("[randomize]\nstart_shift = 1.0", "randomize.start_shift", "unknown key"),
    ("[[randomize.obstacles]]\nindex = 3\nshift = [[-1.0, -1.0], [1.0, 1.0]]", "randomize.obstacles[0].index",
     "no obstacles[3]"),
    ("[[randomize.obstacles]]\nindex = 0\nshift = [[1.0, -1.0], [2.0, 1.0]]", "randomize.obstacles[0].shift",
     "does not hold the file's value"),
    ("[[randomize.obstacles]]\nindex = 0\nradius = [0.9, 0.2]", "randomize.obstacles[0].radius", "not ordered"),
    ("[[randomize.obstacles]]\nindex = 0\nsize = [[1, 1, 1], [2, 2, 2]]", "randomize.obstacles[0].size",
     "is a cylinder"),
    ("[randomize]\nwind_mps = [[-15.0, -15.0, 0.0], [1.0, 0.0, 0.0]]", "randomize.wind_mps", "beyond"),
    ("[randomize]\nwind_mps = [[-30.0, 0.0, 0.0], [1.0, 0.0, 0.0]]", "randomize.wind_mps[0][0]", "out of range"),
])
def test_bad_tables_name_the_key(tmp_path: Path, table: str, key: str, words: str) -> None:
    f = tmp_path / "bad.toml"
    f.write_text('name = "bad"\n[swarm]\nstart = [0.0, 0.0, 2.0]\ngoal = [30.0, 0.0, 2.0]\n'
                 '[[obstacles]]\nshape = "cylinder"\ncenter = [15.0, 3.0]\nradius = 0.5\nheight = 6.0\n' + table + "\n")
    with pytest.raises(InputError) as e:
        load_scenario(f)
    assert e.value.key == key and words in str(e.value) and str(f) in str(e.value)


def test_a_drawn_map_that_blocks_a_slot_is_refused_for_that_seed(tmp_path: Path) -> None:
    f = tmp_path / "tight.toml"
    f.write_text('name = "tight"\n[swarm]\nstart = [0.0, 0.0, 2.0]\ngoal = [30.0, 0.0, 2.0]\n'
                 '[[obstacles]]\nshape = "cylinder"\ncenter = [6.0, 0.0]\nradius = 0.5\nheight = 6.0\n'
                 '[randomize]\nnominal_seed = 0\n'
                 '[[randomize.obstacles]]\nindex = 0\nshift = [[-6.0, 0.0], [0.0, 0.0]]\n')
    sc = load_scenario(f)  # the default seed (0) is the file's map, which is fine
    with pytest.raises(InputError) as e:
        for s in range(1, 20):
            resolve(sc, s)
    assert e.value.key == "randomize" and "narrow the ranges" in str(e.value)
