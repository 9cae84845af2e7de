"""`swarm_mj.envs.parallel_env(scenario=...)`: a PettingZoo `ParallelEnv`, one agent per UAV (docs/envs.md).

    from swarm_mj.envs import parallel_env
    env = parallel_env(scenario="dense_gap")
    obs, infos = env.reset(seed=0)
    obs, rewards, terminations, truncations, infos = env.step({a: env.action_space(a).sample() for a in env.agents})

Agents "uav1".."uavN". Each observes its own part of `swarm_mj.envs.observe` (a Dict, or with
``observation="flat"`` one Box) and commands its own velocity setpoint (3,) m/s; its reward is
`swarm_mj.envs.task`'s r_i. The swarm flies as one: a contact, divergence or the arrival ends the
episode for every agent (all leave `agents` together), and so does the time limit.
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from swarm_mj.envs.task import env_setup

MAX_SEED = 2**31 - 1


class SwarmParallelEnv(ParallelEnv):
    metadata = {"render_modes": ["rgb_array"], "name": "swarm_mj_v0", "render_fps": 50}

    def __init__(self, scenario="target_behind_obstacle", *, observation: str = "dict",
                 render_mode: str | None = None, width: int = 640, height: int = 480, camera: str = "overview",
                 **task_options) -> None:
        """task_options: max_speed_mps, n_obstacles, sensing_range_m, reward_weights, variant, engine,
        duration_s, airframe, controller (`swarm_mj.envs.task.SwarmTask`; docs/envs.md)."""
        self.task, self.flat, self._frames = env_setup(scenario, observation, render_mode, width, height, camera,
                                                       **task_options)
        self.render_mode = render_mode
        self.possible_agents = list(self.task.agents)
        self.agents: list[str] = []
        self._obs_space = self.task.observer.agent_space(self.flat)
        v = self.task.max_speed
        self._act_space = spaces.Box(-v, v, (3,), np.float32)
        self._rng = np.random.default_rng()

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Space:
        return self._act_space

    def _split(self, parts: dict[str, np.ndarray]) -> dict[str, object]:
        if self.flat:
            flat = self.task.observer.flatten(parts)
            return {a: flat[i] for i, a in enumerate(self.possible_agents)}
        return {a: {k: v[i] for k, v in parts.items()} for i, a in enumerate(self.possible_agents)}

    def _infos(self, info: dict) -> dict[str, dict]:
        return {a: dict(info, goal_distance_m=float(info["goal_distance_m"][i])) for i, a in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            layout_seed = seed
        else:
            layout_seed = int(self._rng.integers(0, MAX_SEED))
        parts = self.task.reset(layout_seed)
        self.agents = list(self.possible_agents)
        return self._split(parts), self._infos(self.task.info())

    def step(self, actions: dict[str, np.ndarray]):
        v = np.zeros((self.task.n, 3))
        for i, a in enumerate(self.possible_agents):
            if a in actions:
                v[i] = actions[a]
        parts, reward, info = self.task.step(v)
        term, trunc = self.task.terminated, self.task.truncated
        agents = self.possible_agents
        out = (self._split(parts), {a: float(reward[i]) for i, a in enumerate(agents)},
               {a: term for a in agents}, {a: trunc for a in agents}, self._infos(info))
        if term or trunc:
            self.agents = []
        return out

    def render(self):
        if self._frames is None:
            return None
        sim, layout = self.task.sim, self.task.prepared.layout
        return self._frames.render(sim.model, sim.data, layout.start_positions, layout.goal_slots)

    def close(self) -> None:
        if self._frames is not None:
            self._frames.close()

