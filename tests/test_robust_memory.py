"""Inputs inside their ranges that would exhaust memory, and maps whose per-seed draw misleads.

Every buffer a `[planner]` value or the duration sizes is checked against the memory budget when the
scenario loads (swarm_mj/limits.py `check_memory`, controllers/planning/budget.py); the route grid
covers a corridor round the start-goal line, grown only while no route is found. The cases that
would allocate run in a subprocess under an address-space limit, so a missing check fails the test
instead of taking the machine's memory.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import scenario_edit as se
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.route import RouteParams, corridors, grid_cells, plan_route
from swarm_mj.cli import main
from swarm_mj.errors import InputError
from swarm_mj.scenario import load_scenario, resolve

ROOT = Path(__file__).resolve().parents[1]
AS_LIMIT = 3 * 2**30  # bytes of address space a subprocess may take (the machine has 24 GiB, shared)


def _case(tmp_path: Path, planner: dict | None = None, **top) -> Path:
    data = se.kitchen_sink()
    data.pop("randomize", None)
    if planner is not None:
        data["planner"] = {"kind": "improved"} | planner
    data.update(top)
    return se.write(tmp_path / "case.toml", data)


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (AS_LIMIT, AS_LIMIT))


def _cli_limited(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swarm_mj.cli", *args], capture_output=True, text=True,
                          timeout=120, preexec_fn=_limited, cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)) | (env or {}))


@pytest.mark.parametrize("key,value,size", [("route_cell", 0.001, "TB"), ("trap_window_s", 1e6, "GB"),
                                            ("vt_step", 1e-5, "GB")])
def test_a_planner_value_that_would_exhaust_memory_is_refused_on_load_naming_it(tmp_path, key, value, size):
    with pytest.raises(InputError) as info:
        load_scenario(_case(tmp_path, {key: value}))
    e = info.value
    assert e.key == f"planner.{key}" and "memory budget of 1 GB" in e.problem and size in e.problem, str(e)
    assert "SWARM_MJ_MEMORY_MB" in e.problem and (">=" in e.problem or "<=" in e.problem), str(e)


def test_a_probe_span_too_wide_names_vt_max_offset_too(tmp_path):
    # vt_max_offset = 1e6 with the default vt_step was refused naming only vt_step = 0.5, the value
    # the user had not touched
    with pytest.raises(InputError) as info:
        load_scenario(_case(tmp_path, {"vt_max_offset": 1e6}))
    e = info.value
    assert e.key == "planner.vt_step" and "(with vt_max_offset = 1e+06)" in e.problem, str(e)
    assert "vt_max_offset <= 2.1" in e.problem and "vt_step >= 23" in e.problem, str(e)


def test_a_log_too_large_for_the_budget_names_the_duration(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARM_MJ_MEMORY_MB", "1")
    with pytest.raises(InputError) as info:  # 20 s of 5 UAVs: 3.5 MB (the traditional planner has no grid)
        load_scenario(_case(tmp_path, {"kind": "traditional"}))
    assert info.value.key == "duration_s" and "run log" in info.value.problem, str(info.value)
    monkeypatch.setenv("SWARM_MJ_MEMORY_MB", "lots")
    with pytest.raises(InputError, match="SWARM_MJ_MEMORY_MB='lots' is not a memory budget"):
        load_scenario(_case(tmp_path))


def test_the_budget_is_overridable(tmp_path, monkeypatch):
    path = _case(tmp_path, {"trap_window_s": 1e6})  # 1.5 GB of trap window for 5 UAVs
    with pytest.raises(InputError):
        load_scenario(path)
    monkeypatch.setenv("SWARM_MJ_MEMORY_MB", "4096")
    assert load_scenario(path).name == "kitchen_sink"


def test_the_command_refuses_a_1mm_route_grid_in_one_line_under_a_memory_limit(tmp_path):
    out = tmp_path / "out"
    r = _cli_limited("run", str(_case(tmp_path, {"route_cell": 0.001})), "--no-video", "--out", str(out))
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
    assert "planner.route_cell" in lines[0] and "route_cell >=" in lines[0], lines
    assert not out.exists()


def _field(cyl=(), box=()) -> ObstacleField:
    c, b = np.array(cyl, float).reshape(-1, 4), np.array(box, float).reshape(-1, 7)
    return ObstacleField(c, b, np.zeros((0, 4)), tuple(f"o{i}" for i in range(len(c) + len(b))))


START, GOAL = np.array([0.0, 0.0, 2.0]), np.array([40.0, 0.0, 2.0])


def test_far_obstacles_do_not_widen_the_route_grid():
    # one column by the route, two 1.4 km apart (the old grid spanned them all: 10.9 GB at 0.25 m)
    field = _field(cyl=[(20.0, 1.5, 0.5, 5.0), (-995.0, -995.0, 0.5, 5.0), (995.0, 995.0, 0.5, 5.0)])
    lo, hi = next(corridors(field, START, GOAL, RouteParams()))
    assert grid_cells(lo, hi, 0.25) < 60_000  # 80 m x 40 m of 0.25 m cells
    t0 = time.perf_counter()
    route = plan_route(field, START, GOAL, RouteParams(), compiled=False)
    assert route.found and route.clearance >= 0.9 and time.perf_counter() - t0 < 10.0



def test_a_long_map_with_its_obstacles_in_a_band_is_not_refused_and_its_row_is_the_first_grid(monkeypatch):
    """The budget's route row is the route's first grid, clipped to the obstacles as the route clips it:
    5 UAVs 270 m through 200 columns in a 25 m band (the bench's scaling case) once asked for a 540 m x
    270 m corridor, 2.3 million cells, 1.39 GB, and was refused; the route's first grid there is 282 m x
    37 m, 169,350 cells, and the row 170,483."""
    from swarm_mj.benchmark.bench_cases import scaled_scenario
    from swarm_mj.controllers.planning.budget import BYTES_PER_CELL, MEMORY_BUDGET_ENV, corridor_cells
    from swarm_mj.limits import footprint_box
    from swarm_mj.run.runner import prepare

    monkeypatch.delenv(MEMORY_BUDGET_ENV, raising=False)  # the default budget, 1 GB
    sc = scaled_scenario(5, 200, 2.0)
    box = footprint_box(sc)
    assert corridor_cells(sc.swarm.start, sc.swarm.goal, 0.25) * BYTES_PER_CELL > 2**30  # unclipped: over the budget
    prepare(sc)  # not refused
    prepare(scaled_scenario(5, 500, 2.0))  # nor the bench's largest field (625 m long)
    obstacles = resolve(sc, 0).field  # the map of seed 0
    assert obstacles.count == 200
    lo, hi = next(corridors(obstacles, np.array(sc.swarm.start), np.array(sc.swarm.goal), RouteParams()))
    bound = corridor_cells(sc.swarm.start, sc.swarm.goal, 0.25, footprints=box)
    assert grid_cells(lo, hi, 0.25) <= bound <= 1.1 * grid_cells(lo, hi, 0.25) + 4, (grid_cells(lo, hi, 0.25), bound)
    assert bound * BYTES_PER_CELL < 2**27  # 104 MB, not 1.39 GB

def test_a_corridor_is_widened_until_the_route_is_found_and_no_further():
    # a 60 m wall whose gap is 25 m off the line: outside the first corridor (half-width 20 m)
    field = _field(box=[(20.0, -5.0, 3.0, 0.5, 28.0, 3.0, 0.0), (20.0, 35.0, 3.0, 0.5, 8.0, 3.0, 0.0)])
    route = plan_route(field, START, GOAL, RouteParams(), compiled=False)
    assert route.found and route.waypoints[:, 1].max() > 23.0, route.waypoints
    # a wall 1 km long: never found within the budget's grid, given up without the 8.6 GB grid
    wall = _field(box=[(20.0, 0.0, 3.0, 0.5, 500.0, 3.0, 0.0)])
    sizes = [grid_cells(lo, hi, 0.25) for lo, hi in corridors(wall, START, GOAL, RouteParams(), 2_000_000)]
    assert sizes == sorted(sizes) and max(sizes) <= 2_000_000 and len(sizes) >= 3, sizes
    assert not plan_route(wall, START, GOAL, RouteParams(), compiled=False, max_cells=200_000).found


def test_the_shipped_routes_are_the_whole_field_routes(monkeypatch):
    """The corridor changes no shipped map's route: each equals the search over every obstacle's box."""
    from swarm_mj.controllers.planning import route

    for name in ("u_trap", "long_wall", "target_behind_obstacle", "dense_gap"):
        layout = resolve(load_scenario(name))
        start, goal = np.asarray(layout.scenario.swarm.start), np.asarray(layout.scenario.swarm.goal)
        ours = plan_route(layout.field, start, goal, RouteParams(), compiled=False)
        with monkeypatch.context() as m:  # a first corridor wider than the field: the old whole-field grid
            m.setattr(route, "corridor_margin", lambda *a: 1e4)
            whole = plan_route(layout.field, start, goal, RouteParams(), compiled=False)
        assert ours.found == whole.found and np.allclose(ours.waypoints, whole.waypoints), name


# -- per-seed maps: the rules of a file -----------------------------------------------------------
def test_a_goal_drawn_within_the_tolerance_of_the_start_is_refused_for_that_seed(tmp_path):
    path = se.write(tmp_path / "shift.toml", {
        "name": "shift", "duration_s": 5.0,
        "swarm": {"start": [0.0, 0.0, 2.0], "goal": [1.0, 0.0, 2.0], "formation": [[0.0, 0.0, 0.0]]},
        "randomize": {"goal_shift_m": 3.0}})
    sc = load_scenario(path)
    refused = []
    for seed in range(60):
        try:
            resolve(sc, seed)
        except InputError as e:
            refused.append(seed)
            assert e.key == "randomize" and f"seed {seed}" in e.problem and "goal_tolerance" not in e.problem
            assert "not below the start-goal distance" in e.problem, str(e)
    assert refused == [26, 49]  # the seeds whose goal lands within 0.5 m of the start
    assert main(["run", str(path), "--seed", "26", "--no-video", "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


def test_z_min_above_the_ceiling_is_refused(tmp_path):
    with pytest.raises(InputError) as info:
        load_scenario(_case(tmp_path, {"z_min": 195.0}))
    assert info.value.key == "planner.z_min" and "<= 190 m" in info.value.problem


@pytest.mark.parametrize("value", [195.0, 1e6])
def test_a_route_ceiling_above_the_simulators_ceiling_is_refused(tmp_path, value):
    # route_ceiling = 1e6 (inside the old |x| <= 1e6 bound) made the climbing route test 4 million
    # altitudes: long_wall searched > 120 s before flying; 500 m would route over obstacles into the ceiling
    with pytest.raises(InputError) as info:
        load_scenario(_case(tmp_path, {"route_ceiling": value}))
    assert info.value.key == "planner.route_ceiling" and "<= 190 m" in info.value.problem
    load_scenario(_case(tmp_path, {"route_ceiling": 190.0}))  # the top of the range is accepted


def test_explicit_and_random_obstacles_together_are_bounded(tmp_path):
    data = se.kitchen_sink()
    data["obstacles"] = data["obstacles"] * 400  # 1200 explicit
    with pytest.raises(InputError) as info:
        load_scenario(se.write(tmp_path / "many.toml", data))
    assert info.value.key == "obstacles" and "at most 1000" in info.value.problem
    data = se.kitchen_sink()
    data["random_obstacles"]["count"] = 999  # + 3 explicit
    with pytest.raises(InputError) as info:
        load_scenario(se.write(tmp_path / "many.toml", data))
    assert info.value.key == "random_obstacles.count" and "1002" in info.value.problem, str(info.value)


def test_the_budget_mirrors_the_planner_constants_it_sizes_with():
    from swarm_mj.controllers.planning import budget, route, state, virtual_targets

    assert budget.SLOW_EVERY == state.SLOW_EVERY and budget.ROUTE_PAD_M == RouteParams().pad
    assert budget.VT_SETBACKS == len(virtual_targets.SETBACKS)
    assert budget.VT_PATH_SAMPLES == virtual_targets.PATH_SAMPLES
    assert route.BYTES_PER_CELL == budget.BYTES_PER_CELL
