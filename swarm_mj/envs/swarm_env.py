"""`swarm_mj/Swarm-v0`: one agent commands the whole swarm (docs/envs.md).

    import gymnasium, swarm_mj.envs
    env = gymnasium.make("swarm_mj/Swarm-v0", scenario="dense_gap")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Action: (n, 3) float32 velocity setpoints, m/s, world frame, in [-max_speed_mps, max_speed_mps]
(default: the planner's cruise speed, the scenario's capped to the airframe's), one per UAV, held
for one planner tick (1/50 s) while the flight controller flies them. Observation:
`swarm_mj.envs.observe` for every UAV, a Dict of (n, ...) parts or, with ``observation="flat"``,
one (n, D) Box. Reward: the sum over UAVs of `swarm_mj.envs.task`'s.
`reset(seed=s)` flies the scenario's layout for seed s (random obstacles, start jitter: the same map
as ``swarm-mj run SCENARIO --seed s``); without a seed, the layout seed is drawn from the
environment's own generator.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from swarm_mj.envs.task import env_setup

MAX_SEED = 2**31 - 1


class SwarmEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, scenario="target_behind_obstacle", *, observation: str = "dict",
                 render_mode: str | None = None, width: int = 640, height: int = 480, camera: str = "overview",
                 **task_options) -> None:
        """task_options: max_speed_mps, n_obstacles, sensing_range_m, reward_weights, variant, engine,
        duration_s, airframe, controller (`swarm_mj.envs.task.SwarmTask`; docs/envs.md)."""
        self.task, self.flat, self._frames = env_setup(scenario, observation, render_mode, width, height, camera,
                                                       **task_options)
        self.render_mode = render_mode
        n, v = self.task.n, self.task.max_speed
        self.action_space = spaces.Box(-v, v, (n, 3), np.float32)
        self.observation_space = self.task.observer.swarm_space(self.flat)

    def _obs(self, parts):
        return self.task.observer.flatten(parts) if self.flat else parts

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        layout_seed = seed if seed is not None else int(self.np_random.integers(0, MAX_SEED))
        parts = self.task.reset(layout_seed)
        return self._obs(parts), self.task.info()

    def step(self, action):
        parts, reward, info = self.task.step(action)
        return self._obs(parts), float(reward.sum()), self.task.terminated, self.task.truncated, info

    def render(self):
        if self._frames is None:
            return None
        return self._frames.render(self.task.sim.model, self.task.sim.data, self.task.prepared.layout.start_positions,
                                   self.task.prepared.layout.goal_slots)

    def close(self) -> None:
        if self._frames is not None:
            self._frames.close()
