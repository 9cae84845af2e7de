"""A frame of the moment for every failed run of a sweep: re-fly it, render its last instant.

    python scripts/failure_frames.py RUNS_JSONL SCENARIO_DIR OUT_DIR [--size 480x360]

For each row of a `swarm-mj sweep`'s runs.jsonl whose status is not "reached", the run is flown
again (same scenario file, planner, variant and seed: the same flight, bit for bit) and the
overview camera's frame at its end (the contact, or the timeout) is written to
OUT_DIR/<scenario>-seed<k>.png, with the run's status in the corner. Prints one line per frame:
scenario, seed, status, cause (see `cause`), end reason.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

FPS = 10  # frames per simulated second rendered on the way to the last one (the camera path needs them)


def cause(m: dict) -> str:
    """collision; trap (timeout, the leader > 2 m from the goal); deadlock (the leader at the goal,
    a follower not at its slot); timeout (anything else that ran out of time)."""
    if m["status"] == "collision":
        return "collision"
    if m["status"] != "timeout":
        return m["status"]
    if (m.get("final_goal_distance_m") or 0.0) > 2.0:
        return "trap"
    if (m.get("formation_error_final_m") or 0.0) > 0.5:
        return "deadlock"
    return "timeout"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs")
    ap.add_argument("scenarios", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--size", default="480x360")
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.split("x"))
    from swarm_mj.run import runner
    from swarm_mj.video.annotate import RunEvents
    from swarm_mj.video.overlays import OverlayData
    from swarm_mj.video.render import Footage, VideoSpec, iter_frames
    import mediapy

    a.out.mkdir(parents=True, exist_ok=True)
    for line in Path(a.runs).read_text().splitlines():
        m = json.loads(line)
        if m.get("status") == "reached":
            continue
        p = runner.prepare(a.scenarios / f"{m['scenario']}.toml", planner=m["planner"], seed=m["seed"],
                           variant=m.get("variant") or "engineered")
        r = runner.fly(p)
        spec = VideoSpec(fps=FPS, width=w, height=h, camera="overview", hold_s=0.1)  # the held last frame carries the final status
        frame = None
        for frame in iter_frames(Footage(p.model, r.log.trimmed(), spec, OverlayData(goal=np.asarray(p.scenario.swarm.goal, float)),
                                         text=f"{m['scenario']} seed {m['seed']}", events=RunEvents.from_result(r))):
            pass
        path = a.out / f"{m['scenario']}-seed{m['seed']}.png"
        mediapy.write_image(path, frame)
        print(m["scenario"], m["seed"], m["status"], cause(m), m.get("end_reason"), path)


if __name__ == "__main__":
    main()
