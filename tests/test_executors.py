"""The Dask engine sends runs a batch per task: every run recorded exactly once even when a worker is
killed in the middle of a batch, a run that raises recorded as its own error inside a batch, and
the batch size a few tasks per worker thread, never more than MAX_BATCH runs."""

from __future__ import annotations

import collections
import os
import signal
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

from swarm_mj.campaign import executors  # noqa: E402
from swarm_mj.campaign.sweep import WorkItem  # noqa: E402


def test_batch_size_gives_every_worker_several_tasks_and_caps_what_a_kill_loses() -> None:
    assert executors.batch_size(1008, 2) == executors.MAX_BATCH == 8  # the campaign: 126 tasks, not 1,008
    assert executors.batch_size(100, 2) == 6  # 17 tasks for 2 workers
    assert executors.batch_size(12, 2) == 1  # too few runs to share: one per task
    assert executors.batch_size(1008, 200) == 1  # many workers: one per task
    assert executors.batch_size(5, 0) == 1


@pytest.mark.slow
def test_a_worker_killed_mid_batch_loses_no_run_and_a_bad_run_is_its_own_error(tmp_path) -> None:
    distributed = pytest.importorskip("distributed")
    good = [WorkItem("open_field", "open_field", p, None, s, 0.3) for s in range(5) for p in ("traditional", "improved")]
    bad = WorkItem(str(tmp_path / "missing.toml"), "missing", "improved", None, 0, 0.3)
    items = good[:4] + [bad] + good[4:]  # 11 runs in batches of 3: the bad one inside the second
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = distributed.Client(cluster)
    records: list[dict] = []
    killed: list[int] = []

    def emit(rec: dict) -> None:
        records.append(rec)
        if killed:
            return
        busy = [w for w, keys in client.processing().items() if keys]  # flying a batch now: its runs die with it
        assert busy, "three batches are left: some worker is flying one"
        time.sleep(0.5)  # a moment later (the finished batch's result released by then)
        pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    try:
        with distributed.get_task_stream(client) as stream:
            executors.run_dask(items, cluster.scheduler_address, 2, emit, batch=3)
    finally:
        client.close()
        cluster.close()
    assert killed, "a worker was killed"
    computed = collections.Counter(t["key"] for t in stream.data)
    assert len(computed) == 4 and set(computed.values()) == {1}, computed  # no finished batch flown again
    assert sorted(r["key"] for r in records) == sorted(it.key for it in items)  # each once: none lost, none twice
    by_key = {r["key"]: r for r in records}
    assert by_key[bad.key]["status"] == "error" and "no such scenario file" in by_key[bad.key]["error"]
    assert all(by_key[it.key]["status"] != "error" and by_key[it.key]["sim_time_s"] > 0.2 for it in good)
