"""Hostile scenario files: every numeric key's range, deep nesting, sizes that would hang, misleading outcomes.

Each case must be a clean refusal: InputError naming the file and the exact key (exit 2 and one
line from the command), found on load, before anything is built or flown.
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

import scenario_edit as se
from swarm_mj.cli import main
from swarm_mj.errors import InputError
from swarm_mj.limits import MAX_ALTITUDE_M, MAX_OBSTACLES, MAX_UAVS, RANGES, range_of, ranges_markdown
from swarm_mj.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
LEAVES = list(se.numeric_leaves(se.kitchen_sink()))


def _load(tmp_path: Path, data: dict):
    return load_scenario(se.write(tmp_path / "case.toml", data))


def _refused(tmp_path: Path, data: dict) -> InputError:
    with pytest.raises(InputError) as info:
        _load(tmp_path, data)
    return info.value


def test_the_kitchen_sink_is_valid_and_every_number_in_it_has_a_range(tmp_path):
    sc = _load(tmp_path, se.kitchen_sink())
    assert sc.name == "kitchen_sink" and len(sc.obstacles) == 3 and sc.random_obstacles.count == 3
    assert len(LEAVES) == 94
    assert [k for k, _, _ in LEAVES if range_of(k) is None] == []


def _outside(key: str, value: int | float) -> list[int | float]:
    """Values just outside the key's range, on both sides, and the extremes."""
    r = range_of(key)
    if isinstance(value, int):
        vals = [int(r.hi) + 1, 10**12, -(10**12)]
        vals.append(int(r.lo) - (0 if r.lo_open else 1))
        return [v for v in vals if not r.contains(v)]
    step = max(1.0, abs(r.hi)) * 1e-9
    vals = [r.hi + step, 1e300, -1e300, 1.7e308, -1.7e308]
    vals.append(r.lo if r.lo_open else r.lo - max(1.0, abs(r.lo)) * 1e-9)
    return [v for v in vals if not r.contains(v)]


@pytest.mark.parametrize("key,path,value", LEAVES, ids=[k for k, _, _ in LEAVES])
def test_every_numeric_key_outside_its_range_is_refused_naming_it(tmp_path, key, path, value):
    for bad in _outside(key, value):
        data = se.kitchen_sink()
        se.set_at(data, path, bad)
        err = _refused(tmp_path, data)
        if key.startswith("planner."):  # the planner's own checks name the key in the message
            assert err.key in (key, None) and key in str(err), (bad, str(err))
        else:
            assert err.key == key, (bad, str(err))
        assert "case.toml" in str(err) and "\n" not in str(err)


def test_the_range_table_is_the_one_in_the_docs():
    doc = (ROOT / "docs" / "ROBUSTNESS.md").read_text()
    assert ranges_markdown() in doc
    assert len(RANGES) >= 30


@pytest.mark.parametrize("case", ["cruise", "start", "count", "region"])
def test_the_reported_extremes_exit_2_with_one_line_and_nothing_written(tmp_path, case):
    data = se.kitchen_sink()
    if case == "cruise":
        data["swarm"]["cruise_speed_mps"] = 1e300
    elif case == "start":
        data["swarm"]["start"][0] = 1e300
    elif case == "count":
        data["random_obstacles"]["count"] = 1_000_000_000_000
    else:
        data["random_obstacles"]["region"] = [[-1e308, -1e308], [1e308, 1e308]]
    path = se.write(tmp_path / "x.toml", data)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "run", str(path), "--no-video", "--out", str(out)],
                       capture_output=True, text=True, timeout=60, env=dict(os.environ, MUJOCO_GL="egl"))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarm-mj: error: ") and "out of range" in lines[0], r.stderr
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


# -- nesting ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("text", ["[" * 500 + "1" + "]" * 500, "{a = " * 331 + "1" + "}" * 331,
                                  "[" * 5000 + "]" * 5000], ids=["arrays-500", "tables-331", "arrays-5000"])
