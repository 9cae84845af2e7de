"""Markdown tables of a `swarm-mj bench` report, for docs/PERFORMANCE.md.

    swarm-mj bench --out bench/bench.json
    python scripts/perf_tables.py bench/bench.json > /tmp/tables.md

Prints one table per section the report holds, with the machine line (date, load average) on top,
so that the numbers in the docs are the report's, copied by no hand.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

LOOP_ROWS = [("raw", "raw `mj_step` (Python loop, hover thrust, contacts on)"),
             ("raw_moving", "raw `mj_step`, the same hover moving at 1 mm/s"),
             ("raw_flight", "raw `mj_step` from the flight's own logged states"),
             ("ctrl", "controller only, compiled"), ("ctrl_numpy", "controller only, NumPy"),
             ("full", "**full closed loop, compiled**"),
             ("full_per_tick", "full loop, compiled, the planner a Python call per tick"),
             ("no_planner", "the same without the planner's own time"),
             ("full_numpy", "full closed loop, NumPy (loop and planner)")]


def loop_tables(rows: list[dict]) -> list[str]:
    out = []
    for r in rows:
        out += [f"| {r['scenario']} ({r['n_uav']} UAVs, {r['n_obstacles']} obstacles) | steps/s | × real time | / raw |",
                "|---|---|---|---|"]
        for key, label in LOOP_ROWS:
            if key in r["rows"]:
                v = r["rows"][key]
                out.append(f"| {label} | {v['steps_per_s']:,} | {v['realtime_factor']} | {v['ratio_to_raw']:.2f} |")
        ps = r["per_step_us"]
        out += ["", f"Per 2 ms step: physics {ps['physics']:.1f} µs, controller {ps['controller']:.1f} µs, planner "
                f"{ps['planner']:.1f} µs ({r['planner_us_per_tick']} µs per 50 Hz tick), contact checks, logging and "
                f"the tick's Python {ps['contact_checks_logging_and_tick_overhead']:.1f} µs."]
        mv = r.get("ratio_to_raw_moving", {})
        if "full" in mv:
            out.append(f"Against raw `mj_step` in motion: the full closed loop {mv['full']:.2f}, the flight's own "
                       f"physics {mv.get('raw_flight', float('nan')):.2f}.")
        parts = r.get("runs", {}).get("at_rest_parts_us")
        if parts:
            rest, mov = parts["at_rest"], parts["moving"]
            out.append("MuJoCo from rest / moving at 1 mm/s, µs per call: " + ", ".join(
                f"`{k}` {rest[k]} / {mov[k]}" for k in rest) + ".")
        out.append("")
    return out


def planner_tables(p: dict) -> list[str]:
    out = ["| flight (replayed inputs) | NumPy stages, µs/tick | compiled, µs/tick | speed-up |", "|---|---|---|---|"]
    for r in p["replay"]:
        out.append(f"| {r['scenario']} ({r['n_uav']} UAVs, {r['n_obstacles']} obstacles) | {r['numpy_us_per_tick']} "
                   f"| {r['compiled_us_per_tick']} | {r['speedup']}× |")
    out += ["", "| UAVs | obstacles | median µs/tick | mean | p99 | median per UAV |", "|---|---|---|---|---|---|"]
    for r in p["scaling"]:
        out.append(f"| {r['n_uav']} | {r['n_obstacles']} | {r['median_us']} | {r['mean_us']} | {r['p99_us']} | "
                   f"{r['median_us'] / r['n_uav']:.2f} |")
    for k, f in p["fit"].items():
        out.append(f"\nFit, {k} obstacles: cost per UAV = {f['per_uav_us']['a']} + ({f['per_uav_us']['b_per_ln_n']}) "
                   f"ln n µs; end to end c ~ n^{f['exponent_p']}.")
    return out + [""]


def scaling_table(rows: list[dict], what: str) -> list[str]:
    out = [f"| {what} | obstacles | raw × real time | full × real time | full / raw | a Python tick / raw | "
           "that without planner / raw | planner µs / tick | transmission / raw physics | peak MB |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for s in rows:
        out.append(f"| {s['n_uav']} | {s['n_obstacles']} | {s['raw_realtime_factor']} | {s['full_realtime_factor']} | "
                   f"{s['ratio_full_to_raw']:.2f} | {s.get('per_tick_ratio_to_raw', float('nan')):.2f} | "
                   f"{s['no_planner_ratio_to_raw']:.2f} | {s['planner_us_per_tick']:,} | "
                   f"{100 * s.get('transmission_share_of_raw', 0):.0f} % | {s['peak_traced_mb']} |")
    return out + [""]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("report", type=Path)
    r = json.loads(ap.parse_args(argv).report.read_text())
    m = r.get("machine", {})
    lines = [f"Machine: {m.get('cpus')} CPUs, Python {m.get('python')}, MuJoCo {m.get('mujoco')}, numba {m.get('numba')}; "
             f"{m.get('date_utc')} UTC, 1-minute load average {m.get('load_avg_1min', 0):.1f}; bench wall "
             f"{r.get('bench_wall_s')} s.", ""]
    if "loop" in r:
        lines += loop_tables(r["loop"])
    if "planner" in r:
        lines += planner_tables(r["planner"])
    if "scaling_uavs" in r:
        lines += scaling_table(r["scaling_uavs"], "UAVs (grid)")
    if "scaling_obstacles" in r:
        lines += scaling_table(r["scaling_obstacles"], "UAVs (V)")
    for key in ("physics_options", "kernel", "log_memory", "render", "video", "campaign", "startup"):
        if key in r:
            lines.append(f"- `{key}`: `{json.dumps(r[key])}`")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
