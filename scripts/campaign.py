"""Seeded campaign: one scenario, one or more planners, many seeds; the paper's Table 2 per planner.

    python scripts/campaign.py --scenario target_behind_obstacle --planner improved traditional \
        --seeds 0-29 --jobs 2 --out runs/campaign.json

Each run is a closed-loop MuJoCo flight (`swarm_mj.runner`), in a worker process that sets
MUJOCO_GL=egl before importing anything that loads MuJoCo. Prints one table per campaign:

- target attainment rate: runs with status "reached";
- mean of the minimum UAV-obstacle distance (centre to surface) and of the minimum inter-UAV distance
  (centre to centre), over runs;
- effective path length: the leader's path length / the straight start-goal distance (the paper's
  "relative" value), mean over runs; for failed runs it is the path flown up to the end;
- average task completion time over the reached runs;
- and, beyond the paper: contacts, formation-error RMS, wall time.

Writes JSON: {"scenario", "planners", "seeds", "summary": {planner: {...}}, "runs": [metrics, ...]}.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path


def parse_seeds(text: str) -> list[int]:
    """'0-29' or '0,3,7' or '0-4,9' -> sorted unique list of seeds."""
    seeds: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            a, b = part.split("-", 1)
            lo, hi = int(a), int(b)
            if hi < lo:
                raise argparse.ArgumentTypeError(f"bad seed range {part!r}")
            seeds.update(range(lo, hi + 1))
        else:
            seeds.add(int(part))
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"seeds must be whole numbers >= 0, got {text!r}")
    return sorted(seeds)


def _worker_init() -> None:
    os.environ["MUJOCO_GL"] = "egl"


def run_one(job: tuple) -> dict:
    """Fly one (scenario, planner, seed, duration, parents) job; the metrics dict (+ a few extras)."""
    scenario, planner, seed, duration, parents = job
    os.environ.setdefault("MUJOCO_GL", "egl")
    import numpy as np

    from swarm_mj.runner import fly, metrics_of, prepare

    p = prepare(scenario, planner=planner, seed=seed, duration_s=duration, parents=parents)
    r = fly(p)
    m = metrics_of(p, r)
    log = r.log
    # the last 5 s of the leader: speed and spread (stall / oscillation diagnostics)
    last = log.t >= log.t[-1] - 5.0
    m["leader_last5s_mean_speed_mps"] = round(float(np.linalg.norm(log.vel[last, 0], axis=-1).mean()), 4)
    m["leader_last5s_spread_m"] = round(float(np.ptp(log.pos[last, 0], axis=0).max()), 4)
    m["parents"] = list(parents) if parents is not None else list(p.scenario.swarm.parents)
    return m


def _mean(vals: list) -> float | None:
    v = [x for x in vals if x is not None and math.isfinite(x)]
    return round(sum(v) / len(v), 4) if v else None


def summarise(runs: list[dict]) -> dict:
    """Table-2 style indices over a list of metrics dicts."""
    n = len(runs)
    reached = [r for r in runs if r["status"] == "reached"]
    return {
        "runs": n,
        "attainment_rate": round(len(reached) / n, 4) if n else None,
        "mean_min_obstacle_distance_m": _mean([r["min_obstacle_clearance_m"] for r in runs]),
        "mean_min_inter_uav_distance_m": _mean([r["min_inter_uav_distance_m"] for r in runs]),
        "worst_min_obstacle_distance_m": min(
            (r["min_obstacle_clearance_m"] for r in runs if r["min_obstacle_clearance_m"] is not None),
            default=None,
        ),
        "worst_min_inter_uav_distance_m": min(
            (r["min_inter_uav_distance_m"] for r in runs if r["min_inter_uav_distance_m"] is not None),
            default=None,
        ),
        "mean_path_length_ratio": _mean([r["path_length_ratio"] for r in runs]),
        "mean_completion_time_s": _mean([r["time_to_goal_s"] for r in reached]),
        "runs_with_contacts": sum(1 for r in runs if r["contacts"]),
        "mean_formation_error_rms_m": _mean([r["formation_error_rms_m"] for r in runs]),
        "mean_wall_time_s": _mean([r["wall_time_s"] for r in runs]),
        "statuses": {s: sum(1 for r in runs if r["status"] == s) for s in sorted({r["status"] for r in runs})},
    }


def _fmt(x: object, unit: str = "") -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.3g}{unit}" if abs(x) < 1000 else f"{x:.0f}{unit}"
    return f"{x}{unit}"


def table(summary: dict[str, dict]) -> str:
    """The paper's Table 2 layout: one row per index, one column per planner."""
    planners = list(summary)
    rows = [
        ("target attainment rate", lambda s: f"{100 * s['attainment_rate']:.0f} %"),
        ("mean of min UAV-obstacle distance", lambda s: _fmt(s["mean_min_obstacle_distance_m"], " m")),
        ("mean of min inter-UAV distance", lambda s: _fmt(s["mean_min_inter_uav_distance_m"], " m")),
        ("effective path length (relative)", lambda s: _fmt(s["mean_path_length_ratio"])),
        ("average task completion time", lambda s: _fmt(s["mean_completion_time_s"], " s")),
        ("worst min UAV-obstacle distance", lambda s: _fmt(s["worst_min_obstacle_distance_m"], " m")),
        ("worst min inter-UAV distance", lambda s: _fmt(s["worst_min_inter_uav_distance_m"], " m")),
        ("runs with contacts", lambda s: f"{s['runs_with_contacts']} / {s['runs']}"),
        ("mean formation error RMS", lambda s: _fmt(s["mean_formation_error_rms_m"], " m")),
        ("statuses", lambda s: ", ".join(f"{k} {v}" for k, v in s["statuses"].items())),
    ]
    w0 = max(len(r[0]) for r in rows)
    cells = [[f(summary[p]) for p in planners] for _, f in rows]
    ws = [max(len(p), *(len(c[i]) for c in cells)) for i, p in enumerate(planners)]
    out = [f"| {'index':<{w0}} | " + " | ".join(f"{p:<{w}}" for p, w in zip(planners, ws)) + " |",
           f"|{'-' * (w0 + 2)}|" + "|".join("-" * (w + 2) for w in ws) + "|"]
    for (name, _), c in zip(rows, cells):
        out.append(f"| {name:<{w0}} | " + " | ".join(f"{x:<{w}}" for x, w in zip(c, ws)) + " |")
    return "\n".join(out)


