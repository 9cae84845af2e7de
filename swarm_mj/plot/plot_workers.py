"""The run's PNG plots drawn by helper processes that start before the flight (`swarm-mj run`).

Importing matplotlib and drawing the five figures costs several times a short flight. `PlotWorkers`
starts a Python process (or one per share of the figures) when a run begins: it imports matplotlib
and `swarm_mj.plot.plots` while this process builds the model and flies, then waits for the finished log
and draws the figures into the run's staging folder with `swarm_mj.plot.plots.write_plots`, the function
and arguments the in-process path uses, so the PNGs are the same. On a machine with two or more cores
the worker forks when the log arrives and the copy draws the second of the `SHARES` (a fork, its end
and the wait for it took ~10 ms; a second worker's own start-up, Python, NumPy and matplotlib, cost
more than it saved). This module imports nothing heavy.

A worker that could not start or that died draws nothing: its figures are drawn in this process
instead (so a bug in a figure raises here, with its traceback). An OSError while writing (a full
disk) is raised here as the same OSError.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

from swarm_mj.controllers.processes import end_with_parent

# (trajectory, speed, formation error) and (distances, clearance) take about as long to draw
SHARES = (("trajectory.png", "speed.png", "formation_error.png"), ("distances.png", "clearance.png"))
JOB_FILE = ".plots-job.pickle"  # the workers' arguments, removed before the run folder is committed


class PlotWorkers:
    """Processes importing matplotlib now, drawing a run's plots when `submit` hands them the log."""

    def __init__(self, n: int = 1) -> None:
        """n: 1 (every figure in one worker, which forks to draw the second of the `SHARES` on two or more
        cores) or 2 (one worker per share). One is the default: on this project's shared two-core
        machine, in interleaved runs of both, a second worker's own start-up (Python, NumPy,
        matplotlib) cost more than drawing half the figures saved (docs/PERFORMANCE.md); a fork cost
        ~10 ms."""
        shares = SHARES if n >= len(SHARES) else (tuple(p for s in SHARES for p in s),)
        self._workers: list[tuple[tuple[str, ...], subprocess.Popen | None]] = []
        self._job: str | None = None
        self._kwargs: dict | None = None
        for share in shares:
            try:
                proc = subprocess.Popen([sys.executable, "-m", "swarm_mj.plot.plot_workers"], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
            except OSError:
                proc = None
            self._workers.append((share, proc))

    def submit(self, out_dir: Path, kwargs: dict) -> None:
        """Hand the workers `write_plots`' keyword arguments (log, obstacles, ...) and the folder to draw in."""
        self._kwargs, self._out = kwargs, Path(out_dir)
        self._job = str(self._out / JOB_FILE)  # in the run's staging folder: it goes with it, whatever happens
        with open(self._job, "wb") as f:
            pickle.dump(kwargs, f, protocol=pickle.HIGHEST_PROTOCOL)
        for i, (share, proc) in enumerate(self._workers):
            if proc is None:
                continue
            try:
                proc.stdin.write((json.dumps({"job": self._job, "out": str(out_dir), "only": share}) + "\n").encode())
                proc.stdin.close()
            except OSError:  # it died before we needed it
                _stop(proc)
                self._workers[i] = (share, None)

    def finish(self) -> list[Path]:
        """Wait for the workers' PNGs; draw here what a worker did not. Returns the paths."""
        paths: list[Path] = []
        todo: list[str] = []
        for share, proc in self._workers:
            reply = _reply(proc) if proc is not None else None
            if proc is not None:
                _stop(proc)
            if reply is not None and "oserror" in reply:
                errno, strerror, filename = reply["oserror"]
                raise OSError(errno, strerror, filename)
            drawn = [Path(p) for p in (reply or {}).get("ok", [])]
            paths += drawn
            todo += [name for name in share if name not in {p.name for p in drawn}]
        self._workers = []
        Path(self._job).unlink(missing_ok=True)
        if todo:
            from swarm_mj.plot.plots import write_plots

            paths += write_plots(out_dir=self._out, only=todo, **self._kwargs)
        return paths

    def close(self) -> None:
        """Stop any worker still running (always call this, e.g. in `finally`)."""
        for _share, proc in self._workers:
            if proc is not None:
                _stop(proc)
        self._workers = []

    def __enter__(self) -> PlotWorkers:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _reply(proc: subprocess.Popen) -> dict | None:
    """The worker's JSON answer (its last line: anything a library printed comes before), or None
    if it died without one."""
    try:
        lines = proc.stdout.read().decode(errors="replace").strip().splitlines()
        return json.loads(lines[-1]) if lines else None
    except (OSError, ValueError):
        return None


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    for f in (proc.stdin, proc.stdout):
        if f is not None and not f.closed:
            f.close()


def _serve() -> int:
    """The worker: import the plotting code, wait for one job on stdin, draw it, answer on stdout."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C reaches the whole process group: just end
    if not end_with_parent():
        return 0
    import swarm_mj.plot.plots  # noqa: F401 - imported now, while the parent flies

    line = sys.stdin.readline()
    if not line:  # the run needed no plots after all (bad input, interrupted)
        return 0
    req = json.loads(line)
    try:
        with open(req["job"], "rb") as f:
            kwargs = pickle.load(f)
    except OSError as e:
        reply = {"oserror": [e.errno, e.strerror, e.filename]}
    except Exception as e:  # noqa: BLE001 - the parent draws these figures itself and raises there
        reply = {"error": f"{type(e).__name__}: {e}"}
    else:
        mine, theirs = _halves(req["only"])
        child = _fork_drawer(req["out"], theirs, kwargs) if theirs else None
        if child is None:
            mine, theirs = mine + theirs, []
        reply = _merge(_draw(req["out"], mine, kwargs), _child_reply(child) if child else {"ok": []})
    sys.stdout.write(json.dumps(reply) + "\n")
    sys.stdout.flush()
    return 0


def _halves(only: list[str]) -> tuple[list[str], list[str]]:
    """The figures this worker draws itself and those a forked copy draws (none on one core, where
    there is no fork, or when `only` is one share: a worker of `PlotWorkers(n=2)` draws its own)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    mine, theirs = [p for p in only if p not in SHARES[1]], [p for p in only if p in SHARES[1]]
    if cores < 2 or not hasattr(os, "fork") or not mine or not theirs:
        return list(only), []
    return mine, theirs


def _draw(out: str, only: list[str], kwargs: dict) -> dict:
    """`write_plots` of `only`, as the worker's reply: {"ok": paths} or {"oserror"} or {"error"}."""
    from swarm_mj.plot.plots import write_plots

    try:
        return {"ok": [str(p) for p in write_plots(out_dir=out, only=only, **kwargs)]}
    except OSError as e:
        return {"oserror": [e.errno, e.strerror, e.filename]}
    except Exception as e:  # noqa: BLE001 - the parent draws these figures itself and raises there
        return {"error": f"{type(e).__name__}: {e}"}


def _fork_drawer(out: str, only: list[str], kwargs: dict) -> tuple[int, int] | None:
    """A forked copy of this worker drawing `only`: (pid, read end of the pipe it answers on), or None
    if it could not fork."""
    try:
        r, w = os.pipe()
        pid = os.fork()
    except OSError:
        return None
    if pid:
        os.close(w)
        return pid, r
    try:  # the copy: draw, answer on the pipe, end without the interpreter's teardown
        os.close(r)
        if end_with_parent():
            os.write(w, json.dumps(_draw(out, only, kwargs)).encode())
    finally:
        os._exit(0)


def _child_reply(child: tuple[int, int]) -> dict:
    pid, r = child
    with os.fdopen(r, "rb") as f:
        data = f.read()
    os.waitpid(pid, 0)
    try:
        return json.loads(data)
    except ValueError:  # it died without an answer: the parent draws its figures
        return {"ok": [], "error": "the forked drawer ended without an answer"}


def _merge(a: dict, b: dict) -> dict:
    """One reply for the two halves: an OSError wins, then the figures drawn, with any error beside them."""
    for reply in (a, b):
        if "oserror" in reply:
            return reply
    merged = {"ok": a.get("ok", []) + b.get("ok", [])}
    errors = [reply["error"] for reply in (a, b) if "error" in reply]
    return merged | ({"error": "; ".join(errors)} if errors else {})


if __name__ == "__main__":
    sys.stdout.flush()
    os._exit(_serve())  # nothing left to tidy: skip the interpreter's teardown
