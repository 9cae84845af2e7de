"""What a user waits for before and after a flight: the bench's "waits" and "first_run" sections.

- `route_search`: the leader's route search as the route stage runs it (`plan_route`, then
  `plan_climbing_route` when the route is not direct), timed around those two calls inside
  `runner.prepare`, on random_forest (20 columns, one map per seed) and on a forest of 500 columns
  (`forest`); the median and the worst over the seeds, in-process with numba's cache loaded.
- `help`: `swarm-mj --help` as a process, and a bare `python -c pass` beside it (the interpreter's
  own share); best of `repeat`.
- `run`: `swarm-mj run random_forest --no-video --quiet` as a process, with its plots and with
  `--no-plots`: the process's wall time, the flight's own (metrics.json) and what is left; the
  plots' cost after the flight is the difference of the two (best of `repeat` each, interleaved).
- `first_run` (its own section: a minute or two of compiling): the same run into an empty numba cache
  (`NUMBA_CACHE_DIR` a new folder), the process's wall time and the compile notice's count; then the
  same with the fused tick's helper process off (`SWARM_MJ_JIT_HELPER=0`, controllers/planning/tick_warm.py:
  everything compiled in the one process), its wall time as `one_process_s`.

The targets (issue 19) ride along in the JSON (`target_*`) and in the printed table; nothing here
asserts them.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

TARGETS = {"route_20_median_ms": 50.0, "route_500_worst_ms": 500.0, "help_s": 0.3, "run_overhead_s": 1.0,
           "plots_after_s": 0.3, "first_run_s": 15.0}


def forest(n_columns: int, side_m: float):
    """A square forest of n random columns (0.3-0.6 m, 6 m tall, >= 1.5 m apart) between start and goal."""
    from swarm_mj.scenario import Scenario

    data = {"name": f"forest_{n_columns}", "duration_s": 60.0,
            "swarm": {"start": [0.0, 0.0, 2.0], "goal": [side_m + 16.0, 0.0, 2.0]},
            "random_obstacles": {"count": n_columns, "shape": "cylinder", "radius": [0.3, 0.6], "height": 6.0,
                                 "region": [[8.0, -side_m / 2], [8.0 + side_m, side_m / 2]], "min_gap_m": 1.5,
                                 "keep_clear_m": 2.0}}
    return Scenario.from_dict(data, origin=f"bench forest of {n_columns} columns")


@contextmanager
def _route_timer(spent: list[float]):
    """Adds to `spent` the seconds of each route search the route stage runs while inside."""
    from swarm_mj.controllers.planning import route_guidance

    names = ("plan_route", "plan_climbing_route")
    saved = {n: getattr(route_guidance, n) for n in names}

    def timed(f):
        def call(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[-1] += time.perf_counter() - t
        return call

    for n in names:
        setattr(route_guidance, n, timed(saved[n]))
    try:
        yield
    finally:
        for n, f in saved.items():
            setattr(route_guidance, n, f)


def route_search(seeds_20: int, seeds_500: int) -> dict:
    """ms of the route search of random_forest seeds 0.. and of a 500-column forest, median and worst."""
    from swarm_mj.run import runner

    spent: list[float] = [0.0]
    cases = {"random_forest (20 columns)": ("random_forest", seeds_20),
             "500 columns (120 m x 120 m forest)": (forest(500, 120.0), seeds_500)}
    out = {}
    with _route_timer(spent):
        runner.prepare("random_forest", seed=0)  # numba's cache loaded, SciPy imported: not counted
        for label, (sc, n) in cases.items():
            if n == 0:
                continue
            ms = []
            for seed in range(n):
                spent.append(0.0)
                runner.prepare(sc, seed=seed)
                ms.append(round(spent[-1] * 1e3, 1))
            out[label] = {"seeds": n, "ms": ms, "median_ms": round(statistics.median(ms), 1), "worst_ms": max(ms)}
    return out


def _children_cpu() -> float:
    u = resource.getrusage(resource.RUSAGE_CHILDREN)
    return u.ru_utime + u.ru_stime


def _process(cmd: list[str], env: dict | None = None) -> tuple[float, float, str]:
    """(wall s, CPU s of the process and its children, stderr); exit 0 or 1 (a failed flight) expected."""
    c0, t0 = _children_cpu(), time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if p.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr[-2000:]}")
    return wall, cpu, p.stderr


def _run_once(extra: list[str], duration: float | None, env: dict | None = None) -> tuple[float, float, float, str]:
    """(process wall s, the flight's wall s from metrics.json, CPU s, stderr) of one `swarm-mj run random_forest`."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "swarm_mj.cli", "run", "random_forest", "--no-video", "--out", tmp, *extra]
        if duration:
            cmd += ["--duration", str(duration)]
        wall, cpu, err = _process(cmd, env)
        flight = json.loads((Path(tmp) / "metrics.json").read_text())["wall_time_s"]
    return wall, flight, cpu, err


def waits(repeat: int, seeds_20: int, seeds_500: int, duration: float | None) -> dict:
    """The route search, `--help` and a whole run (module docstring)."""
    r: dict = {"route_search": route_search(seeds_20, seeds_500)}
    bare = min(_process([sys.executable, "-c", "pass"])[:2] for _ in range(repeat))
    hlp = min(_process([sys.executable, "-m", "swarm_mj.cli", "--help"])[:2] for _ in range(repeat))
    r["help"] = {"command": "swarm-mj --help", "process_s": round(hlp[0], 3), "cpu_s": round(hlp[1], 3),
                 "python_c_pass_s": round(bare[0], 3)}
    _run_once(["--quiet"], duration)  # the model cache and numba's cache warm
    plots, bare_runs = [], []
    for _ in range(repeat):  # interleaved: a busy machine slows both alike
        plots.append(_run_once(["--quiet"], duration)[:3])
        bare_runs.append(_run_once(["--quiet", "--no-plots"], duration)[:3])
    (w, f, c), (wb, fb, cb) = min(plots), min(bare_runs)
    r["run"] = {"command": "swarm-mj run random_forest --no-video --quiet" + (f" --duration {duration}" if duration else ""),
                "repeat": repeat, "process_s": round(w, 3), "flight_s": round(f, 3), "overhead_s": round(w - f, 3),
                "cpu_s": round(c, 3), "no_plots_process_s": round(wb, 3), "no_plots_flight_s": round(fb, 3),
                "no_plots_overhead_s": round(wb - fb, 3), "no_plots_cpu_s": round(cb, 3),
                "plots_after_s": round((w - f) - (wb - fb), 3), "load_avg_1min": round(os.getloadavg()[0], 2)}
    r["targets"] = TARGETS
    return r


def first_run(duration: float | None) -> dict:
    """`swarm-mj run random_forest --no-video` into an empty numba cache (every kernel compiled), with the
    fused tick's helper process and without it."""
    def once(**extra):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache, **extra)
            wall, flight, cpu, err = _run_once(["--no-plots"], duration, env)
        notice = next((ln.strip() for ln in err.replace("\r", "\n").splitlines()[::-1] if "numba functions" in ln),
                      None)
        return wall, flight, cpu, notice

    wall, flight, cpu, notice = once()
    wall1, _, cpu1, notice1 = once(SWARM_MJ_JIT_HELPER="0")
    return {"command": "NUMBA_CACHE_DIR=<empty> swarm-mj run random_forest --no-video --no-plots"
            + (f" --duration {duration}" if duration else ""), "process_s": round(wall, 2), "cpu_s": round(cpu, 2),
            "flight_s": flight, "one_process_s": round(wall1, 2), "one_process_cpu_s": round(cpu1, 2),
            "load_avg_1min": round(os.getloadavg()[0], 2), "notice": notice, "one_process_notice": notice1,
            "target_s": TARGETS["first_run_s"]}


