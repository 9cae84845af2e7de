"""The bench's "video in a full run" row: the main job's video, timed inside a real run.

    python -m swarm_mj.benchmark.bench_video [--scenario target_behind_obstacle] [--repeat 3] [--duration S] [--out F]

Flies the scenario as `swarm-mj run` does (same planner, seed, 640x480 at 30 fps, overview camera,
overlays, status line, end hold), then writes its video with the run's own code
(`outputs.write_run_video`) `--repeat` times, alternating the pipelined writer with the serial one
(`render.PIPELINED`) so both see the same machine load; reports the fastest of each: frames, seconds,
fps and where the time went (`render.FrameTimes`). Run as its own process: it must choose the GL
backend before MuJoCo is imported.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path


def video_rows(scenario: str, repeat: int, duration_s: float | None) -> dict:
    from swarm_mj.run import outputs, runner
    from swarm_mj.video import render

    prep = runner.prepare(scenario, duration_s=duration_s)
    result = runner.fly(prep)
    spec = outputs.OutputSpec()
    best: dict[str, dict] = {}
    loads = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            for mode in ("pipelined", "serial"):
                render.PIPELINED = mode == "pipelined"
                times = render.FrameTimes()
                t0 = time.perf_counter()
                path = outputs.write_run_video(prep, result, Path(tmp), spec, times=times)
                wall = time.perf_counter() - t0
                loads.append(os.getloadavg()[0])
                row = {"frames": times.frames, "seconds": round(wall, 3), "fps": round(times.frames / wall, 1),
                       "mp4_bytes": path.stat().st_size, "split_s": times.as_dict()}
                if mode not in best or row["seconds"] < best[mode]["seconds"]:
                    best[mode] = row
    render.PIPELINED = True
    w, h = spec.size
    return {"command": f"swarm-mj run {scenario}" + (f" --duration {duration_s}" if duration_s else "")
            + " (its video part)", "width": w, "height": h, "fps": spec.fps, "repeat": repeat,
            "load_avg_1min": [round(x, 2) for x in loads], "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
            **best}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="target_behind_obstacle")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--duration", type=float, default=None, help="simulated-time limit, s (default: the scenario's)")
    parser.add_argument("--out", type=Path, default=None, help="write the JSON here (default: print it)")
    args = parser.parse_args(argv)
    from swarm_mj.video import gl

    gl.select_backend(None)
    gl.check_rendering()
    report = video_rows(args.scenario, args.repeat, args.duration)
    text = json.dumps(report, indent=2) + "\n"
    if args.out:
        args.out.write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