def test_deep_nesting_is_a_clean_refusal(tmp_path, text, capsys):
    path = tmp_path / "deep.toml"
    path.write_text(f'name = "deep"\nduration_s = {text}\n[swarm]\nstart = [0, 0, 2]\ngoal = [40, 0, 2]\n')
    assert main(["run", str(path), "--no-video", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "deep.toml" in err[0], err


# -- bounded sizes: fail fast with the bound in the message ----------------------------------------
def test_a_placement_that_cannot_fit_is_refused_at_once_with_the_bound(tmp_path):
    data = se.kitchen_sink()
    data["random_obstacles"].update(count=MAX_OBSTACLES - 3, region=[[10.0, -30.0], [30.0, -15.0]])  # with the 3 explicit
    t0 = time.perf_counter()
    err = _refused(tmp_path, data)
    assert time.perf_counter() - t0 < 30.0  # a hang guard (a hang took minutes), not a speed target
    assert err.key == "random_obstacles.count" and "fit at most" in str(err), str(err)


def test_a_placement_that_fits_on_paper_but_not_by_sampling_gives_up_within_its_budget(tmp_path):
    data = se.kitchen_sink()
    # 120 columns: under the packing bound for this region, far beyond what rejection sampling places
    data["random_obstacles"].update(count=120, region=[[10.0, -40.0], [30.0, -15.0]], min_gap_m=1.0)
    t0 = time.perf_counter()
    err = _refused(tmp_path, data)
    assert time.perf_counter() - t0 < 30.0  # a hang guard (a hang took minutes), not a speed target
    assert err.key == "random_obstacles.count" and "tries" in str(err), str(err)


def test_the_swarm_size_is_bounded_with_the_bound_in_the_message(tmp_path):
    data = se.kitchen_sink()
    data["swarm"]["formation"] = [[-2.0 * i, 0.0, 0.0] for i in range(10_000)]
    del data["swarm"]["parents"], data["faults"]
    t0 = time.perf_counter()
    err = _refused(tmp_path, data)
    assert time.perf_counter() - t0 < 30.0  # a hang guard (a hang took minutes), not a speed target
    assert err.key == "swarm.formation" and str(MAX_UAVS) in str(err), str(err)


def test_a_swarm_of_100_is_accepted(tmp_path):
    data = se.kitchen_sink()
    data["swarm"]["formation"] = [[-1.5 * (i // 10), 1.5 * (i % 10), 0.0] for i in range(100)]
    del data["swarm"]["parents"], data["obstacles"], data["random_obstacles"], data["randomize"]
    assert _load(tmp_path, data).swarm.n_uav == 100


def test_the_obstacle_count_is_bounded(tmp_path):
    data = se.kitchen_sink()
    data["obstacles"] = [dict(shape="sphere", center=[500.0, 500.0, 5.0], radius=0.5)] * (MAX_OBSTACLES + 1)
    err = _refused(tmp_path, data)
    assert err.key == "obstacles" and str(MAX_OBSTACLES) in str(err)


# -- misleading outcomes ---------------------------------------------------------------------------
def test_a_goal_tolerance_that_would_count_as_reached_at_once_is_refused(tmp_path):
    data = se.kitchen_sink()
    data["swarm"]["goal_tolerance_m"] = 50.0
    assert _refused(tmp_path, data).key == "swarm.goal_tolerance_m"
    data["swarm"].update(goal=[4.0, 0.0, 2.0], goal_tolerance_m=4.5)  # in range, but beyond the distance
    del data["obstacles"], data["random_obstacles"], data["randomize"]
    err = _refused(tmp_path, data)
    assert err.key == "swarm.goal_tolerance_m" and "start-goal distance" in str(err)


@pytest.mark.parametrize("where,z", [("start", 250.0), ("goal", 195.0)])
def test_a_start_or_goal_above_the_ceiling_is_refused_on_input(tmp_path, where, z):
    data = se.kitchen_sink()
    data["swarm"][where][2] = z
    err = _refused(tmp_path, data)
    assert err.key == f"swarm.{where}[2]" and f"{MAX_ALTITUDE_M:g} m ceiling" in str(err), str(err)


def test_a_formation_slot_above_the_ceiling_is_refused(tmp_path):
    data = se.kitchen_sink()
    data["swarm"]["start"][2] = 180.0
    data["swarm"]["goal"][2] = 180.0
    data["swarm"]["formation"][4] = [-2.0, -2.0, 15.0]
    err = _refused(tmp_path, data)
    assert err.key == "swarm.formation[4]" and "ceiling" in str(err), str(err)


def test_a_shipped_name_with_its_extension_is_found(tmp_path):
    assert load_scenario("open_field.toml").name == "open_field"
    assert load_scenario(Path("scenarios/open_field.toml").resolve()).name == "open_field"
    with pytest.raises(InputError, match="no such scenario file"):
        load_scenario("no_such_scenario.toml")


@pytest.mark.parametrize("length", [101, 250])
def test_a_scenario_name_too_long_for_a_folder_is_refused(tmp_path, length):
    data = se.kitchen_sink()
    data["name"] = "n" * length
    err = _refused(tmp_path, data)
    assert err.key == "name" and "at most 100" in str(err)


def test_planner_numbers_are_bounded_in_magnitude(tmp_path):
    data = se.kitchen_sink()
    data["planner"]["rho0"] = 1e300
    assert _refused(tmp_path, data).key == "planner.rho0"


def test_a_valid_file_mutated_in_memory_is_not_changed_by_loading(tmp_path):
    data = se.kitchen_sink()
    before = copy.deepcopy(data)
    _load(tmp_path, data)
    assert json.dumps(data) == json.dumps(before)


# -- every shape's sizes ---------------------------------------------------------------------------
SIZES = [("obstacles[0].radius", (("obstacles", 0, "radius"),)), ("obstacles[0].height", (("obstacles", 0, "height"),)),
         ("obstacles[1].size[0]", (("obstacles", 1, "size", 0),)), ("obstacles[1].size[1]", (("obstacles", 1, "size", 1),)),
         ("obstacles[1].size[2]", (("obstacles", 1, "size", 2),)), ("obstacles[2].radius", (("obstacles", 2, "radius"),)),
         ("random_obstacles.radius[0]", (("random_obstacles", "radius", 0),)),
         ("random_obstacles.height", (("random_obstacles", "height"),))]


@pytest.mark.parametrize("key,paths", SIZES, ids=[k for k, _ in SIZES])
@pytest.mark.parametrize("value", [0.0, -1.0, -1e300])
def test_every_shape_size_that_is_not_positive_is_exit_2_naming_it(tmp_path, capsys, key, paths, value):
    data = se.kitchen_sink()
    for p in paths:
        se.set_at(data, p, value)
    path = se.write(tmp_path / "shape.toml", data)
    assert main(["run", str(path), "--no-video", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"key '{key}'" in err[0], err
    assert not (tmp_path / "o").exists()


def test_a_seed_beyond_the_files_bound_is_refused_before_anything_is_built():
    from swarm_mj.errors import InputError
    from swarm_mj.run import runner

    with pytest.raises(InputError, match=r"--seed must be a whole number from 0 to 2\*\*63 - 1"):
        runner.prepare("open_field", seed=2**70)
    assert runner.prepare("open_field", seed=2**63 - 1, duration_s=0.1).sim is not None  # the bound itself flies


class _ListPlanner:
    """A user's planner that hovers every UAV where it started, its setpoints given as lists (or complex)."""

    def __init__(self, kind=float):
        self.kind = kind

    def reset(self, pos):
        self.p0 = pos.copy()

    def step(self, t, pos, vel):
        from swarm_mj import Setpoints

        n = len(self.p0)
        sp = Setpoints.zeros(n, overlays=False)
        return type(sp)(pos_sp=[[self.kind(c) for c in p] for p in self.p0], vel_sp=[[0, 0, 0]] * n,
                        acc_sp=[[0, 0, 0]] * n, yaw_sp=[0] * n)


@pytest.mark.parametrize("engine", ["compiled", "numpy"])
def test_setpoints_as_lists_fly_and_complex_ones_are_one_planner_error(engine):
    import numpy as np

    import swarm_mj
    from swarm_mj.errors import PlannerError

    run = swarm_mj.fly("open_field", _ListPlanner(), duration_s=1.0, engine=engine)
    drift = np.abs(run.log.pos[-1] - run.log.pos[0]).max()
    assert run.status == "timeout" and drift < 0.05, (run.status, drift)  # hovers where it started
    with pytest.raises(PlannerError, match="not real numbers"):
        swarm_mj.fly("open_field", _ListPlanner(complex), duration_s=1.0, engine=engine)
