"""Ablation of the engineered planner's additions: what each one buys, measured in closed loop.

    python scripts/ablation.py [--seeds 0-9] [--jobs 2] [--duration 30] [--out runs/ablation]
                               [--scenarios dense_gap,...] [--configs paper-traditional,...]

Configurations: the paper's traditional and improved planners as printed (`--variant paper`), the
engineered improved planner (the default), and the engineered improved planner minus each addition
in turn (that one switch set back to the paper's choice, everything else engineered); `--no-route`
flies every engineered configuration with the global route stage off (the local additions alone, as
they were measured before the route existed). Every run is
one closed-loop flight without video (a process pool of --jobs workers); runs end at the goal, at
the first contact, or at --duration. Results go to OUT/runs.jsonl (one line per run; the script
resumes from it) and OUT/ablation.md (the tables docs/planner.md quotes).

Per configuration: attainment (reached / runs), runs with a contact, the worst and mean minimum
obstacle clearance (centre to surface, whole run), the worst and mean minimum inter-UAV distance over
the flight window (metrics' `min_inter_uav_distance_flight_m`: from the moment the leader is 1 m from
its start to the end of the run, so the start layout is excluded), and the mean completion time of
the runs that reached.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SCENARIOS = ("dense_gap", "target_behind_obstacle", "goal_near_obstacles", "local_minimum", "random_forest")

# name -> (planner, variant, planner_params)
CONFIGS: dict[str, tuple[str, str, dict]] = {
    "paper-traditional": ("traditional", "paper", {}),
    "paper-improved": ("improved", "paper", {}),
    "engineered-improved": ("improved", "engineered", {}),
    "- obstacle margin (0 m)": ("improved", "engineered", {"obstacle_margin": 0.0}),
    "- bounded goal weight (literal Ge-Cui)": ("improved", "engineered", {"goal_weight_bounded": False}),
    "- phi_scale (phi = 10)": ("improved", "engineered", {"phi_scale": 1.0}),
    "- Khatib inter-UAV law (paper's cos l)": ("improved", "engineered", {"uav_repulsion": "paper"}),
    "- VT replaces (paper: adds)": ("improved", "engineered", {"vt_mode": "add"}),
    "- windowed trap detector (paper: |F| < 0.1)": ("improved", "engineered", {"trap_detector": "force"}),
    "- attraction saturation": ("improved", "engineered", {"attraction_saturation": False}),
    "- goal braking": ("improved", "engineered", {"goal_braking": False}),
    "- safety filter": ("improved", "engineered", {"safety_filter": False}),
    "- single file": ("improved", "engineered", {"single_file": False}),
    "- reference leash": ("improved", "engineered", {"leash_reference": False}),
    "- route stage": ("improved", "engineered", {"route": False}),
}


def parse_seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def run_one(job: tuple[str, str, int, float, bool]) -> dict:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from swarm_mj.run import runner

    scenario, config, seed, duration, no_route = job
    planner, variant, params = CONFIGS[config]
    if no_route and variant == "engineered":  # the local additions as the fall-back: no global route
        params = params | {"route": False}
    p = runner.prepare(scenario, planner=planner, variant=variant, seed=seed, duration_s=duration,
                       planner_params=params)
    r = runner.fly(p)
    m = runner.metrics_of(p, r)
    return {"scenario": scenario, "config": config, "seed": seed, "status": m["status"],
            "reached": m["reached_goal"], "time_s": m["time_to_goal_s"], "contacts": m["contacts"],
            "clearance_m": m["min_obstacle_clearance_m"], "separation_flight_m": m["min_inter_uav_distance_flight_m"],
            "vt_events": m["virtual_target_events"], "sim_time_s": m["sim_time_s"]}


def _fmt(v, nd=2) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def _cell(name: str) -> str:
    """A configuration name as a Markdown table cell (its | escaped)."""
    return name.replace("|", "\\|")


def summarize(rows: list[dict], configs: list[str], scenarios: list[str], seeds: list[int], command: str) -> str:
    def stats(sel: list[dict]) -> list[str]:
        n = len(sel)
        reached = [r for r in sel if r["reached"]]
        clear = [r["clearance_m"] for r in sel if r["clearance_m"] is not None]
        sep = [r["separation_flight_m"] for r in sel if r["separation_flight_m"] is not None]
        times = [r["time_s"] for r in reached if r["time_s"] is not None]
        return [f"{len(reached)}/{n}", str(sum(1 for r in sel if r["contacts"])),
                _fmt(min(clear) if clear else None), _fmt(sum(clear) / len(clear) if clear else None),
                _fmt(min(sep) if sep else None), _fmt(sum(sep) / len(sep) if sep else None),
                _fmt(sum(times) / len(times) if times else None, 1)]

    lines = [f"Command: `{command}`", "",
             f"Scenarios: {', '.join(scenarios)}; seeds {seeds[0]}-{seeds[-1]}.", "",
             "| configuration | reached | runs with contact | worst / mean clearance (m) | worst / mean flight separation (m) | mean time (s) |",
             "|---|---|---|---|---|---|"]
    for c in configs:
        sel = [r for r in rows if r["config"] == c]
        if not sel:
            continue
        s = stats(sel)
        lines.append(f"| {_cell(c)} | {s[0]} | {s[1]} | {s[2]} / {s[3]} | {s[4]} / {s[5]} | {s[6]} |")
    lines += ["", "Per scenario: reached, runs with contact, worst clearance (m), worst flight separation (m), mean time (s).", "",
              "| configuration | " + " | ".join(scenarios) + " |", "|---|" + "---|" * len(scenarios)]
    for c in configs:
        cells = []
        for sc in scenarios:
            sel = [r for r in rows if r["config"] == c and r["scenario"] == sc]
            if not sel:
                cells.append("")
                continue
            s = stats(sel)
            cells.append(f"{s[0]}, {s[1]}, {s[2]}, {s[4]}, {s[6]}")
        if any(cells):
            lines.append(f"| {_cell(c)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated-time limit per run, s")
    ap.add_argument("--out", type=Path, default=Path("runs/ablation"))
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--configs", default=",".join(CONFIGS), help="comma list of configuration names")
    ap.add_argument("--no-route", action="store_true",
                    help="fly every engineered configuration with route = false (the local additions alone)")
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    scenarios = args.scenarios.split(",")
    configs = [c for c in args.configs.split(",") if c]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        print(f"unknown configuration {unknown[0]!r}; choose from: {', '.join(CONFIGS)}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    log = args.out / "runs.jsonl"
    rows = [json.loads(x) for x in log.read_text().splitlines() if x.strip()] if log.exists() else []
    done = {(r["scenario"], r["config"], r["seed"]) for r in rows}
    jobs = [(sc, c, s, args.duration, args.no_route) for c in configs for sc in scenarios for s in seeds
            if (sc, c, s) not in done]
    print(f"{len(jobs)} runs to do ({len(done)} already in {log})", flush=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool, log.open("a") as f:
        futures = [pool.submit(run_one, j) for j in jobs]
        for k, fut in enumerate(as_completed(futures), 1):
            row = fut.result()
            rows.append(row)
            f.write(json.dumps(row) + "\n")
            f.flush()
            print(f"[{k}/{len(jobs)}] {row['config']} {row['scenario']} seed {row['seed']}: {row['status']}", flush=True)
    command = "python scripts/ablation.py " + " ".join(argv if argv is not None else sys.argv[1:])
    md = summarize(rows, configs, scenarios, seeds, command.strip())
    (args.out / "ablation.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
