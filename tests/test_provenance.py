"""Every run re-flies itself: scenario.toml (the scenario as flown) and provenance.json in its folder,
the version, the folder names that say what flew and the refusal to replace another configuration."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from swarm_mj.run.resolved import dumps, resolved_tables
from swarm_mj.scenario import SCENARIO_DIR, load_scenario, resolve, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]


def swarm_mj(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "swarm_mj.cli", *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=300)


def _same_layout(a, b) -> None:
    skip = {"path", "randomize", "random_obstacles", "source", "obstacles", "seed", "duration_s", "planner_kind"}
    for f in a.scenario.__dataclass_fields__:
        if f not in skip:
            assert getattr(a.scenario, f) == getattr(b.scenario, f), f
    assert a.obstacles == b.obstacles  # names, shapes and every number, in the field's order
    np.testing.assert_array_equal(a.start_positions, b.start_positions)
    np.testing.assert_array_equal(a.goal_slots, b.goal_slots)


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
def test_the_written_scenario_resolves_to_the_same_map(name):
    """[randomize] draws, random fields and start jitter: the file written for a seed, read back and
    resolved for that seed, is the same map to the last bit (every shipped scenario, two seeds)."""
    sc = load_scenario(name)
    for seed in (0, 7):
        layout = resolve(sc, seed)
        tables = resolved_tables(layout, duration_s=12.5, planner_kind="traditional", planner_params={},
                                 parents=tuple(sc.swarm.parents))
        again = scenario_from_dict(tomllib.loads(dumps(tables)))
        assert again.randomize is None and again.random_obstacles is None
        assert again.duration_s == 12.5 and again.planner_kind == "traditional" and again.seed == seed
        _same_layout(layout, resolve(again, seed))


def test_toml_writer_reads_back():
    data = {"name": "x", "f": 0.1 + 0.2, "big": 1e300, "neg": -3, "ok": True, "s": 'a "q" \\ é\n',
            "arr": [[1.0, 2.0], [3.0, 4.5]], "t": {"k": [1, 2], "sub": {"z": 1.5}}, "aot": [{"a": 1}, {"a": 2.0}]}
    assert tomllib.loads(dumps(data)) == data


def test_version_is_pyprojects():
    import swarm_mj as pkg

    want = re.search(r'^version\s*=\s*"([^"]+)"', (ROOT / "pyproject.toml").read_text(), re.M).group(1)
    assert pkg.__version__ == want
    r = swarm_mj("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"swarm-mj {want}", r.stderr


def test_license_and_citation():
    assert "MIT License" in (ROOT / "LICENSE").read_text()
    cff = (ROOT / "CITATION.cff").read_text()
    assert "cff-version: 1.2.0" in cff and "10.3390/eng7010010" in cff
    assert re.search(r"^version: ", cff, re.M)


def test_folder_names_say_what_flew_and_a_run_never_replaces_another_configuration(tmp_path, monkeypatch, capsys):
    """Default names carry every non-default choice; a folder holding another configuration is refused
    with one line naming --out (exit 2, nothing written) unless --overwrite; re-running the same
    configuration replaces its own folder."""
    from swarm_mj import cli

    monkeypatch.chdir(tmp_path)
    fast = ["--duration", "0.5", "--no-video", "--no-plots", "--quiet"]
    assert cli.main(["run", "open_field", *fast]) == 1  # timeout
    assert cli.main(["run", "open_field", *fast, "--controller", "se3", "--variant", "paper", "--topology", "leader"]) == 1
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [
        "open_field-improved-paper-se3-leader-seed0", "open_field-improved-seed0"]
    out = tmp_path / "runs" / "open_field-improved-seed0"
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    capsys.readouterr()
    assert cli.main(["run", "open_field", *fast, "--controller", "se3", "--out", str(out)]) == 2
    r = capsys.readouterr()
    assert r.out == "" and len(r.err.strip().splitlines()) == 1 and "--out" in r.err and "--overwrite" in r.err
    assert "controller cascade (this run: se3)" in r.err, r.err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before  # nothing written
    assert cli.main(["run", "open_field", *fast, "--seed", "1", "--out", str(out)]) == 1  # the same configuration
    assert cli.main(["run", "open_field", *fast, "--controller", "se3", "--out", str(out), "--overwrite"]) == 1
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["run"]["identity"]["controller"] == "se3" and prov["run"]["identity"]["seed"] == 0
    assert prov["command"] == ["swarm-mj", "run", "open_field", *fast, "--controller", "se3", "--out", str(out),
                               "--overwrite"]


def test_another_map_under_the_same_name_is_another_configuration(tmp_path, monkeypatch, capsys):
    """Two files that both say name = "gate" share the default folder runs/gate-improved-seed0: the
    second (its column at y = -3.5 m, not +3.5 m) is refused, exit 2, nothing written; the folder's own
    scenario.toml re-flown into it is the same configuration; --overwrite replaces."""
    from swarm_mj import cli

    monkeypatch.chdir(tmp_path)
    gate = ('name = "gate"\nduration_s = 0.5\n[swarm]\nstart = [0.0, 0.0, 2.0]\ngoal = [24.0, 0.0, 2.0]\n'
            '[[obstacles]]\nshape = "cylinder"\ncenter = [12.0, {y}]\nradius = 1.0\nheight = 5.0\n')
    for name, y in (("a", "3.5"), ("b", "-3.5")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "gate.toml").write_text(gate.format(y=y))
    fast = ["--no-video", "--no-plots", "--quiet"]
    out = tmp_path / "runs" / "gate-improved-seed0"
    assert cli.main(["run", "a/gate.toml", *fast]) == 1
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    capsys.readouterr()
    assert cli.main(["run", "b/gate.toml", *fast]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "scenario_tables_sha256" in err and "--overwrite" in err, err
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    assert cli.main(["run", str(out / "scenario.toml"), "--seed", "0", *fast]) == 1  # the folder's own map
    assert "center = [12.0, 3.5]" in (out / "scenario.toml").read_text()
    assert cli.main(["run", "b/gate.toml", *fast, "--overwrite"]) == 1
    assert "center = [12.0, -3.5]" in (out / "scenario.toml").read_text()


@pytest.mark.slow
def test_a_run_folder_re_flies_the_identical_run(tmp_path):
    """dense_gap (a [randomize] map) at seed 4 with the paper variant: the folder's scenario.toml
    flown with the command in its header gives the same log.npz to the last bit."""
    first = tmp_path / "first"
    r = swarm_mj("run", "dense_gap", "--seed", "4", "--variant", "paper", "--duration", "6", "--no-video",
                 "--no-plots", "--quiet", "--out", str(first))
    assert r.returncode in (0, 1), r.stderr
    text = (first / "scenario.toml").read_text()
    refly = re.search(r"^#   (swarm-mj run .*)$", text, re.M).group(1).split()
    assert refly == ["swarm-mj", "run", "scenario.toml", "--seed", "4", "--variant", "paper"]
    prov = json.loads((first / "provenance.json").read_text())
    assert prov["command"][:3] == ["swarm-mj", "run", "dense_gap"] and prov["run"]["refly"] == refly
    assert prov["swarm_mj_version"] and prov["versions"]["mujoco"] and prov["versions"]["numba"]
    assert prov["git"] is None or re.fullmatch(r"[0-9a-f]{40}", prov["git"]["commit"])
    second = tmp_path / "second"
    assert _refly(first, second) == refly
    assert (second / "scenario.toml").read_text() == text


def _refly(first: Path, second: Path) -> list[str]:
    """Fly the command in the header of the first run folder's scenario.toml into `second`; its log must be first's to the
    last bit. Returns the command."""
    refly = re.search(r"^#   (swarm-mj run .*)$", (first / "scenario.toml").read_text(), re.M).group(1).split()
    r = swarm_mj("run", str(first / "scenario.toml"), *refly[3:], "--no-video", "--no-plots", "--quiet",
                 "--out", str(second))
    assert r.returncode in (0, 1), r.stderr
    a, b = np.load(first / "log.npz"), np.load(second / "log.npz")
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    return refly


@pytest.mark.slow
def test_options_that_are_no_scenario_key_re_fly_too(tmp_path):
    """An airframe parameter file (its name is no shipped airframe: the file's [airframe] model, its path,
    flies it), the CBF safety filter, and flying on after a contact (--keep-going: 5 contacts in 3.5 s,
    not 1) are each in the header's command, and it flies the identical run."""
    quad = tmp_path / "my_quad.toml"
    quad.write_text((ROOT / "models" / "crazyflie2.toml").read_text().replace('name = "crazyflie2"', 'name = "myquad"'))
    fast = ["--no-video", "--no-plots", "--quiet"]
    cases = [(["open_field", "--airframe", str(quad), "--duration", "1"], ["--seed", "0"]),
             (["dense_gap", "--safety", "cbf", "--duration", "3"], ["--seed", "0", "--safety", "cbf"]),
             (["dense_gap", "--planner", "traditional", "--variant", "paper", "--keep-going", "--duration", "3.5"],
              ["--seed", "0", "--variant", "paper", "--keep-going"])]
    for k, (args, tail) in enumerate(cases):
        first = tmp_path / f"first{k}"
        r = swarm_mj("run", *args, *fast, "--out", str(first))
        assert r.returncode in (0, 1), r.stderr
        assert _refly(first, tmp_path / f"again{k}")[3:] == tail
    assert json.loads((tmp_path / "again1" / "metrics.json").read_text())["safety"] == "cbf"
    assert json.loads((tmp_path / "first0" / "provenance.json").read_text())["run"]["identity"]["airframe"] == "myquad"
    m = json.loads((tmp_path / "again2" / "metrics.json").read_text())
    assert m["contacts"] == 5 and m["sim_time_s"] == pytest.approx(3.5)


