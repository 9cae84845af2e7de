"""Safety and smoothness of seeded flights: one table row per scenario, seeds pooled.

    python scripts/safety_report.py                                  # every shipped scenario, seeds 0-9, 2 jobs
    python scripts/safety_report.py --scenario target_behind_obstacle u_trap --seeds 0-9
    python scripts/safety_report.py --scenario u_trap --set route=0 --json runs/safety_noroute.json

Per scenario (over the seeds): attainment, runs with contacts, completion time (mean / worst of the
reached runs), rotor saturation, least obstacle clearance and least inter-UAV separation during the
flight (samples with t > 0.5 s, UAV centres), and a verdict against the project's limits (reached,
0 contacts, clearance >= 0.5 m, separation >= 1.0 m).

Rotor saturation: a UAV-sample (one UAV at one 100 Hz log sample) is saturated when any of its four
rotor thrust commands (`rotor_cmd`) is at 0 or at the rotor maximum (13 N for the X2), within 1 mN;
the percentage is over every UAV-sample of the flight (t > 0.5 s). Reported as the mean over the
seeds and the worst seed.

`--set KEY=VALUE` (repeatable) overrides the scenario's [planner] table, as `prepare(planner_params=)`:
`--set route=false --set jerk_limit=false --set reform_guard=false` flies the planner without this
project's trap and smoothness stages (the "before" of docs/planner.md's numbers).
Each run is a closed-loop MuJoCo flight in a worker process (spawned, MUJOCO_GL=egl).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from campaign import parse_seeds  # noqa: E402

FLIGHT_AFTER_S = 0.5  # s, separations and clearances count from here (not the start layout)
SAT_TOL_N = 1e-3  # N, a command within this of 0 or of the maximum counts as saturated
CLEARANCE_MIN_M = 0.5
SEPARATION_MIN_M = 1.0


def flight_quality(log, field, thrust_max: float) -> dict:
    """Saturation %, least clearance and least separation (t > FLIGHT_AFTER_S) of one run's log."""
    import numpy as np

    from swarm_mj.run.metrics import pair_distances

    k = log.t > FLIGHT_AFTER_S
    cmd = log.rotor_cmd[k]
    sat = ((cmd <= SAT_TOL_N) | (cmd >= thrust_max - SAT_TOL_N)).any(axis=-1)  # (T, n)
    pos = log.pos[k]
    clear = float(field.min_distance(pos.reshape(-1, 3)).min()) if field.count and len(pos) else float("inf")
    sep = float(pair_distances(pos).min()) if pos.shape[1] > 1 and len(pos) else float("inf")
    return {"saturation_pct": round(100.0 * float(sat.mean()) if sat.size else 0.0, 3),
            "flight_clearance_m": round(clear, 4), "flight_separation_m": round(sep, 4)}


def run_one(job: tuple) -> dict:
    """Fly one (scenario, planner, seed, params) job -> a few metrics plus `flight_quality`."""
    scenario, planner, seed, params = job
    os.environ.setdefault("MUJOCO_GL", "egl")
    from swarm_mj.run.runner import fly, metrics_of, prepare

    p = prepare(scenario, planner=planner, seed=seed, planner_params=dict(params))
    r = fly(p)
    m = metrics_of(p, r)
    keep = ("scenario", "planner", "seed", "status", "time_to_goal_s", "contacts", "min_obstacle_clearance_m",
            "min_inter_uav_distance_m", "path_length_ratio", "wall_time_s")
    return {k: m[k] for k in keep} | flight_quality(r.log, p.layout.field, p.airframe.vehicle.thrust_max)


def _worker_init() -> None:
    os.environ["MUJOCO_GL"] = "egl"


def run_all(work: list[tuple], jobs: int, init=_worker_init, quiet: bool = False) -> list[dict]:
    """Every job through a spawned process pool (or in-process for jobs = 1), in order."""
    runs: list[dict] = []
    if jobs > 1:
        with mp.get_context("spawn").Pool(jobs, initializer=init) as pool:
            for m in pool.imap(run_one, work):
                runs.append(m)
                if not quiet:
                    _progress(m)
    else:
        init()
        for job in work:
            runs.append(run_one(job))
            if not quiet:
                _progress(runs[-1])
    return runs


