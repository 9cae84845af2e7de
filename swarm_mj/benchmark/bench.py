"""`swarm-mj bench`: how fast the closed loop runs, against raw MuJoCo, in one process.

Sections (bench.json keys): "loop" (raw mj_step, controller only, full closed loop with the compiled
and the NumPy engine, the loop without the planner's time, per-component costs per step) for
target_behind_obstacle and random_forest; "planner" (us per tick of the NumPy and the compiled
planner on a real flight's replayed inputs, and the compiled planner for 5..100 UAVs among 20 and
500 columns with the fit of its cost per UAV against ln n); "kernel" (the compiled loop with and without log rows);
"physics_options" (raw mj_step of random_forest's world with drag off, Euler, fewer collision pairs);
"scaling_uavs" (5..100 UAVs in a grid among 20 columns) and "scaling_obstacles" (5 UAVs among 10..500
columns): real-time factor, raw physics of the same model, planner us per tick, peak memory;
"log_memory" (a 60 s five-UAV log); "render" (scripts/bench_render.py, a subprocess); "video" (the
video in a full run of target_behind_obstacle, pipelined and serial, with the split: `bench_video.py`,
a subprocess); "campaign" (flights per minute with `swarm-mj sweep` on all cores); "startup" (`swarm-mj run open_field
--no-video` as a process against the flight's own wall time); "waits" (the route search before a flight, `--help`,
a whole `swarm-mj run` with and without its plots) and "first_run" (the same run into an empty numba cache):
`bench_waits.py`; "cluster" (a sweep on a Dask cluster of separate processes with a worker killed, against the
local pool: `bench_cluster.py`); "envs" (Gymnasium/PettingZoo steps per second beside
the closed loop's ticks per second: `swarm_mj.envs.bench`, needs the [rl] extra). `--quick` shrinks every case to
seconds for CI; it asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

EXAMPLES = """examples:
  swarm-mj bench --quick                        seconds; CI runs this (no timing asserts)
  swarm-mj bench --out bench/bench.json --plot docs/img/scaling.png