@pytest.mark.slow
def test_a_baseline_re_flies_and_an_object_says_it_cannot(tmp_path):
    """ORCA (no [planner] kind: the file says improved) is named in the header's command, which flies
    the identical run; a planner object given to swarm_mj.fly, or a plug-in controller whose reference
    the run did not record, gets a header saying no command line re-flies it, not a command that flies
    the built-in planner or is refused."""
    import swarm_mj as pkg
    from examples.custom_planner import StraightLinePlanner
    from swarm_mj.run import runner
    from swarm_mj.run.outputs import refly_command

    first = tmp_path / "orca"
    r = swarm_mj("run", "open_field", "--planner", "orca", "--duration", "1", "--no-video", "--no-plots", "--quiet",
                 "--out", str(first))
    assert r.returncode in (0, 1), r.stderr
    assert _refly(first, tmp_path / "orca_again")[3:] == ["--seed", "0", "--planner", "orca"]
    assert json.loads((tmp_path / "orca_again" / "metrics.json").read_text())["planner"] == "orca"
    run = pkg.fly("open_field", planner=StraightLinePlanner([40.0, 0.0, 0.0]), duration_s=0.5)
    out = run.write(tmp_path / "object", video=False, plots=False)
    assert "# No command line re-flies this run: the planner straight_line was a Python object" in (
        out / "scenario.toml").read_text()
    prov = json.loads((out / "provenance.json").read_text())["run"]
    assert prov["refly"] is None and "straight_line" in prov["not_reflown"]
    ref = "examples.custom_controller:SmallAnglePD"
    prep = runner.prepare("open_field", controller=ref, duration_s=0.5)
    prep.controller_ref = None  # not recorded (a Python object)
    assert refly_command(prep) is None
    prep.controller_ref = ref  # recorded, as runner.prepare does with a name
    assert refly_command(prep)[3:] == ["--seed", "0", "--controller", ref]


