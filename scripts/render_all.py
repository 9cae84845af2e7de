"""Render every shipped scenario with both planners: one run folder each (video, plots, metrics).

    python scripts/render_all.py [--seed 0] [--out runs/all] [--planners improved traditional] [--jobs 1]

Each run is `swarm-mj run SCENARIO --planner P --seed N --out OUT/SCENARIO-P --quiet`, so the folders
are exactly what users get. Prints a summary table at the end; exit status 0 when every run finished
(a planner failing a scenario is a result, not an error).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/all"))
    ap.add_argument("--planners", nargs="+", default=["improved", "traditional"])
    ap.add_argument("--jobs", type=int, default=1, help="runs at once (each is one process)")
    ap.add_argument("--scenarios", nargs="*", default=None, help="default: every shipped scenario")
    args = ap.parse_args(argv)
    from swarm_mj.scenario import list_scenarios

    names = args.scenarios or [s.name for s in list_scenarios()]
    jobs = [(n, p) for n in names for p in args.planners]

    def one(job: tuple[str, str]) -> tuple[str, str, int, dict]:
        name, planner = job
        out = args.out / f"{name}-{planner}"
        r = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "run", name, "--planner", planner,
                            "--seed", str(args.seed), "--out", str(out), "--quiet"], capture_output=True, text=True)
        m = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").exists() else {}
        if r.returncode == 2:
            print(r.stderr, file=sys.stderr)
        return name, planner, r.returncode, m

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(one, jobs))
    print(f"{'scenario':<24}{'planner':<13}{'status':<11}{'t [s]':>7}{'clear [m]':>11}{'sep [m]':>9}")
    bad = 0
    for name, planner, code, m in results:
        bad += code == 2 or not m
        print(f"{name:<24}{planner:<13}{m.get('status', 'error'):<11}{m.get('sim_time_s') or 0:>7.1f}"
              f"{m.get('min_obstacle_clearance_m') or float('nan'):>11.2f}{m.get('min_inter_uav_distance_m') or 0:>9.2f}")
    print(f"videos in {args.out}/*/video.mp4")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
