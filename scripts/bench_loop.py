"""Closed-loop speed of one scenario, in one process: the "loop" section of `swarm-mj bench` for any scenario.

    python scripts/bench_loop.py [--scenario target_behind_obstacle] [--repeat 3] [--out bench/loop.json]

Rows (best of --repeat, same model): raw mj_step, controller only (compiled and NumPy engines), the
full closed loop (compiled and NumPy), and the full loop without the planner's own time; per-step
costs of physics, controller, planner and the rest. `swarm-mj bench` runs this and everything else
(scaling, rendering, campaigns, start-up); docs/PERFORMANCE.md has the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from swarm_mj.benchmark.bench import print_tables  # noqa: E402
from swarm_mj.benchmark.bench_cases import loop_rows  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="target_behind_obstacle")
    ap.add_argument("--planner", default="improved")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("bench/loop.json"))
    args = ap.parse_args(argv)
    row = loop_rows(args.scenario, args.repeat, 5.0, planner=args.planner)
    print_tables({"loop": [row]})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(row, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