"""

FULL = {"repeat": 3, "ctrl_s": 5.0, "flight_s": None, "scenarios": ["target_behind_obstacle", "random_forest"],
        "uavs": [5, 10, 20, 50, 100], "uav_obstacles": 20, "obstacles": [10, 20, 50, 100, 200, 500],
        "scale_s": 2.0, "kernel_steps": 5000, "frames": 60, "video_s": None, "campaign_flights": 2 * (os.cpu_count() or 1),
        "campaign_s": None, "startup_s": None, "planner_replay": ["target_behind_obstacle", "random_forest"],
        "planner_uavs": [5, 10, 20, 50, 100], "planner_obstacles": [20, 500], "planner_ticks": 600,
        "route_seeds": 10, "route_seeds_500": 3, "waits_s": None, "first_run": True, "cluster_seeds": "0-2"}
QUICK = {"repeat": 1, "ctrl_s": 0.4, "flight_s": 1.0, "scenarios": ["target_behind_obstacle"], "uavs": [5, 10],
         "uav_obstacles": 10, "obstacles": [10, 50], "scale_s": 0.3, "kernel_steps": 500, "frames": 5,
         "video_s": 1.0, "campaign_flights": 2, "campaign_s": 0.5, "startup_s": 0.5,
         "planner_replay": ["target_behind_obstacle"],
         "planner_uavs": [5, 20], "planner_obstacles": [20], "planner_ticks": 60,
         "route_seeds": 1, "route_seeds_500": 0, "waits_s": 0.5, "first_run": False, "cluster_seeds": None}


def add_parser(sub) -> None:
    b = sub.add_parser("bench", help="closed-loop speed against raw MuJoCo, scaling, rendering, campaigns",
                       description=__doc__.split("\n\n")[1], epilog=EXAMPLES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("--quick", action="store_true", help="every case cut to seconds (for CI); no timing asserts")
    b.add_argument("--out", type=Path, default=Path("bench/bench.json"), help="JSON file (default bench/bench.json)")
    b.add_argument("--plot", type=Path, default=None, help="also write the scaling plot (PNG) here")
    b.add_argument("--only", default=None, help="comma list of sections to run (default: all)")


SECTIONS = ("loop", "planner", "kernel", "physics_options", "scaling_uavs", "scaling_obstacles", "log_memory", "render",
            "video", "campaign", "startup", "envs", "waits", "first_run", "cluster")


def main(args: argparse.Namespace) -> int:
    from swarm_mj.errors import InputError

    cfg = QUICK if args.quick else FULL
    only = SECTIONS if not args.only else tuple(s.strip() for s in args.only.split(","))
    bad = [s for s in only if s not in SECTIONS]
    if bad:
        raise InputError(f"--only {','.join(bad)}: sections are {', '.join(SECTIONS)}")
    report: dict = {"quick": bool(args.quick), "machine": _machine()}
    t0 = time.perf_counter()
    for name in only:
        t = time.perf_counter()
        report[name] = SECTION_RUNNERS[name](cfg)
        print(f"[{name}: {time.perf_counter() - t:.1f} s]", file=sys.stderr, flush=True)
    report["bench_wall_s"] = round(time.perf_counter() - t0, 1)
    print_tables(report)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")
    if args.plot:
        from swarm_mj.benchmark.bench_plot import scaling_plot

        scaling_plot(report, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _loop(cfg) -> list[dict]:
    from swarm_mj.benchmark.bench_cases import loop_rows

    return [loop_rows(s, cfg["repeat"], cfg["ctrl_s"], duration_s=cfg["flight_s"]) for s in cfg["scenarios"]]


def _kernel(cfg) -> dict:
    from swarm_mj.benchmark.bench_cases import log_cost

    return log_cost(cfg["scenarios"][0], cfg["kernel_steps"])


def _physics_options(cfg) -> dict:
    from swarm_mj.benchmark.bench_cases import physics_options

    return physics_options("random_forest", cfg["kernel_steps"], cfg["repeat"])


def _scaling_uavs(cfg) -> list[dict]:
    from swarm_mj.benchmark.bench_cases import scaling_row

    return [scaling_row(n, cfg["uav_obstacles"], cfg["scale_s"], "grid") for n in cfg["uavs"]]


def _scaling_obstacles(cfg) -> list[dict]:
    from swarm_mj.benchmark.bench_cases import scaling_row

    return [scaling_row(5, k, cfg["scale_s"], "v") for k in cfg["obstacles"]]


def _log_memory(cfg) -> dict:
    from swarm_mj.benchmark.bench_cases import log_memory

    return log_memory(5, 60.0)


def _render(cfg) -> dict:
    script = Path(__file__).resolve().parents[2] / "scripts" / "bench_render.py"
    if not script.exists():
        return {"error": f"{script} not found (render bench ships with the repository)"}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "render.json"
        p = subprocess.run([sys.executable, str(script), "--frames", str(cfg["frames"]), "--out", str(out)],
                           capture_output=True, text=True)
        if p.returncode != 0:
            return {"error": (p.stderr.strip().splitlines() or ["failed"])[-1]}
        data = json.loads(out.read_text())
    return {"frames": data["frames"], "width": data["width"], "height": data["height"],
            "cases": {r["case"]: {"render_fps": r["render_fps"], "render_encode_fps": r["render_encode_fps"]}
                      for r in data["results"]}}


def _video(cfg) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "video.json"
        cmd = [sys.executable, "-m", "swarm_mj.benchmark.bench_video", "--repeat", str(cfg["repeat"]), "--out", str(out)]
        if cfg["video_s"]:
            cmd += ["--duration", str(cfg["video_s"])]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            return {"error": (p.stderr.strip().splitlines() or ["failed"])[-1]}
        return json.loads(out.read_text())


def _campaign(cfg) -> dict:
    from swarm_mj.campaign import sweep

    jobs = os.cpu_count() or 1
    seeds = list(range(cfg["campaign_flights"]))
    items = sweep.plan(["target_behind_obstacle"], seeds, ["improved"], [None], cfg["campaign_s"])
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        counts = sweep.run_sweep(items, Path(tmp) / "sweep", jobs, progress=False)
        wall = time.perf_counter() - t0
    return {"scenario": "target_behind_obstacle", "flights": counts["ran"], "jobs": jobs, "wall_s": round(wall, 2),
            "flights_per_minute": round(60.0 * counts["ran"] / wall, 1), "errors": counts["errors"],
            "duration_s": cfg["campaign_s"]}


def _startup_once(extra: list[str], cfg) -> tuple[float, float | None, int]:
    """(process wall s, the flight's own wall s, exit status) of one `swarm-mj run open_field`."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "swarm_mj.cli", "run", "open_field", "--no-video", "--quiet", "--out", tmp, *extra]
        if cfg["startup_s"]:
            cmd += ["--duration", str(cfg["startup_s"])]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        m = json.loads((Path(tmp) / "metrics.json").read_text()) if (Path(tmp) / "metrics.json").exists() else {}
    return wall, m.get("wall_time_s"), p.returncode


def _startup(cfg) -> dict:
    """Best of `repeat` processes (warm numba cache), with plots and without (what the plots add)."""
    runs = sorted(_startup_once([], cfg) for _ in range(cfg["repeat"]))
    bare = min(_startup_once(["--no-plots"], cfg) for _ in range(cfg["repeat"]))
    wall, flight, code = runs[0]
    return {"command": "swarm-mj run open_field --no-video" + (f" --duration {cfg['startup_s']}" if cfg["startup_s"] else ""),
            "repeat": cfg["repeat"], "exit_status": code, "process_wall_s": round(wall, 2),
            "flight_wall_s": flight, "overhead_s": round(wall - flight, 2) if flight else None,
            "no_plots_process_wall_s": round(bare[0], 2)}


def _waits(cfg) -> dict:
    from swarm_mj.benchmark.bench_waits import waits

    return waits(cfg["repeat"], cfg["route_seeds"], cfg["route_seeds_500"], cfg["waits_s"])


def _first_run(cfg) -> dict:
    if not cfg["first_run"]:
        return {"skipped": "--quick: a first run into an empty numba cache compiles for a minute"}
    from swarm_mj.benchmark.bench_waits import first_run

    return first_run(None)


def _cluster(cfg) -> dict:
    if not cfg["cluster_seeds"]:
        return {"skipped": "--quick: a cluster campaign flies dozens of flights twice"}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cluster.json"
        p = subprocess.run([sys.executable, "-m", "swarm_mj.benchmark.bench_cluster", "--seeds", cfg["cluster_seeds"],
                            "--out", str(out)], capture_output=True, text=True)
        if not out.exists():
            return {"error": (p.stderr.strip().splitlines() or ["failed"])[-1]}
        return json.loads(out.read_text())


def _envs(cfg) -> list[dict] | dict:
    try:
        from swarm_mj.envs.bench import env_rows
    except ImportError as e:  # the optional [rl] extra is not installed
        return {"skipped": f"{e}: pip install 'swarm-mj[rl]'"}
    return [env_rows(s, cfg["flight_s"] or 10.0, cfg["repeat"]) for s in cfg["scenarios"]]


def _planner(cfg) -> dict:
    from swarm_mj.benchmark.bench_planner import planner_section

    return planner_section(cfg)


SECTION_RUNNERS = {"loop": _loop, "planner": _planner, "kernel": _kernel, "physics_options": _physics_options, "scaling_uavs": _scaling_uavs,
                   "scaling_obstacles": _scaling_obstacles, "log_memory": _log_memory, "render": _render,
                   "video": _video, "campaign": _campaign, "startup": _startup, "envs": _envs,
                   "waits": _waits, "first_run": _first_run, "cluster": _cluster}


def _machine() -> dict:
    import mujoco
    import numba
    import numpy

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    return {"python": platform.python_version(), "mujoco": mujoco.__version__, "numpy": numpy.__version__,
            "numba": numba.__version__, "cpus": os.cpu_count(), "load_avg_1min": load,
            "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime())}


def print_tables(r: dict) -> None:
    for row in r.get("loop", []):
        print(f"\n{row['scenario']} ({row['n_uav']} UAVs, {row['n_obstacles']} obstacles), best of {row['repeat']}, one process")
        print(f"{'loop':<34}{'steps/s':>10}{'x real time':>13}{'/ raw':>8}  (best; ratio: median over repeats)")
        names = {"raw": "raw mj_step", "raw_moving": "raw mj_step moving at 1 mm/s",
                 "raw_flight": "raw mj_step along the flight", "ctrl": "controller only (compiled)",
                 "ctrl_numpy": "controller only (numpy)", "full": "full closed loop (compiled)",
                 "full_per_tick": "full loop, a Python call per tick", "no_planner": "the same without planner time",
                 "full_numpy": "full closed loop (numpy)"}
        for key, label in names.items():
            if key in row["rows"]:
                v = row["rows"][key]
                print(f"{label:<34}{v['steps_per_s']:>10}{v['realtime_factor']:>13}{v['ratio_to_raw']:>8.2f}")
        print("per step (us): " + ", ".join(f"{k} {v}" for k, v in row["per_step_us"].items())
              + f"; planner {row['planner_us_per_tick']} us per tick")
        if "ratio_to_raw_moving" in row:
            print("against raw mj_step moving at 1 mm/s: "
                  + ", ".join(f"{k} {v}" for k, v in row["ratio_to_raw_moving"].items()))
    if "planner" in r:
        from swarm_mj.benchmark.bench_planner import print_planner

        print_planner(r["planner"])
    if "kernel" in r:
        print(f"\ncompiled kernel per step: {r['kernel']['kernel_us_per_step']} us; logging {r['kernel']['logging_us_per_step']} us")
    for key in ("scaling_uavs", "scaling_obstacles"):
        if key in r:
            print(f"\n{key}: {'UAVs':>5}{'obst':>6}{'raw x rt':>10}{'full x rt':>11}{'full/raw':>10}{'per tick/raw':>14}{'no plan/raw':>13}"
                  f"{'planner us':>12}{'peak MB':>9}{'transmission':>14}")
            for s in r[key]:
                print(f"{'':<{len(key) + 2}}{s['n_uav']:>5}{s['n_obstacles']:>6}{s['raw_realtime_factor']:>10}"
                      f"{s['full_realtime_factor']:>11}{s['ratio_full_to_raw']:>10}{s.get('per_tick_ratio_to_raw', '-'):>14}"
                      f"{s['no_planner_ratio_to_raw']:>13}"
                      f"{s['planner_us_per_tick']:>12}{s['peak_traced_mb']:>9}{s['transmission_share_of_raw']:>14}")
    v = r.get("video", {})
    if "pipelined" in v:
        print(f"\nvideo in a full run ({v['command']}, {v['width']}x{v['height']}, best of {v['repeat']}):")
        print(f"{'':<12}{'frames':>7}{'s':>8}{'fps':>7}   split, s: scene markers render annotate encode | ffmpeg CPU")
        for mode in ("pipelined", "serial"):
            row, t = v[mode], v[mode]["split_s"]
            print(f"{mode:<12}{row['frames']:>7}{row['seconds']:>8}{row['fps']:>7}   {t['scene']} {t['markers']} "
                  f"{t['render']} {t['annotate']} {t['encode']} | {t['encoder_cpu_s']}")
    elif v:
        print(f"\nvideo: {json.dumps(v)}")
    if isinstance(r.get("envs"), list):
        from swarm_mj.envs.bench import print_envs

        print_envs(r["envs"])
    from swarm_mj.benchmark.bench_waits import print_waits

    print_waits(r)
    c = r.get("cluster", {})
    if "cluster" in c:
        print(f"\ncluster ({c['planned']} flights, a worker killed after {c['cluster']['killed_after_records']}): "
              f"{c['cluster']['recorded']} recorded, {c['cluster']['unique']} unique, {c['cluster']['errors']} errors; "
              f"{c['cluster']['flights_per_minute_per_core']} flights/min/core against the local pool's "
              f"{c['local']['flights_per_minute_per_core']} ({c['cluster_over_local']}; target >= 0.9)")
    for key in ("physics_options", "log_memory", "render", "campaign", "startup"):
        if key in r:
            print(f"\n{key}: {json.dumps(r[key])}")
