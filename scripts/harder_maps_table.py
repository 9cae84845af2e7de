"""The "harder maps" table of docs/RESULTS.md from a `swarm-mj sweep`'s runs.jsonl.

    python scripts/harder_maps_table.py RUNS_JSONL [RUNS_JSONL ...]

Per scenario: runs, reached, runs with contacts, the failures by cause (scripts/failure_frames.py's
`cause`: collision, trap, deadlock, timeout) with their seeds, the least obstacle clearance and
inter-UAV separation in flight (t > the flight window's start) over all runs, and the completion
time (mean / worst) of the reached runs. Prints markdown.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from failure_frames import cause  # noqa: E402


def main() -> None:
    rows = defaultdict(list)
    for p in sys.argv[1:]:
        for line in Path(p).read_text().splitlines():
            m = json.loads(line)
            rows[m["scenario"]].append(m)
    print("| family | runs | reached | runs with contacts | failures by cause (seeds) | least clearance (m) "
          "| least separation (m) | time, reached (mean / worst, s) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, ms in rows.items():
        ms.sort(key=lambda m: m["seed"])
        ok = [m for m in ms if m["status"] == "reached"]
        by = defaultdict(list)
        for m in ms:
            if m["status"] != "reached":
                by[cause(m)].append(m["seed"])
        fails = "; ".join(f"{c} {len(s)} ({', '.join(map(str, s))})" for c, s in sorted(by.items())) or "none"
        clear = [m["min_obstacle_clearance_m"] for m in ms if m["min_obstacle_clearance_m"] is not None]
        sep = [m["min_inter_uav_distance_flight_m"] for m in ms]
        t = [m["time_to_goal_s"] for m in ok]
        tt = f"{sum(t) / len(t):.1f} / {max(t):.1f}" if t else "-"
        print(f"| {name} | {len(ms)} | {len(ok)} | {sum(m['contacts'] > 0 for m in ms)} | {fails} "
              f"| {min(clear):.2f} | {min(sep):.2f} | {tt} |")


if __name__ == "__main__":
    main()
