"""The built-in APF planner as a policy of the Gymnasium environment: it reaches the goal through `env.step`.

    python examples/envs/apf_policy.py [--scenario target_behind_obstacle] [--seed 0] [--video out.mp4]

The policy reads only the observation (each UAV's own position and velocity) and returns the
planner's velocity setpoints as the action (m/s, one per UAV), plus a pull back onto the planner's
own reference position; the environment's cascade flies them. Prints one line per episode.
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np

import swarm_mj.envs  # noqa: F401 - registers swarm_mj/Swarm-v0

PULL_PER_S = 1.0  # 1/s: velocity added per m between the planner's reference position and the UAV


def apf_policy(env):
    """A policy closure around the planner of the environment's current episode."""
    task = env.unwrapped.task
    planner = task.prepared.planner
    planner.reset(task.sim.pos.copy())  # the episode's start (reset already flew nothing)
    dt = 1.0 / env.metadata["render_fps"]

    def act(obs, k: int) -> np.ndarray:
        own = obs["own"].astype(np.float64)
        pos, vel = own[:, 0:3], own[:, 3:6]
        sp = planner.step(k * dt, pos, vel)
        return (sp.vel_sp + PULL_PER_S * (sp.pos_sp - pos)).astype(np.float32)

    return act


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="target_behind_obstacle")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None, help="episode time limit, s (default: the scenario's)")
    ap.add_argument("--video", default=None, help="write the episode's rgb_array frames to this .mp4")
    args = ap.parse_args()
    env = gymnasium.make("swarm_mj/Swarm-v0", scenario=args.scenario, duration_s=args.duration,
                         render_mode="rgb_array" if args.video else None)
    obs, info = env.reset(seed=args.seed)
    act = apf_policy(env)
    frames, total, k = [], 0.0, 0
    sep, clear = info["separation_m"], info["clearance_m"]
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs, k))
        total += reward
        k += 1
        sep, clear = min(sep, info["separation_m"]), min(clear, info["clearance_m"])
        if args.video and k % 2 == 0:  # 25 fps
            frames.append(env.render())
        if terminated or truncated:
            break
    print(f"{args.scenario} seed {args.seed}: {info['status']} at t = {info['t']:.2f} s, steps {k}, "
          f"return {total:.1f}, contacts {info['contacts']}, min separation {sep:.2f} m, min clearance {clear:.2f} m")
    if args.video:
        import mediapy

        mediapy.write_video(args.video, frames, fps=25)
    env.close()
    return 0 if info["status"] in ("reached", "timeout") and info["contacts"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
