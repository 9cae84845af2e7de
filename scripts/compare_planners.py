"""Side-by-side video of the traditional and improved planners on one scenario (the paper's Figure 16).

    python scripts/compare_planners.py [--scenario target_behind_obstacle] [--seed 0] [--out runs/compare]

Flies the scenario with both planners (no video in the loop), then replays both logs frame by
frame and writes `compare.mp4` (traditional left, improved right), the two runs' metrics and plots.
Both panes have the same camera: `--camera area` (default) is one fixed view that holds the start,
the goal, both runs' paths and the obstacles; overview/chase/top follow both swarms together. Each
pane's status line says what is true at that frame; the shorter run holds its last frame, with its
outcome, until the longer one ends.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from swarm_mj.video import gl  # noqa: E402

gl.select_backend()

from swarm_mj.video import camera  # noqa: E402

from swarm_mj.run import runner
from swarm_mj.video.annotate import RunEvents  # noqa: E402
from swarm_mj.run.outputs import title_of  # noqa: E402
from swarm_mj.video.overlays import OverlayData  # noqa: E402
from swarm_mj.plot.plots import write_plots  # noqa: E402
from swarm_mj.video.render import Footage, VideoSpec, iter_frames, write_mp4  # noqa: E402
from swarm_mj.video.samples import frame_samples, interp_rows  # noqa: E402

PLANNERS = ("traditional", "improved")


def shared_camera(runs: list, spec: VideoSpec, kind: str) -> camera.CameraPath:
    """One camera path for both panes: fixed over the whole task area, or following both swarms."""
    model = runs[0][0].model
    samples = [interp_rows(r.log.pos[: r.log.count], frame_samples(r.log, spec.fps)) for _, r, _ in runs]
    frames = max(len(s) for s in samples)
    held = [np.concatenate([s, np.repeat(s[-1:], frames - len(s), 0)]) for s in samples]  # (F, n, 3) each
    if kind == "area":
        sc = runs[0][0].scenario
        start, goal = np.asarray(sc.swarm.start, float), np.asarray(sc.swarm.goal, float)
        travel = goal - start
        points = np.concatenate([start[None], goal[None], *(h.reshape(-1, 3) for h in held),
                                 camera.obstacle_points(model)])
        return camera.area_camera(model, points, frames, spec.width, spec.height,
                                  float(np.arctan2(travel[1], travel[0])))
    return camera.plan(model, np.concatenate(held, axis=1), kind, spec.fps, spec.width, spec.height,
                       spec.smoothing_s)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="target_behind_obstacle")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None, help="simulated-time limit, s")
    ap.add_argument("--camera", default="area", choices=("area", "overview", "chase", "top"),
                    help="area: one fixed view of start, goal, paths and obstacles (default)")
    ap.add_argument("--size", default="480x480", help="size of each half, WxH")
    ap.add_argument("--fps", type=int, default=30)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))
    gl.check_rendering()
    out = args.out or Path("runs") / f"compare-{args.scenario}-seed{args.seed}"
    out.mkdir(parents=True, exist_ok=True)

    runs = []
    for kind in PLANNERS:
        p = runner.prepare(args.scenario, planner=kind, seed=args.seed, duration_s=args.duration)
        r = runner.fly(p)
        m = runner.metrics_of(p, r)
        runner.write_json_atomic(out / f"metrics_{kind}.json", m)
        write_plots(r.log, out / kind, obstacles=p.layout.field, start=p.scenario.swarm.start,
                    goal=p.scenario.swarm.goal, d_collision=2 * p.airframe.radius, title=title_of(p, r),
                    contacts=[(c.t, c.a, c.b) for c in r.contacts])
        runs.append((p, r, m))
        print(f"{kind:<12} {m['status']:<9} goal distance {m['final_goal_distance_m']} m, "
              f"t = {m['sim_time_s']} s, min clearance {m['min_obstacle_clearance_m']} m, "
              f"min inter-UAV {m['min_inter_uav_distance_m']} m")

    spec = VideoSpec(fps=args.fps, width=w, height=h, camera="overview" if args.camera == "area" else args.camera)
    path = shared_camera(runs, spec, args.camera)
    streams = [iter_frames(Footage(p.model, r.log, spec, OverlayData(goal=np.asarray(p.scenario.swarm.goal, float),
                                                                     trail_seconds=None, trail_segments=80),
                                   text=f"{p.planner_config.kind} {p.planner_config.variant}",
                                   events=RunEvents.from_result(r), camera_path=path))
               for p, r, _ in runs]

    def side_by_side():
        last = [np.zeros((h, w, 3), np.uint8) for _ in streams]
        frame = np.zeros((h, 2 * w, 3), np.uint8)
        live = [True, True]
        while True:
            for i, s in enumerate(streams):
                if live[i]:
                    try:
                        last[i] = next(s).copy()
                    except StopIteration:
                        live[i] = False
            if not any(live):
                return
            frame[:, :w], frame[:, w:] = last
            yield frame

    n = write_mp4(out / "compare.mp4", side_by_side(), h, 2 * w, args.fps)
    print(f"camera: {args.camera}, the same in both panes")
    print(f"wrote {out / 'compare.mp4'} ({n} frames, {n / args.fps:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