def print_waits(r: dict) -> None:
    w, t = r.get("waits"), TARGETS
    if w:
        print("\nwhat a user waits for (issue 19 targets)")
        print(f"{'':<46}{'measured':>16}{'target':>9}")
        for label, row in w["route_search"].items():
            key = "route_20_median_ms" if label.startswith("random_forest") else "route_500_worst_ms"
            what = "median" if key.startswith("route_20") else "worst"
            print(f"{'route search ms, ' + label.split(' (')[0] + ', median/worst':<46}"
                  f"{str(row['median_ms']) + ' / ' + str(row['worst_ms']):>16}{t[key]:>9.0f} ({what})")
        h, run = w["help"], w["run"]
        print(f"{'swarm-mj --help s (python -c pass ' + str(h['python_c_pass_s']) + ' s)':<46}{h['process_s']:>16}"
              f"{t['help_s']:>9}   (CPU {h['cpu_s']} s)")
        print(f"{'run random_forest s, process - flight':<46}{run['overhead_s']:>16}{t['run_overhead_s']:>9}"
              f"   ({run['process_s']} s, flight {run['flight_s']} s, CPU {run['cpu_s']} s, load {run['load_avg_1min']})")
        print(f"{'  the same, --no-plots':<46}{run['no_plots_overhead_s']:>16}{'':>9}   (CPU {run['no_plots_cpu_s']} s)")
        print(f"{'  the plots after the flight':<46}{run['plots_after_s']:>16}{t['plots_after_s']:>9}")
    f = r.get("first_run")
    if f and "process_s" in f:
        print(f"\nfirst run, empty numba cache: {f['process_s']} s, CPU {f['cpu_s']} s (target {f['target_s']} s, "
              f"load {f['load_avg_1min']}); {f['notice']}")
        if "one_process_s" in f:
            print(f"  the same without the tick's helper process: {f['one_process_s']} s, CPU {f['one_process_cpu_s']} s; "
                  f"{f['one_process_notice']}")
