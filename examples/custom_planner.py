"""Fly your own planner: every UAV flies straight to its slot at the goal, at a steady speed.

    python examples/custom_planner.py [--scenario open_field] [--duration 40] [--out runs/straight]

A planner is any object with reset(pos) and step(t, pos, vel) -> Setpoints (docs/api.md). This one
knows nothing of obstacles: fly it where the route is clear (open_field, sparse_columns).

By name, from the repository's folder (`straight_line` builds one from the scenario, docs/api.md):

    swarm-mj run open_field --planner examples.custom_planner:straight_line --no-video
    swarm-mj sweep open_field --planners examples.custom_planner:straight_line,improved --seeds 0-1 --out runs/sl
"""

from __future__ import annotations

import argparse

import numpy as np

import swarm_mj


class StraightLinePlanner:
    """Translate the formation by `displacement` (goal - start) on a trapezoidal speed profile."""

    name = "straight_line"  # shown in metrics.json, the plots and the video

    def __init__(self, displacement, speed: float = 4.0, accel: float = 1.5) -> None:
        self.d = np.asarray(displacement, float)
        self.length = float(np.linalg.norm(self.d))
        self.u = self.d / self.length
        self.speed, self.accel = speed, accel

    def reset(self, pos: np.ndarray) -> None:
        self.p0 = pos.copy()  # (n, 3) m: where each UAV starts
        self.sp = swarm_mj.Setpoints.zeros(len(pos), overlays=False)
        self.sp.slots = self.p0 + self.d  # optional overlay: each UAV's target, drawn in the video
        self.sp.yaw_sp[:] = np.arctan2(self.u[1], self.u[0])

    def profile(self, t: float) -> tuple[float, float, float]:
        """Distance (m), speed (m/s) and acceleration (m/s^2) along the line at time t."""
        v, a, length = self.speed, self.accel, self.length
        t_ramp = v / a
        if length < v * t_ramp:  # too short to reach cruise: a triangle profile
            t_ramp = np.sqrt(length / a)
            v = a * t_ramp
        t_cruise = (length - v * t_ramp) / v
        if t < t_ramp:
            return 0.5 * a * t * t, a * t, a
        if t < t_ramp + t_cruise:
            return 0.5 * v * t_ramp + v * (t - t_ramp), v, 0.0
        tb = min(t - t_ramp - t_cruise, t_ramp)
        return 0.5 * v * t_ramp + v * t_cruise + v * tb - 0.5 * a * tb * tb, v - a * tb, -a if tb < t_ramp else 0.0

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> swarm_mj.Setpoints:
        s, v, a = self.profile(t)
        self.sp.pos_sp[:] = self.p0 + s * self.u
        self.sp.vel_sp[:] = v * self.u
        self.sp.acc_sp[:] = a * self.u
        return self.sp


def straight_line(scenario, speed: float = 4.0) -> StraightLinePlanner:
    """The plug-in factory: `--planner examples.custom_planner:straight_line` (or `[planner] kind = ...` in a
    scenario file, whose other [planner] keys, here `speed`, come in as keyword arguments)."""
    return StraightLinePlanner(np.subtract(scenario.swarm.goal, scenario.swarm.start), speed=speed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="open_field")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    ap.add_argument("--out", help="write the run folder here (plots and a video)")
    args = ap.parse_args()

    scenario = swarm_mj.load_scenario(args.scenario)
    planner = StraightLinePlanner(np.subtract(scenario.swarm.goal, scenario.swarm.start))
    run = swarm_mj.fly(scenario, planner=planner, controller="cascade", seed=0, duration_s=args.duration)
    m = run.metrics
    print(f"{m['scenario']} with {m['planner']}: {run.status} ({m['end_reason']}), contacts {m['contacts']}, "
          f"tracking RMS {m['tracking_error_rms_m']} m, least inter-UAV distance {m['min_inter_uav_distance_m']} m")
    if args.out:
        print("wrote", run.write(args.out, video=True, size=(480, 360)))


if __name__ == "__main__":
    main()
