"""docs/planner.md section 8's per-scenario table, generated: every shipped scenario, improved
planner, seed 0 and seeds 0-9, flown now, with the commit it was flown at.

    python scripts/doc_tables.py --jobs 2            # flies, rewrites the generated block in docs/planner.md
    python scripts/doc_tables.py --seeds 0 --print   # quicker: seed 0 only, printed, no file written

The block lies between `<!-- BEGIN generated:scenarios -->` and `<!-- END generated:scenarios -->`;
the prose around it is hand-written. tests/test_doc_tables.py re-flies seed 0 of two rows and fails
when the table is older than the code by more than the tolerances it states.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from results_tables import replace_blocks  # noqa: E402  (scripts/results_tables.py)

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "planner.md"
BLOCK = "scenarios"
# what tests/test_doc_tables.py allows between the table and a flight of the code now
TOLERANCE = {"time_to_goal_s": 0.3, "min_obstacle_clearance_m": 0.03, "min_inter_uav_distance_m": 0.03}


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True).stdout.strip()


def commit_label() -> str:
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no", "--", "swarm_mj", "controllers", "models",
                      "scenarios"))
    return _git("rev-parse", "--short=7", "HEAD") + (" plus uncommitted changes" if dirty else "")


def fly(scenarios: list[str], seeds: str, jobs: int) -> list[dict]:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "swarm_mj.cli", "sweep", *scenarios, "--seeds", seeds, "--planners", "improved",
               "--jobs", str(jobs), "--quiet", "--out", tmp]
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        subprocess.run(cmd, check=False, env=env, cwd=ROOT)
        return [json.loads(line) for line in (Path(tmp) / "runs.jsonl").read_text().splitlines() if line.strip()]


def _f(v, nd: int = 2) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def table(records: list[dict], scenarios: list[str]) -> str:
    head = ("| scenario | seed 0 | clearance (m) | min inter-UAV (m) | formation err RMS (m) | time (s) | break / re-form (s) "
            "| seeds: reached | contacts | worst clearance (m) | worst min inter-UAV (m) | mean ferr RMS (m) | mean time (s) |")
    rows = [head, "|" + "---|" * 13]
    for name in scenarios:
        rs = [r for r in records if r["scenario"] == name and r.get("error") is None]
        if not rs:
            rows.append(f"| {name} | error | " + "- | " * 11 + "|")
            continue
        r0 = min(rs, key=lambda r: r["seed"])
        reached = [r for r in rs if r["status"] == "reached"]
        clear = [r["min_obstacle_clearance_m"] for r in rs if r["min_obstacle_clearance_m"] is not None]
        times = [r["time_to_goal_s"] for r in reached]
        rows.append(" | ".join([
            f"| {name}", r0["status"] + ("" if r0["seed"] == 0 else f" (seed {r0['seed']})"),
            _f(r0["min_obstacle_clearance_m"], 3), _f(r0["min_inter_uav_distance_m"], 3),
            _f(r0["formation_error_rms_m"], 3), _f(r0["time_to_goal_s"]),
            f"{_f(r0['formation_break_t_s'], 1)} / {_f(r0['formation_reform_t_s'], 1)}",
            f"{len(reached)} / {len(rs)}", str(sum(r["contacts"] for r in rs)),
            _f(min(clear), 3) if clear else "-", _f(min(r["min_inter_uav_distance_m"] for r in rs), 3),
            _f(sum(r["formation_error_rms_m"] for r in rs) / len(rs), 3),
            _f(sum(times) / len(times)) if times else "-"]) + " |")
    return "\n".join(rows)


def block(records: list[dict], scenarios: list[str], seeds: str, wall_s: float) -> str:
    tol = ", ".join(f"{k} {v:g}" for k, v in TOLERANCE.items())
    return (f"Flown at commit {commit_label()} on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} by "
            f"`python scripts/doc_tables.py --seeds {seeds}` ({len(records)} flights, {wall_s:.0f} s); "
            f"tests/test_doc_tables.py re-flies seed 0 of open_field and target_behind_obstacle and fails when "
            f"this table differs from the code by more than {tol} (s, m).\n\n" + table(records, scenarios))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--print", action="store_true", help="print the block instead of writing docs/planner.md")
    args = ap.parse_args()
    scenarios = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    t0 = time.perf_counter()
    records = fly(scenarios, args.seeds, args.jobs)
    body = block(records, scenarios, args.seeds, time.perf_counter() - t0)
    if args.print:
        print(body)
    else:
        DOC.write_text(replace_blocks(DOC.read_text(), {BLOCK: body}))
        print(f"wrote the {BLOCK} block of {DOC.relative_to(ROOT)} ({len(records)} flights)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
