"""Whole-process wall time of `swarm-mj run open_field --no-video` against its flight's own wall time.

Each variant is a source tree (a checkout: its `swarm_mj` is imported through PYTHONPATH) and extra
arguments; the variants run interleaved, `--repeat` times each, so a busy machine slows them alike.
Prints the best and the median per variant, with the load average. Numba's cache must be warm (run
each tree once first, or `swarm-mj warm`).

    python scripts/bench_startup.py --repeat 7                                    # this tree, plots and --no-plots
    python scripts/bench_startup.py --variant before=/tmp/old --variant after=.   # two checkouts
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(tree: Path, extra: list[str]) -> tuple[float, float]:
    """(process wall s, flight wall s) of one run."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(tree), MUJOCO_GL="egl")
        cmd = [sys.executable, "-m", "swarm_mj.cli", "run", "open_field", "--no-video", "--out", tmp, *extra]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tree)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} in {tree}: exit {p.returncode}\n{p.stderr[-2000:]}")
        return wall, json.loads((Path(tmp) / "metrics.json").read_text())["wall_time_s"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", action="append", default=[],
                    help="NAME=TREE[:extra,args] (default: this tree with plots, and with --no-plots)")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    here = Path(__file__).resolve().parents[1]
    specs = a.variant or [f"plots={here}", f"no-plots={here}:--no-plots"]
    variants = []
    for spec in specs:
        name, _, rest = spec.partition("=")
        tree, _, extra = rest.partition(":")
        variants.append((name, Path(tree).resolve(), [x for x in extra.split(",") if x]))
    rows: dict[str, list[tuple[float, float]]] = {name: [] for name, _, _ in variants}
    for _ in range(a.repeat):
        for name, tree, extra in variants:
            rows[name].append(run_once(tree, extra))
    print(f"swarm-mj run open_field --no-video, {a.repeat} interleaved runs each, load average "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    for name, r in rows.items():
        best = min(r)
        print(f"  {name:<12} best {best[0]:.2f} s (its flight {best[1]:.2f} s, the rest {best[0] - best[1]:.2f} s)"
              f"  median {statistics.median(w for w, _ in r):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
