"""A scenario resolved for one seed: `resolve(scenario, seed)` -> `Layout`.

The seed's `[randomize]` map drawn (swarm_mj.scenario.randomize), the random field placed
(swarm_mj.scenario.placement), the jittered start positions, the goal slots (moved off an obstacle
if need be) and the `ObstacleField` the planner and the metrics query.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_mj.controllers.planning.formation import (GOAL_SLOT_CLEARANCE_M, GOAL_SLOT_SPACING_M, fit_goal_slots,
                                           formation_slots)
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.errors import InputError
from swarm_mj.scenario import randomize
from swarm_mj.scenario.placement import place_random
from swarm_mj.scenario.specs import Layout, Scenario, obstacle_field, order_by_kind


def resolve(scenario: Scenario, seed: int | None = None) -> Layout:
    """Resolve `scenario` for `seed` (None: the scenario's seed): random field, jittered starts, slots.

    Random obstacles come from `default_rng(SeedSequence([seed, 0]))`, start jitter from the
    independent stream `SeedSequence([seed, 1])` (uniform on the horizontal disk of radius
    `start_jitter_m`; z unchanged). The same scenario and seed always give the same layout.
    """
    seed = scenario.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}", key="seed")
    seed = int(seed)

    scenario = randomize.apply(scenario, seed)  # this seed's map, if the file has [randomize]
    sw = scenario.swarm
    offsets = np.array(sw.formation, dtype=np.float64)
    heading = sw.heading
    start_slots = formation_slots(np.array(sw.start), offsets, heading)
    goal_slots = formation_slots(np.array(sw.goal), offsets, heading)

    obstacles = tuple(scenario.obstacles)
    if scenario.random_obstacles is not None and scenario.random_obstacles.count > 0:
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0]))
        obstacles += place_random(scenario, rng, np.vstack([start_slots, goal_slots]), seed)

    n = sw.n_uav
    starts = start_slots.copy()
    if sw.start_jitter_m > 0.0:
        rng_j = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        r = sw.start_jitter_m * np.sqrt(rng_j.uniform(size=n))
        th = rng_j.uniform(0.0, 2.0 * math.pi, size=n)
        starts[:, 0] += r * np.cos(th)
        starts[:, 1] += r * np.sin(th)
    starts.setflags(write=False)
    goal_slots.setflags(write=False)
    obstacles = order_by_kind(obstacles)  # so that field column j is obstacles[j]
    field = obstacle_field(obstacles)
    goal_slots = fit_goal(scenario, field, goal_slots, heading)
    return Layout(scenario, seed, obstacles, field, starts, goal_slots, heading)


def fit_goal(scenario: Scenario, field: ObstacleField, goal_slots: np.ndarray, heading: float) -> np.ndarray:
    """The goal formation with slots against an obstacle moved (formation.fit_goal_slots), or refused."""
    if not field.count:
        return goal_slots
    try:
        slots, moved = fit_goal_slots(goal_slots, heading, field.min_distance, GOAL_SLOT_CLEARANCE_M,
                                      GOAL_SLOT_SPACING_M)
    except ValueError as e:
        raise InputError(str(e), file=scenario.path, key="swarm.goal") from None
    if moved.any():
        slots = slots.copy()
        slots.setflags(write=False)
        return slots
    return goal_slots

