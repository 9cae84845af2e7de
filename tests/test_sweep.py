"""`swarm-mj sweep`: resumable after Ctrl-C or a hard kill, each run recorded exactly once, the
summary a pure function of runs.jsonl, the same records on a local pool and on Dask, and a Dask
worker killed mid-sweep costs nothing.

The small sweep: target_behind_obstacle, seeds 0-1, traditional and improved, 25 s of flight each
(about 1-2 s of wall time per run), 2 workers.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from swarm_mj.campaign import summary  # noqa: E402
from swarm_mj.campaign.sweep import HOLD_ENV, WorkItem, load_records, plan, run_item, run_sweep  # noqa: E402

SCENARIO = "target_behind_obstacle"
SEEDS = "0-1"
DURATION = 25.0
KEYS = {f"{SCENARIO}|{p}|engineered|{s}" for p in ("traditional", "improved") for s in (0, 1)}
VOLATILE = {"wall_time_s", "realtime_factor", "cpu_time_s"}  # the only fields that may differ between two flights


def _cmd(out: Path) -> list[str]:
    return [sys.executable, "-m", "swarm_mj.cli", "sweep", SCENARIO, "--seeds", SEEDS, "--planners",
            "traditional,improved", "--jobs", "2", "--duration", str(DURATION), "--out", str(out), "--quiet"]


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _interrupt_after_first_record(out: Path, sig: int, before: int = 0) -> tuple[int, list[int]]:
    """Start the sweep, send `sig` to it after its first new record (`before` were there); (exit code, its workers).

    The sweep holds after its first new record (the test hook HOLD_ENV), so the signal always lands
    part-way, however loaded the machine."""
    env = os.environ | {HOLD_ENV: "1"}
    proc = subprocess.Popen(_cmd(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    runs = out / "runs.jsonl"
    deadline = time.monotonic() + 120
    while len(_lines(runs)) <= before and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    workers = _children(proc.pid)
    proc.send_signal(sig)
    proc.communicate(timeout=60)
    return proc.returncode, workers


def _records_by_key(out: Path) -> dict[str, dict]:
    recs = load_records(out / "runs.jsonl")
    return {r["key"]: r for r in recs}


def _assert_complete_once(out: Path) -> None:
    import json

    keys = []
    for line in _lines(out / "runs.jsonl"):
        try:
            keys.append(json.loads(line)["key"])
        except json.JSONDecodeError:
            pass  # a torn line from the hard kill is not a record
    assert sorted(keys) == sorted(KEYS), keys  # each run exactly once
    recs = load_records(out / "runs.jsonl")
    assert all(r["status"] != "error" for r in recs), [r.get("error") for r in recs]
    # the summary is a pure function of runs.jsonl
    assert (out / "summary.csv").read_text() == summary.to_csv(summary.summarise(recs))
    assert (out / "summary.md").read_text() == summary.to_markdown(summary.summarise(recs))


def _same_records(a: dict[str, dict], b: dict[str, dict]) -> None:
    assert set(a) == set(b) == KEYS
    for k in KEYS:
        ra = {f: v for f, v in a[k].items() if f not in VOLATILE}
        rb = {f: v for f, v in b[k].items() if f not in VOLATILE}
        assert ra == rb, k


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[str, dict]:
    """The small sweep, run to the end in one go on the local pool."""
    out = tmp_path_factory.mktemp("reference")
    items = plan([SCENARIO], [0, 1], ["traditional", "improved"], [None], DURATION)
    c = run_sweep(items, out, jobs=2, progress=False)
    assert c["ran"] == 4 and c["errors"] == 0
    _assert_complete_once(out)
    recs = _records_by_key(out)
    # the sweep measured something: improved reaches, traditional stalls (25 s are enough here)
    assert all(recs[f"{SCENARIO}|improved|engineered|{s}"]["status"] == "reached" for s in (0, 1))
    assert all(recs[f"{SCENARIO}|traditional|engineered|{s}"]["status"] == "timeout" for s in (0, 1))
    return recs


def _stop_part_way(out: Path, sig: int, expect_records: int) -> None:
    rc, workers = _interrupt_after_first_record(out, sig, before=expect_records - 1)
    assert rc == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    lines = [line for line in _lines(out / "runs.jsonl") if line.strip()]
    assert len(lines) == expect_records, "the sweep holds after its first new record until the signal"
    assert workers, "the sweep ran worker processes"
    deadline = time.monotonic() + 10  # no orphan keeps a core busy: workers end with their parent
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers)


@pytest.mark.slow
def test_ctrl_c_then_kill_9_part_way_then_resumed(tmp_path: Path, reference: dict) -> None:
    """Ctrl-C after the first record, a rerun killed with SIGKILL after its first, a rerun to the end."""
    _stop_part_way(tmp_path, signal.SIGINT, expect_records=1)
    _stop_part_way(tmp_path, signal.SIGKILL, expect_records=2)  # the rerun skipped the first run
    res = subprocess.run(_cmd(tmp_path), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    _assert_complete_once(tmp_path)
    _same_records(_records_by_key(tmp_path), reference)
    # a further rerun flies nothing
    again = subprocess.run(_cmd(tmp_path)[:-1], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "0 runs flown, 4 already done" in again.stdout


@pytest.mark.slow
def test_dask_local_cluster_gives_identical_records(tmp_path: Path, reference: dict) -> None:
    pytest.importorskip("distributed")
    items = plan([SCENARIO], [0, 1], ["traditional", "improved"], [None], DURATION)
    c = run_sweep(items, tmp_path, jobs=2, scheduler="local", progress=False)
    assert c["ran"] == 4 and c["errors"] == 0
    _assert_complete_once(tmp_path)
    _same_records(_records_by_key(tmp_path), reference)


@pytest.mark.slow
def test_dask_worker_killed_mid_sweep(tmp_path: Path, reference: dict) -> None:
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = distributed.Client(cluster)
    killed: list[int] = []

    def kill_a_busy_worker(_rec: dict) -> None:
        """After the first record (the sweep waits for this to return): SIGKILL a worker that is
        flying a run at this moment."""
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "three runs are left: some worker is flying one"
        pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    try:
        items = plan([SCENARIO], [0, 1], ["traditional", "improved"], [None], DURATION)
        c = run_sweep(items, tmp_path, jobs=2, scheduler=cluster.scheduler_address, progress=False,
                      after_record=kill_a_busy_worker)
    finally:
        client.close()
        cluster.close()
    assert killed, "a worker was killed"
    assert c["errors"] == 0
    _assert_complete_once(tmp_path)
    _same_records(_records_by_key(tmp_path), reference)


def test_a_run_that_raises_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    bad = WorkItem(str(tmp_path / "missing.toml"), "missing", "improved", None, 0, 1.0)
    good = WorkItem("open_field", "open_field", "improved", None, 0, 1.0)
    rec = run_item(bad)
    assert rec["status"] == "error" and "no such scenario file" in rec["error"]
    c = run_sweep([bad, good], tmp_path, jobs=2, progress=False)
    assert c["ran"] == 2 and c["errors"] == 1
    recs = _records_by_key(tmp_path)
    assert recs[bad.key]["status"] == "error" and recs[good.key]["status"] == "timeout"
    rows = summary.summarise(list(recs.values()))
    assert [(r["scenario"], r["runs"], r["errors"]) for r in rows] == [("missing", 0, 1), ("open_field", 1, 0)]


def test_bad_input_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    for args in (["no_such_scenario"], [SCENARIO, "--planners", "improvd"], [SCENARIO, "--seeds", "3-1"],
                 [SCENARIO, "--jobs", "0"]):
        res = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "sweep", *args, "--out", str(out)],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 2, (args, res.stderr)
        assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, res.stderr
        assert not out.exists()


def test_summary_statistics_by_hand() -> None:
    recs = [
        {"key": f"s|{p}|v|{k}", "scenario": "s", "planner": p, "variant": "v", "seed": k,
         "status": "reached" if p == "improved" else "timeout", "contacts": 0,
         "path_length_m": [10.0 + k if p == "improved" else 5.0], "time_to_goal_s": 20.0 + k if p == "improved" else None}
        for p in ("improved", "traditional") for k in range(3)
    ]
    rows = {r["planner"]: r for r in summary.summarise(recs)}
    imp, trad = rows["improved"], rows["traditional"]
    assert imp["attainment_k"] == 3 and trad["attainment_k"] == 0
    assert imp["attainment_ci_lo"] == pytest.approx(0.2924, abs=1e-4)  # Clopper-Pearson, 3 of 3: (0.025)^(1/3)
    assert trad["attainment_ci_hi"] == pytest.approx(0.7076, abs=1e-4)
    assert imp["time_to_goal_s_mean"] == 21.0 and imp["time_to_goal_s_sd"] == pytest.approx(1.0)
    assert imp["time_to_goal_s_ci_hi"] - 21.0 == pytest.approx(4.303 / 3**0.5, abs=1e-3)  # t(0.975, 2) = 4.303
    assert imp["path_rel_improved_mean"] == 1.0
    assert trad["path_rel_improved_mean"] == pytest.approx((5 / 10 + 5 / 11 + 5 / 12) / 3)
    assert trad["time_to_goal_s_n"] == 0 and trad["time_to_goal_s_mean"] is None
