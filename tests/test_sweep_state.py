"""A sweep folder's state as a contract (swarm_mj/campaign/sweep_state.py): a resume flies each run once, never
mixes two scenario files or two code versions, and damaged state or an impossible --out is one line.

The flights are open_field cut to 0.5 s (a clean 'timeout' each), flown in this process (the pool is
replaced by a loop: the resume logic is run_sweep's, whichever engine flies), so the resume test runs
in the fast suite: a resume that re-flew every run survived it before.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from pathlib import Path

import pytest

from swarm_mj.campaign import executors
from swarm_mj.cli import main
from swarm_mj.errors import InputError
from swarm_mj.scenario import SCENARIO_DIR
from swarm_mj.campaign.sweep import load_records, plan, run_item, run_sweep
from swarm_mj.campaign.sweep_state import MAX_SEEDS, RecordFile

DURATION = 0.5
SEEDS = [0, 1, 2]


@pytest.fixture(autouse=True)
def in_process(monkeypatch):
    flown = []

    def serial(items, jobs, emit):
        for it in items:
            flown.append(it.key)
            emit(run_item(it))

    monkeypatch.setattr(executors, "run_local", serial)
    return flown


def _sweep(tmp_path: Path, name: str = "field.toml") -> Path:
    path = tmp_path / name
    shutil.copy(SCENARIO_DIR / "open_field.toml", path)
    return path


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_a_resume_flies_each_run_once_and_a_changed_file_is_refused_or_reflown(tmp_path, capsys, in_process):
    scenario, out = _sweep(tmp_path), tmp_path / "sweep"
    items = plan([str(scenario)], SEEDS, ["improved"], [None], DURATION)
    c = run_sweep(items, out, jobs=1, progress=False)
    assert (c["ran"], c["skipped"]) == (3, 0)
    c = run_sweep(items, out, jobs=1, progress=False)  # the resume: nothing to fly
    assert (c["ran"], c["skipped"]) == (0, 3) and len(in_process) == 3
    lines = (out / "runs.jsonl").read_text().splitlines()
    recs = [json.loads(x) for x in lines]
    assert len(lines) == 3 and sorted(r["seed"] for r in recs) == SEEDS
    assert {r["scenario_sha256"] for r in recs} == {items[0].scenario_sha256} and len(items[0].scenario_sha256) == 64
    assert all(r["code_version"] == items[0].code_version and r["status"] == "timeout" for r in recs)

    # the file changes (a wall added): the same command refuses in one line and writes nothing
    with scenario.open("a") as f:
        f.write('\n[[obstacles]]\nshape = "box"\ncenter = [30.0, 0.0, 3.0]\nsize = [0.5, 5.0, 3.0]\n')
    before = (out / "runs.jsonl").read_bytes(), (out / "summary.md").read_bytes()
    argv = ["sweep", str(scenario), "--seeds", "0-2", "--planners", "improved", "--duration", str(DURATION),
            "--jobs", "1", "--out", str(out), "--quiet"]
    capsys.readouterr()  # what the flights said (a first run's compile notice): not this command's
    assert main(argv) == 2
    line = _one_line(capsys)
    assert "3 run(s)" in line and "another file" in line and "--refly-stale" in line, line
    assert ((out / "runs.jsonl").read_bytes(), (out / "summary.md").read_bytes()) == before
    # asked to, it flies the stale runs again, and the summary holds the new map's runs only
    assert main(argv + ["--refly-stale"]) == 0  # three timeouts (not errors)
    assert len(in_process) == 6
    new = load_records(out / "runs.jsonl")
    assert len(new) == 3 and {r["scenario_sha256"] for r in new} != {items[0].scenario_sha256}
    assert "| runs (errors) | 3 (0) |" in (out / "summary.md").read_text()


def test_a_resume_by_another_code_version_is_refused(tmp_path):
    scenario, out = _sweep(tmp_path), tmp_path / "sweep"
    items = plan([str(scenario)], [0], ["traditional"], [None], DURATION)
    out.mkdir()
    rec = {"key": items[0].key, "scenario": "open_field", "planner": "traditional", "variant": "engineered",
           "seed": 0, "status": "timeout", "scenario_sha256": items[0].scenario_sha256, "code_version": "0.0.1"}
    (out / "runs.jsonl").write_text(json.dumps(rec) + "\n")
    with pytest.raises(InputError, match=r"another code version \(0.0.1, now "):
        run_sweep(items, out, jobs=1, progress=False)
    with pytest.raises(InputError, match="another file"):  # a record of an earlier version: no hash
        (out / "runs.jsonl").write_text(json.dumps({k: v for k, v in rec.items() if k != "scenario_sha256"}) + "\n")
        run_sweep(items, out, jobs=1, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["runs.jsonl"]
    fresh = [dataclasses.replace(it, code_version="0.0.1") for it in items]
    (out / "runs.jsonl").write_text(json.dumps(rec) + "\n")
    assert run_sweep(fresh, out, jobs=1, progress=False)["skipped"] == 1  # the same version resumes


@pytest.mark.parametrize("name,content,what", [
    ("sweep.json", "{not json", "sweep.json: is damaged"),
    ("sweep.json", "[1, 2]", "not a JSON object"),
    ("runs.jsonl", '{"key": "x"}\n', "line 1: the record has no str 'scenario'"),
    ("runs.jsonl", '{"key": "a|b|c|0", "scenario": "a", "planner": "b", "variant": "c", "seed": 0, '
                   '"status": "timeout"}\n\x00\x01garbage\n{"key": "y"}', "line 2: not a JSON record"),
    ("runs.jsonl", "[]\n", "line 1: not a JSON object"),
])
def test_damaged_state_files_are_one_line_and_exit_2(tmp_path, capsys, name, content, what):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / name).write_text(content)
    t0 = time.perf_counter()
    assert main(["sweep", "open_field", "--seeds", "0", "--duration", "0.5", "--out", str(out), "--quiet"]) == 2
    line = _one_line(capsys)
    assert what in line and str(out) in line, line
    assert time.perf_counter() - t0 < 20.0
    assert sorted(p.name for p in out.iterdir()) == [name]


GOOD = {"key": "a|b|c|0", "scenario": "a", "planner": "b", "variant": "c", "seed": 0, "status": "timeout"}


@pytest.mark.parametrize("field,value,what", [
    ("contacts", [1, 2], "'contacts' is list"),  # each was a TypeError traceback from the summary
    ("time_to_goal_s", "soon", "'time_to_goal_s' is str"),
    ("min_inter_uav_distance_flight_m", True, "'min_inter_uav_distance_flight_m' is bool"),
    ("path_length_m", {"a": 1}, "'path_length_m' is dict"),  # a KeyError traceback
    ("path_length_m", [], "'path_length_m' is list"),
    ("controller", ["cascade"], "'controller' is list"),  # unhashable in the summary's grouping
])
def test_a_record_field_of_the_wrong_type_is_damage_naming_it(tmp_path, capsys, field, value, what):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "runs.jsonl").write_text(json.dumps(GOOD) + "\n" + json.dumps(GOOD | {"key": "a|b|c|1", field: value}) + "\n")
    assert main(["sweep", "open_field", "--seeds", "0", "--duration", "0.5", "--out", str(out), "--quiet"]) == 2
    line = _one_line(capsys)
    assert "runs.jsonl: line 2:" in line and what in line, line
    assert sorted(p.name for p in out.iterdir()) == ["runs.jsonl"]
    good = GOOD | {"contacts": 0, "time_to_goal_s": None, "path_length_m": [1.0, 2], "controller": None}
    (out / "runs.jsonl").write_text(json.dumps(good) + "\n")
    assert [r["key"] for r in load_records(out / "runs.jsonl")] == ["a|b|c|0"]  # numbers and nulls are records


def test_a_sweep_json_whose_duration_is_not_a_number_is_damage(tmp_path, capsys):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "sweep.json").write_text('{"duration_s": "abc"}')  # was "flown with --duration abc"
    assert main(["sweep", "open_field", "--seeds", "0", "--duration", "0.5", "--out", str(out), "--quiet"]) == 2
    line = _one_line(capsys)
    assert "sweep.json: is damaged ('duration_s' is str" in line, line


def test_a_torn_last_line_is_a_run_not_finished_and_is_cut_before_appending(tmp_path):
    path = tmp_path / "runs.jsonl"
    good = {"key": "k|p|v|0", "scenario": "k", "planner": "p", "variant": "v", "seed": 0, "status": "reached"}
    path.write_text(json.dumps(good) + "\n" + '{"key": "k|p|v|1", "scen')
    assert [r["key"] for r in load_records(path)] == ["k|p|v|0"]
    f = RecordFile(path)
    f.append(good | {"key": "k|p|v|1", "seed": 1})
    f.close()
    assert [r["key"] for r in load_records(path)] == ["k|p|v|0", "k|p|v|1"]
    assert len(path.read_text().splitlines()) == 2


@pytest.mark.parametrize("out", ["file", "/proc/swarm-mj-sweep", "loop"])
def test_an_impossible_out_is_one_line_and_exit_2(tmp_path, capsys, out):
    if out == "file":
        out = tmp_path / "a-file"
        out.write_text("x")
    elif out == "loop":  # a symlink to itself: the probe passes, the folder cannot be made (was a traceback)
        out = tmp_path / "loop"
        out.symlink_to(out)
    assert main(["sweep", "open_field", "--seeds", "0", "--out", str(out), "--quiet"]) == 2
    assert "--out" in _one_line(capsys)


def test_an_empty_out_is_refused_not_the_current_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # `--out ""` was the current folder: the sweep wrote runs.jsonl there, exit 0
    with pytest.raises(SystemExit) as info:
        main(["sweep", "open_field", "--seeds", "0", "--duration", "0.5", "--out", "", "--quiet"])
    assert info.value.code == 2 and "--out is empty" in _one_line(capsys)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("seeds", ["0-100000000", f"0-{MAX_SEEDS}", "0-99999999999999999999", "5-", "-3"])
def test_huge_or_malformed_seed_ranges_are_refused_at_once(tmp_path, capsys, seeds):
    t0 = time.perf_counter()
    with pytest.raises(SystemExit) as info:
        main(["sweep", "open_field", "--seeds", seeds, "--out", str(tmp_path / "s")])
    assert info.value.code == 2 and time.perf_counter() - t0 < 2.0
    assert "--seeds" in _one_line(capsys) and not (tmp_path / "s").exists()


@pytest.mark.slow  # a Dask LocalCluster of two workers, in a subprocess
def test_ctrl_c_under_dask_is_exit_130_and_one_line(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    pytest.importorskip("distributed")
    from swarm_mj.campaign.sweep import HOLD_ENV

    out = tmp_path / "sweep"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]), **{HOLD_ENV: "1"})
    proc = subprocess.Popen([sys.executable, "-m", "swarm_mj.cli", "sweep", "open_field", "--seeds", "0-3",
                             "--planners", "improved", "--duration", "0.5", "--jobs", "2", "--scheduler", "local",
                             "--out", str(out), "--quiet"], env=env, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    runs = out / "runs.jsonl"
    deadline = time.monotonic() + 240
    while not (runs.exists() and runs.read_text().strip()) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole process group
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == [f"swarm-mj: interrupted; finished runs are in {runs} (rerun to resume)"], err
    assert len(load_records(runs)) >= 1
