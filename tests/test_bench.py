"""`swarm-mj bench --quick` runs end to end and writes every section with positive numbers (no timing asserts),
and the formation helper scales to any swarm size with the promised spacing."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from swarm_mj.benchmark.formations import MIN_SPACING_M, formation, min_separation


@pytest.mark.parametrize("kind", ["v", "grid"])
@pytest.mark.parametrize("n", [1, 2, 5, 10, 20, 50, 100])
def test_formations_for_any_n_keep_the_spacing(kind, n):
    off = formation(n, kind)
    assert off.shape == (n, 3) and np.all(off[0] == 0.0)
    assert min_separation(off) >= MIN_SPACING_M - 1e-12
    assert np.all(off[1:, 0] < 0.0)  # followers behind the leader
    if kind == "v" and n == 5:
        assert np.allclose(formation(5, "v", 1.5) / 1.5, [[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]])


def test_formation_refuses_bad_input():
    with pytest.raises(ValueError, match="1.5 m"):
        formation(5, "grid", spacing=1.0)
    with pytest.raises(ValueError, match="kind"):
        formation(5, "ring")


def _positive_numbers(obj, path=""):
    """Every number in obj (bools, exit statuses, error counts and load aside) must be > 0."""
    skip = ("exit_status", "errors", "load_avg", "quick", "logging_us_per_step", "contact_checks", "duration_s",
            "b_per_ln_n", "exponent_p",  # the planner fit's slope and exponent may be <= 0
            "_us_over_",  # a difference of two timings (env step minus hovering tick): <= 0 on a quiet machine
            "per_step_us",  # each loop part's share: differences of two timings, <= 0 under load (checked finite)
            "plots_after_s")  # with plots minus without: <= 0 when the plots are drawn within the flight
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not any(s in k for s in skip):
                yield from _positive_numbers(v, f"{path}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _positive_numbers(v, f"{path}[{i}]")
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        if not obj > 0:
            yield path


@pytest.mark.slow
def test_bench_quick_writes_every_section(tmp_path):
    out = tmp_path / "bench.json"
    p = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "bench", "--quick", "--out", str(out)],
                       capture_output=True, text=True, env=os.environ | {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    assert p.returncode == 0, p.stderr[-2000:]
    r = json.loads(out.read_text())
    for key in ("loop", "planner", "kernel", "physics_options", "scaling_uavs", "scaling_obstacles", "log_memory", "render",
                "video", "campaign", "startup", "waits", "first_run", "cluster"):
        assert key in r, key
    loop = r["loop"][0]
    assert {"raw", "raw_moving", "ctrl", "ctrl_numpy", "full", "no_planner", "full_numpy"} <= set(loop["rows"])
    assert set(loop["ratio_to_raw_moving"]) == {"full", "raw_flight"}
    parts = loop["runs"]["at_rest_parts_us"]  # MuJoCo from rest and moving, per function
    assert set(parts) == {"at_rest", "moving"} and set(parts["at_rest"]) == {"mj_step", "mj_forward", "mj_implicit"}
    assert {"physics", "controller", "planner"} <= set(loop["per_step_us"])
    assert all(math.isfinite(v) for v in loop["per_step_us"].values()), loop["per_step_us"]
    assert [s["n_uav"] for s in r["scaling_uavs"]] == [5, 10]
    plan = r["planner"]
    assert [(s["n_uav"], s["n_obstacles"]) for s in plan["scaling"]] == [(5, 20), (20, 20)]
    assert plan["replay"][0]["numpy_us_per_tick"] > 0 and "20" in plan["fit"]
    assert [s["n_obstacles"] for s in r["scaling_obstacles"]] == [10, 50]
    assert r["campaign"]["flights"] == 2 and r["campaign"]["errors"] == 0
    assert r["startup"]["flight_wall_s"] is not None
    assert r["waits"]["route_search"]["random_forest (20 columns)"]["seeds"] == 1
    assert r["waits"]["run"]["flight_s"] > 0 and "skipped" in r["first_run"] and "skipped" in r["cluster"]
    for key in ("render", "video"):
        if "error" in r[key]:  # a machine without OpenGL: the rest of the bench still ran
            r.pop(key)
    if "video" in r:  # the main job's video, pipelined and serial: same frames, the split filled in
        assert r["video"]["pipelined"]["frames"] == r["video"]["serial"]["frames"] > 30
        assert r["video"]["pipelined"]["split_s"]["render"] > 0
    bad = list(_positive_numbers(r))
    assert not bad, bad
    assert all(math.isfinite(row["env_step_us_over_hover_tick"]) for row in r.get("envs", []))
    assert "raw mj_step" in p.stdout and "scaling_uavs" in p.stdout
