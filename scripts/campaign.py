"""Seeded campaign: a thin wrapper over `swarm-mj sweep`, kept for old commands and imports.

    python scripts/campaign.py --scenario target_behind_obstacle --planner improved traditional \
        --seeds 0-29 --jobs 2 --out runs/campaign

is `swarm-mj sweep target_behind_obstacle --planners improved,traditional --seeds 0-29 --jobs 2
--out runs/campaign` (an --out ending in .json becomes the folder of that name without it), then
prints the folder's summary.md. `swarm-mj sweep --help` has every option; swarm_mj/campaign/sweep.py and
swarm_mj/campaign/summary.py are the code.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from swarm_mj.campaign.sweep import parse_seeds  # noqa: E402,F401  (re-exported: scripts import it from here)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", required=True, nargs="+", help="shipped scenario names or .toml paths")
    ap.add_argument("--planner", nargs="+", default=["improved", "traditional"], choices=["improved", "traditional"])
    ap.add_argument("--variant", nargs="+", default=None, help="planner variants, e.g. paper engineered")
    ap.add_argument("--seeds", default="0-29", help="e.g. 0-29 or 0,2,5")
    ap.add_argument("--jobs", type=int, default=max(1, os.cpu_count() or 1))
    ap.add_argument("--duration", type=float, default=None, help="simulated-time limit, s (default: scenario's)")
    ap.add_argument("--out", type=Path, default=Path("runs/campaign"))
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    out = a.out.with_suffix("") if a.out.suffix == ".json" else a.out
    args = ["sweep", *a.scenario, "--planners", ",".join(a.planner), "--seeds", a.seeds, "--jobs", str(a.jobs),
            "--out", str(out)]
    args += ["--variants", ",".join(a.variant)] if a.variant else []
    args += ["--duration", str(a.duration)] if a.duration is not None else []
    args += ["--quiet"] if a.quiet else []
    from swarm_mj.cli import main as cli_main

    rc = cli_main(args)
    if (out / "summary.md").exists() and rc in (0, 1):
        print((out / "summary.md").read_text())
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
