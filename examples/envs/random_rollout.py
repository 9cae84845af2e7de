"""A random policy in the Gymnasium and PettingZoo environments: the loop every RL user starts from.

    python examples/envs/random_rollout.py [--scenario open_field] [--seed 0] [--steps 100]

Samples actions from the action spaces of `swarm_mj/Swarm-v0` (one agent, the whole swarm), of the
PettingZoo parallel environment (one agent per UAV) and of `swarm_mj/RotorControl-v0` (one UAV,
rotor commands), and prints each rollout's steps, return and how it ended.
"""

from __future__ import annotations

import argparse

import gymnasium

import swarm_mj.envs


def rollout(env, seed: int, steps: int) -> str:
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    total = 0.0
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total += reward
        if terminated or truncated:
            break
    return f"steps {k + 1}, return {total:.2f}, status {info['status']} at t = {info['t']:.2f} s"


def rollout_parallel(env, seed: int, steps: int) -> str:
    obs, infos = env.reset(seed=seed)
    total, k = 0.0, 0
    for k in range(steps):
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        total += sum(rewards.values())
        if not env.agents:
            break
    info = next(iter(infos.values()))
    return f"steps {k + 1}, return {total:.2f} (all agents), status {info['status']} at t = {info['t']:.2f} s"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="open_field")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args()
    swarm = gymnasium.make("swarm_mj/Swarm-v0", scenario=args.scenario)
    print(f"Swarm-v0 {args.scenario}: {rollout(swarm, args.seed, args.steps)}")
    swarm.close()
    par = swarm_mj.envs.parallel_env(scenario=args.scenario)
    par.reset(seed=args.seed)
    for a in par.possible_agents:
        par.action_space(a).seed(args.seed)
    print(f"parallel_env {args.scenario}: {rollout_parallel(par, args.seed, args.steps)}")
    par.close()
    rotor = gymnasium.make("swarm_mj/RotorControl-v0")
    print(f"RotorControl-v0: {rollout(rotor, args.seed, args.steps)}")
    rotor.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