def _progress(m: dict) -> None:
    print(f"  {m['scenario']:<24} seed {m['seed']:>2}: {m['status']:<8} t={m['time_to_goal_s']} "
          f"sat={m['saturation_pct']:.2f}% clear={m['flight_clearance_m']:.3f} sep={m['flight_separation_m']:.3f}",
          flush=True)


def summarise(runs: list[dict]) -> dict:
    """One scenario's runs -> the table row's numbers."""
    reached = [r["time_to_goal_s"] for r in runs if r["status"] == "reached"]
    sat = [r["saturation_pct"] for r in runs]
    row = {
        "runs": len(runs),
        "reached": len(reached),
        "runs_with_contacts": sum(1 for r in runs if r["contacts"]),
        "time_mean_s": round(sum(reached) / len(reached), 3) if reached else None,
        "time_worst_s": max(reached) if reached else None,
        "saturation_mean_pct": round(sum(sat) / len(sat), 3),
        "saturation_worst_pct": max(sat),
        "clearance_min_m": min(r["flight_clearance_m"] for r in runs),
        "separation_min_m": min(r["flight_separation_m"] for r in runs),
    }
    row["ok"] = (row["reached"] == row["runs"] and row["runs_with_contacts"] == 0
                 and row["clearance_min_m"] >= CLEARANCE_MIN_M and row["separation_min_m"] >= SEPARATION_MIN_M)
    return row


def table(rows: dict[str, dict]) -> str:
    head = ("scenario", "reached", "contacts", "time mean/worst (s)", "saturation mean/worst (%)",
            "min clearance (m)", "min separation (m)", "ok")
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    f = lambda x, fmt: "-" if x is None else format(x, fmt)  # noqa: E731
    for name, r in rows.items():
        clear = "-" if r["clearance_min_m"] == float("inf") else f(r["clearance_min_m"], ".3f")
        lines.append(f"| {name} | {r['reached']}/{r['runs']} | {r['runs_with_contacts']} | "
                     f"{f(r['time_mean_s'], '.2f')} / {f(r['time_worst_s'], '.2f')} | "
                     f"{r['saturation_mean_pct']:.2f} / {r['saturation_worst_pct']:.2f} | {clear} | "
                     f"{r['separation_min_m']:.3f} | {'yes' if r['ok'] else 'NO'} |")
    return "\n".join(lines)


def parse_set(items: list[str]) -> dict[str, float | bool | str]:
    """KEY=VALUE items -> [planner] overrides: true/false -> bool, numbers -> float, else the text."""
    out: dict[str, float | bool | str] = {}
    for it in items:
        key, sep, val = it.partition("=")
        if not sep:
            raise argparse.ArgumentTypeError(f"--set wants KEY=VALUE, got {it!r}")
        val = val.strip()
        if val.lower() in ("true", "false"):
            out[key.strip()] = val.lower() == "true"
            continue
        try:
            out[key.strip()] = float(val)
        except ValueError:
            out[key.strip()] = val
    return out


def main(argv: list[str] | None = None, init=_worker_init) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", nargs="+", default=None, help="names or paths (default: every shipped scenario)")
    ap.add_argument("--planner", default="improved")
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-9"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="[planner] override")
    ap.add_argument("--json", type=Path, default=None, help="write every run and the table rows here")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    try:
        params = parse_set(a.set)
    except argparse.ArgumentTypeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.scenario is None:
        from swarm_mj.scenario import list_scenarios

        a.scenario = [s.name for s in list_scenarios()]
    work = [(sc, a.planner, s, tuple(sorted(params.items()))) for sc in a.scenario for s in a.seeds]
    t0 = time.perf_counter()
    runs = run_all(work, a.jobs, init=init, quiet=a.quiet)
    rows = {sc: summarise([r for r in runs if r["scenario"] == Path(sc).stem]) for sc in a.scenario}
    rows = {Path(k).stem: v for k, v in rows.items()}
    print(f"\nplanner {a.planner}, seeds {a.seeds[0]}-{a.seeds[-1]}, overrides {params or 'none'}, "
          f"{time.perf_counter() - t0:.0f} s wall")
    print(table(rows))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"planner": a.planner, "seeds": a.seeds, "overrides": params,
                                      "rows": rows, "runs": runs}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
