"""Scenario files: loading, defaults, per-seed resolution, and one clear InputError per bad input."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from swarm_mj.errors import InputError
from swarm_mj.scenario import (
    DEFAULT_FORMATION,
    SCENARIO_DIR,
    UAV_RADIUS_M,
    BoxSpec,
    CylinderSpec,
    SphereSpec,
    formation_slots,
    list_scenarios,
    load_scenario,
    resolve,
)

HEAD = """
name = "t"
[swarm]
start = [0.0, 0.0, 2.0]
goal = [40.0, 0.0, 2.0]
"""

RANDOM = HEAD + """
start_jitter_m = 0.2
[random_obstacles]
count = 20
shape = "cylinder"
region = [[8.0, -10.0], [32.0, 10.0]]
radius = [0.3, 0.8]
height = 6.0
"""


def _write(tmp_path: Path, text: str, name: str = "scn.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# -------------------------------------------------------------------------------------------
# Shipped scenarios
def test_shipped_scenarios_load() -> None:
    scenarios = list_scenarios()
    names = [s.name for s in scenarios]
    assert names == sorted(names)
    assert {"open_field", "sparse_columns"} <= set(names)
    for s in scenarios:
        assert s.path is not None and s.path.stem == s.name and s.path.parent == SCENARIO_DIR
        assert s.description
    assert load_scenario("open_field") == load_scenario(SCENARIO_DIR / "open_field.toml")


def test_open_field() -> None:
    s = load_scenario("open_field")
    assert s.obstacles == () and s.random_obstacles is None
    assert s.swarm.start == (0.0, 0.0, 2.0) and s.swarm.goal == (40.0, 0.0, 2.0)
    assert s.duration_s == 40.0 and s.swarm.formation == DEFAULT_FORMATION
    assert resolve(s).field.count == 0


def test_sparse_columns_are_well_off_the_route() -> None:
    s = load_scenario("sparse_columns")
    assert 3 <= len(s.obstacles) <= 4
    layout = resolve(s)
    for o in s.obstacles:
        assert isinstance(o, CylinderSpec)
        assert 0.5 <= o.radius <= 1.0 and o.height == 6.0
        assert abs(o.center[1]) - o.radius >= 4.0  # surface >= 4 m from the line y = 0
    # every slot's straight path from start to goal keeps >= 3 m from every column surface
    t = np.linspace(0.0, 1.0, 401)[:, None, None]
    paths = layout.start_positions[None] + t * (layout.goal_slots - layout.start_positions)[None]
    assert layout.field.min_distance(paths.reshape(-1, 3)).min() >= 3.0


# -------------------------------------------------------------------------------------------
# Defaults and structure
def test_defaults(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, HEAD))
    assert (s.name, s.description, s.duration_s, s.seed) == ("t", "", 60.0, 0)
    sw = s.swarm
    assert sw.formation == ((0, 0, 0), (-1, 1, 0), (-1, -1, 0), (-2, 2, 0), (-2, -2, 0))
    assert sw.parents == (0, 1, 1, 2, 3) and sw.n_uav == 5
    assert (sw.start_jitter_m, sw.goal_tolerance_m, sw.cruise_speed_mps) == (0.0, 0.5, 6.0)
    assert sw.heading == 0.0
    assert s.obstacles == () and s.random_obstacles is None
    assert s.planner_kind == "improved" and s.planner_params == ()
    assert isinstance(sw.formation, tuple) and all(isinstance(r, tuple) for r in sw.formation)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.name = "x"  # type: ignore[misc]


def test_other_formation_defaults_to_leader_parents(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, HEAD + "formation = [[0, 0, 0], [-1.5, 0, 0], [-3, 0, 0]]\n"))
    assert s.swarm.parents == (0, 1, 1) and s.swarm.n_uav == 3


def test_obstacles_planner_and_random_defaults(tmp_path: Path) -> None:
    text = HEAD + """
