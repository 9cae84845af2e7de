"""Benchmark the run plots (`swarm_mj.plot.plots.write_plots`) against the swarm size.

A synthetic flight (a grid of N UAVs crossing a field of 20 columns at 4 m/s, logged at 100 Hz) is
plotted for each N; the table gives the seconds per PNG and in total, and the JSON keeps them.

    python scripts/bench_plots.py [--n 5 50 200] [--duration 30] [--out bench/plots.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from swarm_mj.plot import plots
from swarm_mj.loop.log import RunLog


def synthetic_log(n_uav: int, duration_s: float, rate_hz: float = 100.0, seed: int = 0) -> RunLog:
    """N UAVs on a square grid (1.5 m pitch) flying +x at 4 m/s with small independent weaves."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz)) + 1
    log = RunLog(n_uav=n_uav, nq=7 * n_uav, dt=1.0 / rate_hz, capacity=n)
    t = np.arange(n) / rate_hz
    side = int(np.ceil(np.sqrt(n_uav)))
    grid = np.array([[-1.5 * (k // side), 1.5 * (k % side - (side - 1) / 2), 2.0] for k in range(n_uav)])
    phase = rng.uniform(0, 2 * np.pi, (n_uav, 1))
    freq = rng.uniform(0.3, 0.8, (n_uav, 1))
    pos = grid[None] + np.stack([4.0 * t[:, None] + 0 * phase.T, 0.4 * np.sin(freq.T * t[:, None] + phase.T),
                                 0.1 * np.cos(freq.T * t[:, None] + phase.T)], axis=2)
    log.pos[:] = pos
    log.vel[:] = np.gradient(pos, t, axis=0)
    log.formation_error[:] = np.abs(0.4 * np.sin(freq.T * t[:, None] + phase.T))
    log.t[:] = t
    log.count = n
    return log


def obstacles(seed: int = 0, count: int = 20) -> SimpleNamespace:
    rng = np.random.default_rng(seed)
    cyl = np.stack([rng.uniform(10, 120, count), rng.uniform(-25, 25, count), rng.uniform(0.3, 0.8, count),
                    np.full(count, 6.0)], axis=1)
    return SimpleNamespace(cylinders=cyl, boxes=np.zeros((0, 7)), spheres=np.zeros((0, 4)))


def bench(n_uav: int, duration_s: float) -> dict:
    log = synthetic_log(n_uav, duration_s)
    field = obstacles()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        paths = plots.write_plots(log, Path(tmp), obstacles=field, start=np.array([0.0, 0.0, 2.0]),
                                  goal=np.array([4.0 * duration_s, 0.0, 2.0]), timings=(timings := {}))
        total = time.perf_counter() - t0
    return {"n_uav": n_uav, "samples": int(log.count), "total_s": round(total, 2),
            "per_png_s": {k: round(v, 2) for k, v in timings.items()}, "pngs": [p.name for p in paths]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[5, 50, 200], help="swarm sizes")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated flight, s (100 Hz log)")
    ap.add_argument("--out", type=Path, default=Path("bench/plots.json"))
    args = ap.parse_args(argv)
    rows = []
    for n in args.n:
        row = bench(n, args.duration)
        rows.append(row)
        per = "  ".join(f"{k} {v:5.2f}" for k, v in row["per_png_s"].items())
        print(f"N = {n:4d}  ({row['samples']} samples)  total {row['total_s']:6.2f} s   {per}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"duration_s": args.duration, "python": platform.python_version(),
                                    "results": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
