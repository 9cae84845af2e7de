"""The engines `swarm-mj sweep` runs on: a local process pool, or a Dask cluster.

Both call `emit(record)` in the parent process, in completion order, once per finished item; the
parent alone writes records. Workers run `swarm_mj.campaign.sweep.run_item`, which never raises.

Local pool (`concurrent.futures.ProcessPoolExecutor`, spawned interpreters): workers set
MUJOCO_GL before MuJoCo loads, ignore SIGINT (Ctrl-C is the parent's: it stops the pool and keeps
what is done) and exit by themselves if the parent dies. If a worker dies (killed, out of memory)
the pool is rebuilt and the unfinished items are submitted again, up to MAX_POOL_RESTARTS times.
Items are submitted a few per worker at a time (WINDOW_PER_JOB), so a long sweep is never queued whole.

Dask (`distributed`): `address` 'local' starts a LocalCluster of `jobs` single-threaded worker
processes; anything else is a scheduler address. Runs go to Dask a batch at a time (`batch_size`: a
few batches per worker thread, at most MAX_BATCH runs each), so the scheduler and this process handle
one task per batch, not per run; a batch's records are emitted when it ends. Each future is dropped
as soon as its records are in: Dask keeps a finished task's result on its worker while a future holds
it, and recomputes it if that worker dies, so a kept future made a lost worker's finished runs fly
again. A worker lost mid-run has its batches in hand rescheduled by Dask itself (at most one batch of
work lost); a batch that fails as a whole (KilledWorker: it kept taking down workers) is split and
its runs sent again one per task, so only a run that keeps killing workers ends as an error record.

Workers started with `dask worker ADDRESS --nthreads 1 --preload swarm_mj.campaign.executors` run
`dask_setup` below before they join: the imports, and numba's kernels loaded by two short flights,
so a new or replacement worker's first runs fly at full speed.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

from swarm_mj.errors import InputError
from swarm_mj.campaign.sweep import WorkItem, error_record, run_item

MAX_POOL_RESTARTS = 3
WINDOW_PER_JOB = 4  # runs submitted to the local pool per worker at a time (a long sweep is not queued whole)
BATCHES_PER_THREAD = 8  # Dask tasks per worker thread at least (the last batches keep every worker busy)
MAX_BATCH = 8  # runs per Dask task at most: what a killed worker's batch in hand can cost
Emit = Callable[[dict], None]


class SweepAborted(RuntimeError):
    """The engine cannot go on (workers keep dying); finished runs are recorded."""


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os._exit(1)  # orphaned: the sweep is gone, stop burning a core


def _worker_init(parent: int) -> None:
    os.environ["MUJOCO_GL"] = os.environ.get("MUJOCO_GL") or "egl"
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _stop(ex: ProcessPoolExecutor) -> None:
    """Cancel what is queued and end the workers now (their unfinished runs are not recorded)."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


def run_local(items: list[WorkItem], jobs: int, emit: Emit) -> None:
    pending = {it.key: it for it in items}
    restarts = 0
    while pending:
        ex = ProcessPoolExecutor(max_workers=min(jobs, len(pending)), mp_context=mp.get_context("spawn"),
                                 initializer=_worker_init, initargs=(os.getpid(),))
        broken = False
        try:
            queue = iter(list(pending.values()))  # streamed: at most WINDOW_PER_JOB x jobs submitted at a time
            waiting: set = set()
            while True:
                while not broken and len(waiting) < WINDOW_PER_JOB * jobs and (it := next(queue, None)) is not None:
                    waiting.add(ex.submit(run_item, it))
                if not waiting or broken:
                    break
                finished, waiting = wait(waiting, return_when=FIRST_COMPLETED)
                for f in finished:
                    try:
                        rec = f.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    emit(rec)
                    pending.pop(rec["key"], None)
        finally:
            if broken or pending:
                _stop(ex)
            else:
                ex.shutdown(wait=True)
        if broken:
            restarts += 1
            if restarts > MAX_POOL_RESTARTS:
                raise SweepAborted(f"worker processes died {restarts} times; {len(pending)} runs not flown "
                                   "(finished runs are recorded; rerun to resume)")