def test_a_sweep_folder_keeps_its_scenarios_and_provenance(tmp_path):
    """write_sweep_recipe (what `swarm-mj sweep` calls): each scenario as read, [randomize] kept, loads
    back to the same scenario; provenance.json names the command."""
    from swarm_mj.run.provenance import write_sweep_recipe

    write_sweep_recipe(tmp_path, ["dense_gap", str(SCENARIO_DIR / "open_field.toml")], ["swarm-mj", "sweep", "x"],
                       {"seeds": [0, 1]})
    for name in ("dense_gap", "open_field"):
        again = load_scenario(tmp_path / "scenarios" / f"{name}.toml")
        assert again == dataclasses.replace(load_scenario(name), path=again.path)
    prov = json.loads((tmp_path / "provenance.json").read_text())
    assert prov["command"] == ["swarm-mj", "sweep", "x"] and prov["run"] == {"seeds": [0, 1]}


def test_names_follow_every_choice_and_point_dynamics_fly_no_controller():
    from types import SimpleNamespace as NS

    from swarm_mj.run.choices import default_out_dir, label

    def prep(**kw):
        base = dict(planner_config=NS(variant="engineered", kind="improved"), sim=NS(controller_name="cascade"),
                    parents=(0, 1, 1, 2, 3), scenario=NS(name="x", swarm=NS(parents=(0, 1, 1, 2, 3))),
                    dynamics="rigid", airframe=NS(name="x2"), planner_name="improved", seed=3)
        return NS(**(base | kw))

    assert default_out_dir(prep()) == Path("runs/x-improved-seed3")
    point = prep(planner_config=NS(variant="paper", kind="improved"), sim=NS(controller_name="none"), dynamics="point")
    assert default_out_dir(point) == Path("runs/x-improved-paper-point-seed3")
    assert label(point) == "x | improved paper | point"
    odd = prep(parents=(0, 1, 2, 3, 4), airframe=NS(name="crazyflie2"), sim=NS(controller_name="se3"))
    assert default_out_dir(odd) == Path("runs/x-improved-se3-topology_0_1_2_3_4-crazyflie2-seed3")
    assert label(odd) == "x | improved engineered | se3 | topology 0.1.2.3.4 | crazyflie2"
