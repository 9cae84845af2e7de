"""Per-tick cost of SwarmPlanner.step, in microseconds: a table and a JSON file.

    python scripts/bench_planner.py [--ticks 2000] [--out bench/planner.json]

Each case runs twice, back to back: the NumPy reference of every stage (``compiled=False``) and the
numba kernels (the default). Cases: 5 UAVs (the paper's V) with 0 and 20 cylinders, both planners; and 100 UAVs (a 10 x 10 grid,
all following the leader) with 50 cylinders. The planner flies a kinematic stand-in of the vehicle
(first-order lag toward pos_sp with vel_sp feed-forward, tau = 0.1 s, as tests/test_planner.py)
from the start toward a goal 40 m away through the obstacle band, so the measured ticks include
repulsion, stop limits, the break detector and the trap detector in their usual proportions.
Virtual-target placement (rare, a few ms) is counted in the mean and reported separately as the
worst tick. The cost is measured with time.perf_counter_ns around each step; the table shows the
median, mean and 99th percentile over the ticks after a 100-tick warm-up.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from swarm_mj.controllers.planning.obstacles import ObstacleField  # noqa: E402
from swarm_mj.controllers.planning.planner import FormationSpec, SwarmPlanner  # noqa: E402
from swarm_mj.controllers.planning.planner_config import PlannerConfig  # noqa: E402

V_OFFSETS = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]], float)
DT = 0.02
TAU = 0.1


def forest(k: int, seed: int = 0, ymax: float = 10.0) -> ObstacleField:
    """k random cylinders in x 8..32, |y| < ymax, at least 2 m apart (centre spacing), radius 0.3-0.8 m."""
    rng = np.random.default_rng(seed)
    pts: list[np.ndarray] = []
    while len(pts) < k:
        c = np.array([rng.uniform(8, 32), rng.uniform(-ymax, ymax), rng.uniform(0.3, 0.8)])
        if all(np.hypot(*(c[:2] - q[:2])) > c[2] + q[2] + 2.0 for q in pts):
            pts.append(c)
    cyl = np.array([[p[0], p[1], p[2], 6.0] for p in pts]) if k else np.zeros((0, 4))
    return ObstacleField(cyl, np.zeros((0, 7)), np.zeros((0, 4)), tuple(f"c{i}" for i in range(k)))


def grid_formation(n_side: int) -> tuple[np.ndarray, np.ndarray]:
    """A square grid of n_side^2 UAVs, 1.5 m spacing, the leader at the front centre; all-to-leader."""
    xs, ys = np.meshgrid(-1.5 * np.arange(n_side), 1.5 * (np.arange(n_side) - n_side // 2), indexing="ij")
    off = np.c_[xs.ravel(), ys.ravel(), np.zeros(n_side * n_side)]
    lead = int(np.argmin(np.abs(off[:, 0]) + np.abs(off[:, 1])))
    off = np.vstack([off[lead], np.delete(off, lead, axis=0)])
    off -= off[0]
    parents = np.array([0] + [1] * (len(off) - 1))
    return off, parents


def bench(kind: str, offsets: np.ndarray, parents: np.ndarray, field: ObstacleField, ticks: int,
          compiled: bool = True) -> dict:
    start, goal = np.array([0.0, 0.0, 2.0]), np.array([40.0, 0.0, 2.0])
    spec = FormationSpec(offsets, parents, start, goal, 0.5)
    planner = SwarmPlanner(PlannerConfig(kind=kind), spec, field, DT, compiled=compiled)
    pos = start + offsets
    vel = np.zeros_like(pos)
    planner.reset(pos)
    times = np.zeros(ticks)
    for k in range(ticks):
        t0 = time.perf_counter_ns()
        out = planner.step(k * DT, pos, vel)
        times[k] = (time.perf_counter_ns() - t0) * 1e-3
        for _ in range(4):
            vel = out.vel_sp + (out.pos_sp - pos) / TAU
            pos = pos + vel * (DT / 4)
    w = times[100:]
    return {
        "planner": kind,
        "path": "compiled" if compiled else "numpy",
        "n_uav": len(offsets),
        "n_obstacles": field.count,
        "ticks": int(len(w)),
        "median_us": round(float(np.median(w)), 1),
        "mean_us": round(float(w.mean()), 1),
        "p99_us": round(float(np.percentile(w, 99)), 1),
        "max_us": round(float(w.max()), 1),
        "virtual_target_events": len(planner.vt_events),
        "leader_final_x_m": round(float(pos[0, 0]), 2),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="SwarmPlanner per-tick cost")
    ap.add_argument("--ticks", type=int, default=2000, help="ticks per case (50 Hz: 2000 = 40 s)")
    ap.add_argument("--out", type=Path, default=Path("bench/planner.json"))
    a = ap.parse_args(argv)
    parents5 = np.array([0, 1, 1, 2, 3])
    g_off, g_par = grid_formation(10)
    cases = [
        (kind, V_OFFSETS, parents5, forest(k)) for kind in ("traditional", "improved") for k in (0, 20)
    ] + [(kind, g_off, g_par, forest(50, ymax=25.0)) for kind in ("traditional", "improved")]
    rows = [bench(kind, off, par, f, a.ticks, compiled) for kind, off, par, f in cases
            for compiled in (False, True)]  # the two paths of each case back to back
    print(f"{'planner':<12} {'path':<9} {'UAVs':>5} {'obst':>5} {'median us':>10} {'mean us':>9} {'p99 us':>8} {'max us':>8} {'VT':>4}")
    for r in rows:
        print(f"{r['planner']:<12} {r['path']:<9} {r['n_uav']:>5} {r['n_obstacles']:>5} {r['median_us']:>10} {r['mean_us']:>9} "
              f"{r['p99_us']:>8} {r['max_us']:>8} {r['virtual_target_events']:>4}")
    res = {"python": platform.python_version(), "numpy": np.__version__, "machine": platform.machine(),
           "cpu_count": os.cpu_count(), "dt_s": DT, "results": rows}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
