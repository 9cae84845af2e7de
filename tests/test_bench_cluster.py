"""A sweep on a Dask cluster of separate processes (`dask scheduler`, two `dask worker`), one worker
killed with SIGKILL a third of the way through and replaced: every planned run is recorded exactly
once and none is an error, as on the local pool (swarm_mj/benchmark/bench_cluster.py)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_a_cluster_of_separate_processes_records_every_run_once_with_a_worker_killed(tmp_path):
    pytest.importorskip("distributed")
    if shutil.which("dask") is None:
        pytest.skip("the dask command is not installed")
    out = tmp_path / "cluster.json"
    p = subprocess.run([sys.executable, "-m", "swarm_mj.benchmark.bench_cluster", "--seeds", "0", "--duration", "2.0",
                        "--out", str(out)], capture_output=True, text=True, timeout=900,
                       env=os.environ | {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    r = json.loads(out.read_text())
    assert r["planned"] == 12  # 3 scenarios x 2 planners x 2 variants x 1 seed
    for row in (r["cluster"], r["local"], r["local"]["before"]):  # the local pool swept before and after the cluster
        assert row["recorded"] == row["unique"] == 12 and row["errors"] == 0, row
        assert row["exit_status"] == 0
    assert r["cluster"]["killed_after_records"] is not None and r["cluster"]["killed_after_records"] >= 4
    assert r["cluster"]["reached"] == r["local"]["reached"]  # the same flights, wherever they ran
