"""A campaign on a Dask cluster of separate processes, one worker killed midway, against the local pool.

    python -m swarm_mj.benchmark.bench_cluster --seeds 0-2 --out bench/cluster.json

What it does, in this order:

1. starts `dask scheduler` and two `dask worker` processes (`--no-nanny`, one thread each: each worker
   is one process, as on two machines) on this machine's loopback, with `--preload
   swarm_mj.campaign.executors` (the documented way: the imports and numba's kernels loaded before a
   worker joins; `--no-preload` leaves it out);
2. runs `swarm-mj sweep SCENARIOS --planners traditional,improved --variants paper,engineered
   --scheduler tcp://...` (the command a user types for a cluster), and once a third of the runs are
   recorded kills one worker with SIGKILL and starts a new one in its place (a machine lost and
   replaced; Dask reschedules what the dead worker held);
3. checks DIR/runs.jsonl: every planned run recorded exactly once, none an error;
4. runs the same sweep on the local pool (`--jobs 2`) into another folder, once before the cluster's
   and once after it (other work on a shared machine comes and goes: the two bracket the cluster's);
5. reports flights per minute per core of both (wall clock of the sweep command; two cores each; the
   local pool's the mean of its two sweeps).

The cluster's processes are ended (by their pid) whatever happens. Nothing is asserted about speed.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from swarm_mj.names import RunStatus

SCENARIOS = ("target_behind_obstacle", "dense_gap", "random_forest")
WORKERS = 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _records(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()]


def _start_worker(address: str, env: dict, log: Path, preload: bool) -> subprocess.Popen:
    return subprocess.Popen(["dask", "worker", address, "--no-nanny", "--nthreads", "1", "--no-dashboard",
                             "--memory-limit", "0", *(["--preload", "swarm_mj.campaign.executors"] if preload else [])],
                            env=env, stdout=subprocess.DEVNULL, stderr=log.open("ab"))


def _sweep_cmd(seeds: str, out: Path, extra: list[str], duration: float | None) -> list[str]:
    return [sys.executable, "-m", "swarm_mj.cli", "sweep", *SCENARIOS, "--seeds", seeds,
            "--planners", "traditional,improved", "--variants", "paper,engineered", "--out", str(out), "--quiet", *extra,
            *(["--duration", str(duration)] if duration else [])]


def _check(out: Path, planned: int) -> dict:
    recs = _records(out / "runs.jsonl")
    keys = [r["key"] for r in recs]
    return {"planned": planned, "recorded": len(recs), "unique": len(set(keys)),
            "errors": sum(r["status"] == "error" for r in recs),
            "reached": sum(r["status"] == RunStatus.REACHED for r in recs)}


def cluster_campaign(seeds: str, planned: int, tmp: Path, kill: bool = True, duration: float | None = None,
                     preload: bool = True) -> dict:
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL") or "egl", DASK_LOGGING__DISTRIBUTED="error")
    log = tmp / "cluster.log"
    procs: list[subprocess.Popen] = [subprocess.Popen(
        ["dask", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env,
        stdout=subprocess.DEVNULL, stderr=log.open("ab"))]
    try:
        workers = [_start_worker(address, env, log, preload) for _ in range(WORKERS)]
        procs += workers
        from distributed import Client

        with Client(address, timeout="60s") as c:
            c.wait_for_workers(WORKERS, timeout=120)
        out = tmp / "cluster"
        t0 = time.perf_counter()
        sweep = subprocess.Popen(_sweep_cmd(seeds, out, ["--scheduler", address], duration), env=env,
                                 stdout=subprocess.DEVNULL, stderr=(tmp / "sweep.log").open("ab"))
        procs.append(sweep)
        killed_at = None
        while sweep.poll() is None:
            time.sleep(0.5)
            if kill and killed_at is None and len(_records(out / "runs.jsonl")) >= planned // 3:
                killed_at = len(_records(out / "runs.jsonl"))
                workers[0].send_signal(signal.SIGKILL)  # a machine lost mid-run ...
                workers[0].wait()
                procs.append(_start_worker(address, env, log, preload))  # ... and one started in its place
        wall = time.perf_counter() - t0
        r = _check(out, planned)
        r.update({"command": "swarm-mj " + " ".join(_sweep_cmd(seeds, Path("DIR"), ["--scheduler", "tcp://HOST:PORT"], duration)[3:]),
                  "exit_status": sweep.returncode, "wall_s": round(wall, 1), "killed_after_records": killed_at,
                  "preload": preload,
                  "flights_per_minute_per_core": round(60.0 * r["recorded"] / wall / WORKERS, 2)})
        return r
    finally:
        for p in procs[::-1]:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def local_campaign(seeds: str, planned: int, tmp: Path, duration: float | None = None, name: str = "local") -> dict:
    out = tmp / name
    t0 = time.perf_counter()
    p = subprocess.run(_sweep_cmd(seeds, out, ["--jobs", str(WORKERS)], duration), capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r = _check(out, planned)
    r.update({"exit_status": p.returncode, "wall_s": round(wall, 1),
              "flights_per_minute_per_core": round(60.0 * r["recorded"] / wall / WORKERS, 2)})
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-2", help="the sweep's --seeds (issue 19's campaign: 0-83)")
    ap.add_argument("--out", type=Path, default=None, help="JSON report (default: print only)")
    ap.add_argument("--no-kill", action="store_true", help="no worker killed (the cluster's own cost)")
    ap.add_argument("--duration", type=float, default=None, help="the sweeps' --duration (default: each scenario's)")
    ap.add_argument("--no-preload", action="store_true", help="workers started without --preload swarm_mj.campaign.executors")
    a = ap.parse_args(argv)
    from swarm_mj.campaign.sweep_state import parse_seeds

    planned = len(SCENARIOS) * 2 * 2 * len(parse_seeds(a.seeds))
    with tempfile.TemporaryDirectory() as tmp:
        report = {"scenarios": SCENARIOS, "seeds": a.seeds, "duration_s": a.duration, "planned": planned,
                  "load_avg_1min_before": round(os.getloadavg()[0], 2)}
        before = local_campaign(a.seeds, planned, Path(tmp), a.duration, "local_before")
        report["cluster"] = cluster_campaign(a.seeds, planned, Path(tmp), not a.no_kill, a.duration, not a.no_preload)
        after = local_campaign(a.seeds, planned, Path(tmp), a.duration, "local_after")
    c = report["cluster"]
    lo = report["local"] = after | {"before": before, "flights_per_minute_per_core": round(
        (before["flights_per_minute_per_core"] + after["flights_per_minute_per_core"]) / 2, 2)}
    report["cluster_over_local"] = round(c["flights_per_minute_per_core"] / lo["flights_per_minute_per_core"], 3)
    report["load_avg_1min_after"] = round(os.getloadavg()[0], 2)
    print(json.dumps(report, indent=2))
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(report, indent=2) + "\n")
    ok = all(x["recorded"] == x["unique"] == planned and x["errors"] == 0 for x in (c, before, after))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
