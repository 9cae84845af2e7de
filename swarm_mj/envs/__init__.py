"""Gymnasium and PettingZoo environments over the simulator (the optional ``[rl]`` extra; docs/envs.md).

    import gymnasium
    import swarm_mj.envs                      # registers the environments below

    env = gymnasium.make("swarm_mj/Swarm-v0", scenario="dense_gap")         # one agent, the whole swarm
    env = gymnasium.make("swarm_mj/RotorControl-v0", control_hz=100)       # one UAV, rotor thrusts
    env = swarm_mj.envs.parallel_env(scenario="dense_gap")                  # PettingZoo, one agent per UAV

Importing this package imports gymnasium (and `parallel_env` PettingZoo); ``import swarm_mj`` and the
command line import neither.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

ENVS = {"swarm_mj/Swarm-v0": "swarm_mj.envs.swarm_env:SwarmEnv",
        "swarm_mj/RotorControl-v0": "swarm_mj.envs.rotor_env:RotorControlEnv"}

for _id, _entry in ENVS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, disable_env_checker=False)


def parallel_env(**kwargs):
    """The PettingZoo `ParallelEnv` of a scenario, one agent per UAV (`swarm_mj.envs.parallel.SwarmParallelEnv`)."""
    from swarm_mj.envs.parallel import SwarmParallelEnv

    return SwarmParallelEnv(**kwargs)


__all__ = ["ENVS", "parallel_env"]
