"""The swarm task both swarm environments share: a scenario flown tick by tick on velocity commands.

One step is one planner tick (50 Hz): each UAV's velocity setpoint (m/s, world frame, clipped to
`max_speed_mps`, by default the planner's cruise speed: the scenario's, capped to the airframe's)
becomes the flight controller's setpoint (the scenario's or `controller`'s, the cascade by default;
position = where the UAV is now, velocity = the command, no acceleration, the scenario's heading), and `Simulation.step` flies it to the next tick
with the same engine, contacts, faults, metrics and log as `swarm-mj run`. The reward per UAV
(docs/envs.md):

    r_i = w_progress * (d_i before - d_i after)                 d_i: distance to its goal slot, m
          - w_separation * sum_j max(0, L_safe - |p_i - p_j|) / L_safe
          - w_clearance * max(0, O_safe - c_i) / O_safe         c_i: its nearest obstacle surface, m
          - w_contact * (touches of UAV i that started this step)
          + w_arrival * (the swarm reached the goal this step)

with L_safe and O_safe the planner's safe distances (1.0 m and 0.5 m). The episode terminates on a
contact, divergence or arrival and is truncated at the scenario's duration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_mj.controllers.planning.planner_config import L_SAFE_M, OBSTACLE_SAFE_M
from swarm_mj.controllers.protocols import Setpoints
from swarm_mj.envs.observe import Observer
from swarm_mj.run.runner import Prepared, prepare
from swarm_mj.scenario import Scenario, load_scenario
from swarm_mj.names import RunStatus


@dataclass(frozen=True)
class RewardWeights:
    progress: float = 1.0  # per m of progress to the goal slot
    separation: float = 1.0  # per unit of relative intrusion below L_safe, per neighbour
    clearance: float = 1.0  # per unit of relative intrusion below O_safe
    contact: float = 10.0  # per touch that starts
    arrival: float = 10.0  # once, when the swarm reaches the goal


class SwarmTask:
    """The scenario, the simulation of the current seed, the observer and the reward."""

    def __init__(self, scenario, *, max_speed_mps: float | None = None, n_obstacles: int = 3,
                 sensing_range_m: float = 10.0, reward_weights: RewardWeights = RewardWeights(), variant: str | None = None,
                 engine: str = "compiled", duration_s: float | None = None, airframe: str | None = None,
                 controller: str | None = None) -> None:
        self.source = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.variant, self.engine, self.duration_s = variant, engine, duration_s
        self.airframe, self.controller = airframe, controller
        self.weights, self.n_obstacles, self.sensing_range_m = reward_weights, n_obstacles, sensing_range_m
        self.prepared: Prepared | None = None
        self._load(None)
        self.sim = self.prepared.sim
        sc = self.prepared.scenario
        self.n = sc.swarm.n_uav
        # default: the planner's cruise speed, the scenario's capped to the airframe's (docs/airframes.md)
        self.max_speed = float(max_speed_mps if max_speed_mps is not None else self.prepared.planner_config.cruise_speed)
        self.agents = [f"uav{i + 1}" for i in range(self.n)]

    # -- episodes ---------------------------------------------------------------------------------
    def _load(self, seed: int | None) -> None:
        """The scenario resolved for `seed` (None: its own); the model and simulation are built again
        only when this seed's world differs (`runner.same_world`: e.g. random obstacles)."""
        p = prepare(self.source, seed=seed, duration_s=self.duration_s, variant=self.variant, engine=self.engine,
                    reuse=self.prepared, airframe=self.airframe, controller=self.controller)
        self.prepared = p
        sw = p.scenario.swarm
        self.observer = Observer(p.layout.field, p.layout.goal_slots, np.asarray(sw.parents), self.n_obstacles,
                                 self.sensing_range_m)
        self.command = Setpoints.zeros(sw.n_uav, overlays=True)
        self.command.slots[:] = p.layout.goal_slots
        self.goal_slots = p.layout.goal_slots
        self.command.yaw_sp[:] = p.layout.heading
        self.geom_uav = dict(zip(p.sim.contact_tracker.geom_names, p.sim.contact_tracker.geom_uav))

    def reset(self, seed: int) -> dict[str, np.ndarray]:
        """A new episode of the scenario at layout seed `seed`: the observation parts."""
        self._load(seed)
        sim = self.sim = self.prepared.sim
        sim.begin(self.prepared.duration_s, reached=sim.flight["reached"])
        self.status: str | None = None
        parts = self.observe()
        self._measure()
        return parts

    def observe(self) -> dict[str, np.ndarray]:
        s = self.sim
        return self.observer.observe(s.pos, s.vel, s.quat, s.omega)

    def _measure(self) -> None:
        """Each UAV's goal distance `dist` (n,) and the centre distances `gap` (n, n; inf on the diagonal)."""
        pos = self.sim.pos
        self.dist = np.sqrt(np.einsum("ij,ij->i", self.goal_slots - pos, self.goal_slots - pos))
        d = pos[:, None, :] - pos[None, :, :]
        self.gap = np.sqrt(np.einsum("ijk,ijk->ij", d, d))
        np.fill_diagonal(self.gap, np.inf)

    # -- one step -------------------------------------------------------------------------------------
    def step(self, velocities: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, dict]:
        """Fly (n, 3) velocity setpoints for one planner tick -> (observation parts, reward per UAV, info)."""
        sim, cmd = self.sim, self.command
        np.clip(np.asarray(velocities, float).reshape(self.n, 3), -self.max_speed, self.max_speed, out=cmd.vel_sp)
        cmd.pos_sp[:] = sim.state.pos
        contacts = sim.episode.contacts
        before = len(contacts)
        self.status = sim.step(cmd)
        new = contacts[before:]
        parts = self.observe()
        dist_before = self.dist
        self._measure()
        return parts, self._reward(dist_before, new), self.info(new)

    def _reward(self, dist_before: np.ndarray, new_contacts) -> np.ndarray:
        w = self.weights
        r = w.progress * (dist_before - self.dist)
        r -= w.separation * (np.maximum(0.0, L_SAFE_M - self.gap) / L_SAFE_M).sum(axis=1)
        r -= w.clearance * np.maximum(0.0, OBSTACLE_SAFE_M - self.observer.clearance) / OBSTACLE_SAFE_M
        for c in new_contacts:
            for name in (c.a, c.b):
                u = self.geom_uav.get(name, -1)
                if u >= 0:
                    r[u] -= w.contact
        if self.status == RunStatus.REACHED:
            r += w.arrival
        return r

    @property
    def terminated(self) -> bool:
        return self.status in (RunStatus.REACHED, RunStatus.COLLISION, RunStatus.DIVERGED)

    @property
    def truncated(self) -> bool:
        return self.status == RunStatus.TIMEOUT

    def info(self, new_contacts=()) -> dict:
        """t (s), status ("flying" or the flight's), contacts so far, the touches that started this step,
        the closest pair's centre distance and the closest obstacle surface now (m), each UAV's goal
        distance (m), the layout seed."""
        sim = self.sim
        return {"t": float(sim.data.time), "status": self.status or "flying",
                "contacts": len(sim.episode.contacts), "new_contacts": [(c.a, c.b) for c in new_contacts],
                "separation_m": float(self.gap.min()), "clearance_m": float(self.observer.clearance.min()),
                "goal_distance_m": self.dist.copy(), "seed": self.prepared.seed}


def env_setup(scenario, observation: str, render_mode: str | None, width: int, height: int, camera: str,
              **task_kwargs) -> tuple[SwarmTask, bool, object]:
    """What both swarm environments make from their arguments: (task, flat observation?, frame renderer
    or None); task_kwargs are `SwarmTask`'s (max_speed_mps, n_obstacles, sensing_range_m,
    reward_weights, variant, engine, duration_s, airframe, controller)."""
    if observation not in ("dict", "flat"):
        raise ValueError(f"observation = {observation!r}: 'dict' or 'flat'")
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode = {render_mode!r}: None or 'rgb_array'")
    frames = None
    if render_mode == "rgb_array":
        from swarm_mj.envs.frames import FrameRenderer

        frames = FrameRenderer(width, height, camera)
    return SwarmTask(scenario, **task_kwargs), observation == "flat", frames