def run_campaign(scenario: str, planners: list[str], seeds: list[int], jobs: int = 1,
                 duration: float | None = None, parents: tuple[int, ...] | None = None,
                 quiet: bool = False) -> dict:
    """Run every (planner, seed) and return the JSON-ready result dict."""
    work = [(scenario, pl, s, duration, parents) for pl in planners for s in seeds]
    t0 = time.perf_counter()
    if jobs > 1:
        ctx = mp.get_context("spawn")  # fresh interpreters: MUJOCO_GL is set before MuJoCo loads
        with ctx.Pool(jobs, initializer=_worker_init) as pool:
            runs = []
            for m in pool.imap(run_one, work):
                runs.append(m)
                if not quiet:
                    _progress(m)
    else:
        _worker_init()
        runs = []
        for job in work:
            m = run_one(job)
            runs.append(m)
            if not quiet:
                _progress(m)
    summary = {pl: summarise([r for r in runs if r["planner"] == pl]) for pl in planners}
    return {
        "scenario": scenario,
        "planners": planners,
        "seeds": seeds,
        "duration_s": duration,
        "parents": list(parents) if parents else None,
        "wall_time_s": round(time.perf_counter() - t0, 2),
        "summary": summary,
        "runs": runs,
    }


def _progress(m: dict) -> None:
    print(f"  {m['planner']:<11} seed {m['seed']:>3}: {m['status']:<9} t={_fmt(m['time_to_goal_s'])} "
          f"clear={_fmt(m['min_obstacle_clearance_m'])} sep={_fmt(m['min_inter_uav_distance_m'])} "
          f"ferr={_fmt(m['formation_error_rms_m'])} goal_d={_fmt(m['final_goal_distance_m'])}", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", required=True, help="shipped scenario name or path to a .toml")
    ap.add_argument("--planner", nargs="+", default=["improved", "traditional"],
                    choices=["improved", "traditional"])
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-29"), help="e.g. 0-29 or 0,2,5")
    ap.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 1)))
    ap.add_argument("--duration", type=float, default=None, help="simulated-time limit, s (default: scenario's)")
    ap.add_argument("--parents", default=None, help="information topology, e.g. 0,1,1,1,1")
    ap.add_argument("--out", type=Path, default=Path("runs/campaign.json"))
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    parents = tuple(int(x) for x in a.parents.split(",")) if a.parents else None
    res = run_campaign(a.scenario, a.planner, a.seeds, max(1, a.jobs), a.duration, parents, a.quiet)
    res["command"] = "python scripts/campaign.py " + " ".join(sys.argv[1:] if argv is None else argv)
    print(f"\n{res['scenario']}: {len(a.seeds)} seeds ({a.seeds[0]}..{a.seeds[-1]}), {res['wall_time_s']} s wall")
    print(table(res["summary"]))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = a.out.with_name(f".{a.out.name}.tmp")
    tmp.write_text(json.dumps(res, indent=2) + "\n")
    os.replace(tmp, a.out)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