[[obstacles]]
shape = "box"
center = [20.0, 8.0, 1.0]
size = [1.0, 1.0, 1.0]
[[obstacles]]
shape = "sphere"
center = [30.0, -6.0, 2.5]
radius = 0.8
[[obstacles]]
shape = "cylinder"
center = [10.0, 9.0]
radius = 1.0
height = 5.0
yaw_deg = 0.0
""".replace('yaw_deg = 0.0\n', '') + """
[random_obstacles]
count = 3
shape = "box"
region = [[8.0, -10.0], [32.0, 10.0]]
radius = [0.3, 0.8]
height = 4.0
[planner]
kind = "traditional"
K = 150.0
"""
    s = load_scenario(_write(tmp_path, text))
    assert [o.name for o in s.obstacles] == ["obstacle_00", "obstacle_01", "obstacle_02"]
    assert isinstance(s.obstacles[0], BoxSpec) and s.obstacles[0].yaw_deg == 0.0
    assert isinstance(s.obstacles[1], SphereSpec) and isinstance(s.obstacles[2], CylinderSpec)
    assert s.planner_kind == "traditional" and s.planner_params == (("K", 150.0),)
    r = s.random_obstacles
    assert r is not None and (r.min_gap_m, r.keep_clear_m) == (2.0, 3.0)
    layout = resolve(s)
    names = [o.name for o in layout.obstacles]
    assert sorted(names) == [f"obstacle_{i:02d}" for i in range(6)]
    assert layout.field.names == tuple(names)
    # obstacles[j] is column j of the field: each spec's centre is where its column says
    d = layout.field.surface_distance(np.array([_inside(o) for o in layout.obstacles]))[0]
    assert np.all(np.diag(d) < 0)
    # grouped by kind as the field's columns (cylinders, boxes, spheres), explicit before random
    assert names == ["obstacle_02", "obstacle_00", "obstacle_03", "obstacle_04", "obstacle_05", "obstacle_01"]
    randoms = [o for o in layout.obstacles if int(o.name[-2:]) >= 3]
    for o in randoms:
        assert isinstance(o, BoxSpec) and o.center[2] == 2.0 and o.size[2] == 2.0
        assert 0.3 <= o.size[0] <= 0.8 and 0.3 <= o.size[1] <= 0.8


def _inside(o) -> tuple[float, float, float]:
    if isinstance(o, CylinderSpec):
        return (o.center[0], o.center[1], o.height / 2)
    return tuple(o.center)


def test_formation_slots_rotate_with_heading() -> None:
    offs = np.array(DEFAULT_FORMATION)
    slots = formation_slots(np.array([1.0, 2.0, 3.0]), offs, math.pi / 2)
    # heading +y: formation x -> world +y, formation y (left) -> world -x
    np.testing.assert_allclose(slots[1], [1.0 - 1.0, 2.0 - 1.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(slots[3], [1.0 - 2.0, 2.0 - 2.0, 3.0], atol=1e-12)


def test_heading_from_start_to_goal(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, HEAD.replace("[40.0, 0.0, 2.0]", "[0.0, -30.0, 5.0]")))
    assert s.swarm.heading == pytest.approx(-math.pi / 2)
    layout = resolve(s)
    np.testing.assert_allclose(layout.goal_slots[1], [1.0, -29.0, 5.0], atol=1e-12)  # left of -y is +x


# -------------------------------------------------------------------------------------------
# Resolution per seed
def test_resolve_is_deterministic(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, RANDOM))
    a, b = resolve(s, 7), resolve(s, 7)
    assert a.obstacles == b.obstacles and a.seed == 7
    np.testing.assert_array_equal(a.start_positions, b.start_positions)
    np.testing.assert_array_equal(a.field.cylinders, b.field.cylinders)
    assert resolve(s).seed == s.seed == 0
    c = resolve(s, 8)
    assert c.obstacles != a.obstacles
    assert not np.array_equal(c.start_positions, a.start_positions)


def test_random_field_respects_gaps_and_clearance(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, RANDOM))
    spec = s.random_obstacles
    start_slots = formation_slots(np.array(s.swarm.start), np.array(s.swarm.formation), s.swarm.heading)
    for seed in range(5):
        layout = resolve(s, seed)
        cyl = layout.field.cylinders
        assert len(cyl) == 20
        assert np.all((cyl[:, 0] >= 8) & (cyl[:, 0] <= 32) & (cyl[:, 1] >= -10) & (cyl[:, 1] <= 10))
        assert np.all((cyl[:, 2] >= 0.3) & (cyl[:, 2] <= 0.8)) and np.all(cyl[:, 3] == 6.0)
        gap = np.hypot(*(cyl[:, None, :2] - cyl[None, :, :2]).transpose(2, 0, 1)) - cyl[:, None, 2] - cyl[None, :, 2]
        np.fill_diagonal(gap, np.inf)
        assert gap.min() >= spec.min_gap_m
        slots = np.vstack([start_slots, layout.goal_slots])
        assert layout.field.min_distance(slots).min() >= spec.keep_clear_m


def test_jitter_within_radius_and_independent_of_field(tmp_path: Path) -> None:
    s = load_scenario(_write(tmp_path, RANDOM))
    no_field = load_scenario(_write(tmp_path, HEAD + "start_jitter_m = 0.2\n", "plain.toml"))
    slots = formation_slots(np.array(s.swarm.start), np.array(s.swarm.formation), s.swarm.heading)
    moved = []
    for seed in range(30):
        p = resolve(s, seed).start_positions
        off = p - slots
        assert np.all(np.hypot(off[:, 0], off[:, 1]) <= 0.2 + 1e-12)
        np.testing.assert_array_equal(off[:, 2], 0.0)  # z unchanged
        np.testing.assert_array_equal(p, resolve(no_field, seed).start_positions)  # own stream
        moved.append(np.hypot(off[:, 0], off[:, 1]))
    moved = np.concatenate(moved)
    assert moved.max() > 0.18 and moved.mean() == pytest.approx(2 * 0.2 / 3, abs=0.02)  # uniform on disk: 2R/3


# -------------------------------------------------------------------------------------------
# Bad input: one InputError naming file, key and problem
OBST = HEAD + """
[[obstacles]]
shape = "cylinder"
center = [20.0, 8.0]
radius = 1.0
height = 6.0
"""

BAD = [
    ("unknown-top-key", HEAD.replace('name = "t"', 'name = "t"\ndurations_s = 5.0'), "durations_s",
     "did you mean 'duration_s'"),
    ("top-key-in-table", HEAD + "duration_s = 5.0\n", "swarm.duration_s", "top-level key"),
    ("unknown-swarm-key", HEAD + "cruise_speed = 3.0\n", "swarm.cruise_speed", "unknown key"),
    ("unknown-obstacle-key", OBST.replace("radius =", "radious ="), "obstacles[0].radious", "did you mean 'radius'"),
    ("bool-is-not-number", HEAD.replace('name = "t"', 'name = "t"\nduration_s = true'), "duration_s", "expected a number"),
    ("string-is-not-number", OBST.replace("radius = 1.0", 'radius = "1.0"'), "obstacles[0].radius", "expected a number"),
    ("wrong-length", HEAD.replace("[0.0, 0.0, 2.0]", "[0.0, 0.0]"), "swarm.start", "3 numbers"),
    ("non-finite", HEAD + "goal_tolerance_m = nan\n", "swarm.goal_tolerance_m", "finite"),
    ("negative-radius", OBST.replace("radius = 1.0", "radius = -1.0"), "obstacles[0].radius", "positive"),
    ("zero-height", OBST.replace("height = 6.0", "height = 0"), "obstacles[0].height", "positive"),
    ("zero-speed", HEAD + "cruise_speed_mps = 0.0\n", "swarm.cruise_speed_mps", "positive"),
    ("negative-jitter", HEAD + "start_jitter_m = -0.1\n", "swarm.start_jitter_m", "negative"),
    ("negative-duration", HEAD.replace('name = "t"', 'name = "t"\nduration_s = -1'), "duration_s", "positive"),
    ("bad-name", HEAD.replace('"t"', '"Open Field"'), "name", "not a valid name"),
    ("missing-name", HEAD.replace('name = "t"', ""), "name", "missing"),
    ("missing-swarm", 'name = "t"\n', "swarm", "missing"),
    ("missing-goal", HEAD.replace("goal = [40.0, 0.0, 2.0]", ""), "swarm.goal", "missing"),
    ("float-seed", HEAD.replace('name = "t"', 'name = "t"\nseed = 1.5'), "seed", "integer"),
    ("negative-seed", HEAD.replace('name = "t"', 'name = "t"\nseed = -1'), "seed", ">= 0"),
    ("leader-row", HEAD + "formation = [[1, 0, 0], [-1, 1, 0]]\n", "swarm.formation[0]", "[0, 0, 0]"),
    ("formation-row-length", HEAD + "formation = [[0, 0, 0], [-1, 1]]\n", "swarm.formation[1]", "3 numbers"),
    ("formation-too-close", HEAD + "formation = [[0, 0, 0], [-0.5, 0, 0]]\n", "swarm.formation[1]", "apart"),
    ("parents-length", HEAD + "parents = [0, 1, 1]\n", "swarm.parents", "expected 5"),
    ("parent-out-of-range", HEAD + "parents = [0, 1, 7, 2, 3]\n", "swarm.parents[2]", "0..5"),
    ("leader-has-parent", HEAD + "parents = [2, 1, 1, 2, 3]\n", "swarm.parents[0]", "must have parent 0"),
    ("follower-parent-zero", HEAD + "parents = [0, 1, 1, 0, 3]\n", "swarm.parents[3]", "only the leader"),
    ("parent-self", HEAD + "parents = [0, 2, 1, 2, 3]\n", "swarm.parents[1]", "its own parent"),
    ("parent-cycle", HEAD + "parents = [0, 3, 2, 2, 3]\n", "swarm.parents", "cycle"),
    ("start-underground", HEAD.replace("[0.0, 0.0, 2.0]", "[0.0, 0.0, 0.0]"), "swarm.start[2]", "> 0"),
    ("start-equals-goal", HEAD.replace("[40.0, 0.0, 2.0]", "[0.0, 0.0, 2.0]"), "swarm.goal", "not horizontally away"),
    ("slot-near-ground", HEAD.replace("[0.0, 0.0, 2.0]", "[0.0, 0.0, 0.3]"), "swarm.start", "above the ground"),
    ("bad-shape", OBST.replace('"cylinder"', '"cube"'), "obstacles[0].shape", "unknown value 'cube'"),
    ("obstacles-not-array", HEAD + "[obstacles]\nshape = \"sphere\"\n", "obstacles", "array of tables"),
    ("box-size-length", HEAD + '[[obstacles]]\nshape = "box"\ncenter = [9.0, 9.0, 1.0]\nsize = [1.0, 1.0]\n',
     "obstacles[0].size", "3 numbers"),
    ("goal-inside", OBST.replace("[20.0, 8.0]", "[40.0, 0.5]"), "swarm.goal", "inside obstacle_00"),
    ("start-inside", OBST.replace("[20.0, 8.0]", "[0.0, 0.0]"), "swarm.start", "inside obstacle_00"),
    ("slot-too-close", OBST.replace("[20.0, 8.0]", "[-2.0, 3.3]"), "swarm.formation[3]", "from the surface of obstacle_00"),
    ("jitter-into-obstacle", OBST.replace("[20.0, 8.0]", "[-2.0, 3.55]") + "", "swarm.formation[3]", "jitter"),
    ("planner-kind", HEAD + '[planner]\nkind = "improve"\n', "planner.kind", "did you mean 'improved'"),
    ("random-count-negative", RANDOM.replace("count = 20", "count = -1"), "random_obstacles.count", ">= 0"),
    ("random-count-float", RANDOM.replace("count = 20", "count = 2.0"), "random_obstacles.count", "integer"),
    ("random-shape", RANDOM.replace('shape = "cylinder"', 'shape = "sphere"'), "random_obstacles.shape", "expected one of"),
    ("random-region-order", RANDOM.replace("[[8.0, -10.0], [32.0, 10.0]]", "[[32.0, -10.0], [8.0, 10.0]]"),
     "random_obstacles.region", "not ordered"),
    ("random-radius-order", RANDOM.replace("[0.3, 0.8]", "[0.8, 0.3]"), "random_obstacles.radius", "not ordered"),
    ("random-unknown-key", RANDOM + "gap = 1.0\n", "random_obstacles.gap", "unknown key"),
    ("random-keep-clear", RANDOM + "keep_clear_m = 0.2\n", "random_obstacles.keep_clear_m", "too small"),
    ("random-cannot-fit", RANDOM.replace("count = 20", "count = 400"), "random_obstacles.count", "fit at most 103"),
    ("random-unplaceable", RANDOM.replace("count = 20", "count = 100"), "random_obstacles.count", "could place only"),
]


@pytest.mark.parametrize(("text", "key", "word"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_is_refused(tmp_path: Path, text: str, key: str, word: str) -> None:
    path = _write(tmp_path, text, "bad_case.toml")
    if "jitter" in word:  # the slot clears the obstacle by 0.55 m; with 0.2 m of jitter 0.6 m is needed
        path.write_text(text.replace("[swarm]\n", "[swarm]\nstart_jitter_m = 0.2\n"))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert "bad_case.toml" in msg
    assert f"key '{key}'" in msg, msg
    assert word in msg, msg
    assert info.value.key == key


def test_toml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = _write(tmp_path, HEAD + "cruise_speed_mps = = 3\n", "broken.toml")
    with pytest.raises(InputError, match=r"broken\.toml.*TOML syntax error.*line 6"):
        load_scenario(path)


def test_missing_file_and_unknown_name(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope\.toml.*no such scenario file"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(InputError, match=r"did you mean 'open_field'"):
        load_scenario("open_feld")


def test_bad_seed_at_resolve() -> None:
    with pytest.raises(InputError, match="seed"):
        resolve(load_scenario("open_field"), -3)


def test_random_field_unplaceable_for_another_seed_names_count(tmp_path: Path) -> None:
    # tight but placeable for most seeds would be flaky; instead check the error path per seed
    s = load_scenario(_write(tmp_path, RANDOM))
    tight = dataclasses.replace(s, random_obstacles=dataclasses.replace(s.random_obstacles, count=100))
    with pytest.raises(InputError) as info:  # under the packing bound (103), beyond what sampling places
        resolve(tight, 5)
    assert info.value.key == "random_obstacles.count" and "seed 5" in str(info.value)


def test_uav_radius_constant() -> None:
    assert UAV_RADIUS_M == 0.4


@pytest.mark.parametrize("line, fragment", [
    ("safety_filtr = false", "did you mean 'safety_filter'"),
    ("safety_filter = 1", "true or false"),
    ("uav_repulsion = \"cosine\"", "uav_repulsion must be one of"),
    ("eta = -1.0", "planner.eta must be >"),
    ("variant = \"paper\"", "--variant"),
])
def test_planner_table_checked_at_load(tmp_path, line: str, fragment: str) -> None:
    with pytest.raises(InputError, match=re.escape(fragment)):
        load_scenario(_write(tmp_path, HEAD + "[planner]\n" + line + "\n"))


def test_planner_switches_accepted(tmp_path) -> None:
    s = load_scenario(_write(tmp_path, HEAD + "[planner]\nsafety_filter = false\ntrap_detector = \"force\"\n"))
    assert dict(s.planner_params) == {"safety_filter": False, "trap_detector": "force"}


def test_a_shipped_family_is_found_by_its_place_from_any_folder(tmp_path, monkeypatch):
    """`swarm-mj run scenarios/families/funnel.toml` (the README's) works outside a checkout too."""
    from swarm_mj.scenario.load import SCENARIO_DIR, locate

    monkeypatch.chdir(tmp_path)  # no scenarios/ folder here
    for ref in ("scenarios/families/funnel.toml", "families/funnel.toml", "families/funnel", "open_field.toml"):
        assert locate(ref) == SCENARIO_DIR / (ref.removeprefix("scenarios/").removesuffix(".toml") + ".toml"), ref
    for bad in ("families/../../etc/passwd", "/families/funnel.toml", "families/nope"):
        with pytest.raises(InputError):
            locate(bad)