def _client_classes():
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise InputError("--scheduler needs dask.distributed: pip install 'swarm-mj[cluster]'") from None
    return Client, LocalCluster


def _client(address: str, jobs: int):
    Client, LocalCluster = _client_classes()
    logging.getLogger("distributed").setLevel(logging.WARNING)  # its INFO lines would bury the progress bar
    # the event loop under the client logs, through tornado/asyncio, a callback whose connection was cut
    # (a gather, an as_completed tracker) with a traceback; on a Ctrl-C this races the cluster's
    # shutdown. Such a cut reaches the sweep as an exception or a failed task (an error record) anyway.
    for name in ("tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    if address == "local":
        # the cluster's processes start with SIGINT ignored (inherited through exec), so a Ctrl-C at the
        # terminal reaches this process only: it closes the cluster, and the workers print nothing.
        # Their log is held to CRITICAL: a worker whose heartbeat outlives the scheduler at shutdown
        # logs an ERROR with a traceback, which is not the user's news; a task's own failure comes
        # back to this process as its result (an error record), not through the worker's log
        os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "critical")
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=":0")
        finally:
            signal.signal(signal.SIGINT, old)
        return Client(cluster), cluster
    try:
        return Client(address, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as e:
        raise InputError(f"--scheduler {address}: cannot connect ({e})") from None


def check_scheduler(address: str) -> None:
    """Refuse (InputError) a scheduler we cannot use, before the sweep writes anything."""
    if address == "local":
        _client_classes()
    else:
        _client(address, 1)[0].close()


def batch_size(runs: int, threads: int) -> int:
    """Runs per Dask task: BATCHES_PER_THREAD or more tasks per worker thread, 1 to MAX_BATCH runs each."""
    return max(1, min(MAX_BATCH, runs // (max(1, threads) * BATCHES_PER_THREAD)))


def run_batch(items: list[WorkItem]) -> list[dict]:
    """One Dask task: the items flown one after another, one record each (run_item never raises)."""
    return [run_item(it) for it in items]


def dask_setup(worker=None) -> None:
    """`dask worker --preload swarm_mj.campaign.executors`: before the worker joins, import the
    simulator and load numba's kernels by flying a short run of each planner (its tasks then start
    warm). A failure here is the first task's to report, not the worker's: it is not raised."""
    os.environ["MUJOCO_GL"] = os.environ.get("MUJOCO_GL") or "egl"
    from swarm_mj.campaign.sweep import PLANNERS

    for planner in PLANNERS:
        run_item(WorkItem("open_field", "open_field", planner, None, 0, 0.5))


def run_dask(items: list[WorkItem], address: str, jobs: int, emit: Emit, batch: int | None = None) -> None:
    from distributed import as_completed

    client, cluster = _client(address, jobs)
    live: dict = {}  # key -> (future, its items): only the futures not yet answered

    def submit(part: list[WorkItem]):
        key = f"swarm-mj-{part[0].key}" + ("" if len(part) == 1 else f"+{len(part) - 1}")
        fut = client.submit(run_batch, part, key=key, pure=False)
        live[fut.key] = (fut, part)
        return fut

    try:
        threads = sum(client.nthreads().values()) or jobs
        size = batch or batch_size(len(items), threads)
        done = as_completed([submit(items[i:i + size]) for i in range(0, len(items), size)],
                            with_results=True, raise_errors=False)
        for fut, res in done:
            part = live.pop(fut.key)[1]
            del fut  # the last reference: Dask forgets the result, a lost worker's finished batches stay done
            if isinstance(res, list):
                for rec in res:
                    emit(rec)
            elif len(part) > 1:  # the batch failed as a whole (KilledWorker): its runs again, one per task
                for it in part:
                    done.add(submit([it]))
            else:  # the run itself took down workers repeatedly
                emit(error_record(part[0], res))
    finally:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)  # its shutdown notes: not the user's news
        if live:
            client.cancel([f for f, _ in live.values()])
        client.close()
        if cluster is not None:
            cluster.close()
