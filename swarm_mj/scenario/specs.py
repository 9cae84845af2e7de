"""The scenario as data: frozen dataclasses, what a file says once it is validated (docs/scenarios.md).

`swarm_mj.scenario.parse` builds them from a file's tables, `swarm_mj.scenario.layout.resolve` turns
a `Scenario` and a seed into a `Layout`. Units are SI (m, s, m/s); the world frame is x east, y north,
z up, ground at z = 0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from swarm_mj.controllers.planning.formation import PAPER_TREE
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.limits import RANGES
from swarm_mj.loop.sensor_noise import SensorNoise
# the obstacle specs are the shapes' own (swarm_mj.shapes: one module per shape)
from swarm_mj.shapes import (RANDOM_SHAPES, SHAPES, BoxSpec, CylinderSpec, ObstacleSpec,  # noqa: F401
                             SphereSpec, field_rows, order_by_kind)

MIN_DURATION_S = RANGES["duration_s"].lo  # a run is at least a few planner ticks
MAX_DURATION_S = RANGES["duration_s"].hi  # a run's log is allocated up front: about 40 MB an hour for five UAVs
UAV_RADIUS_M = 0.4  # least clearance of a UAV centre from any obstacle surface or the ground
DEFAULT_FORMATION: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0),
    (-1.0, 1.0, 0.0),
    (-1.0, -1.0, 0.0),
    (-2.0, 2.0, 0.0),
    (-2.0, -2.0, 0.0),
)
DEFAULT_PARENTS: tuple[int, ...] = PAPER_TREE  # the paper's tree for the default V


# ---------------------------------------------------------------------------------------------
# Dataclasses
@dataclass(frozen=True)
class RandomObstaclesSpec:
    """A random field drawn from the run's seed (see `resolve`)."""

    count: int
    shape: str  # "cylinder" or "box"
    region: tuple[tuple[float, float], tuple[float, float]]  # ((xmin, ymin), (xmax, ymax)) of centres, m
    radius: tuple[float, float]  # uniform range, m (boxes: half-extent range in x and y)
    height: float  # m (boxes: full height; they stand on the ground)
    min_gap_m: float  # least gap between obstacle footprints
    keep_clear_m: float  # least distance from any start or goal slot to an obstacle surface


@dataclass(frozen=True)
class SwarmSpec:
    start: tuple[float, float, float]  # leader start, m
    goal: tuple[float, float, float]  # leader goal, m
    formation: tuple[tuple[float, float, float], ...]  # (n, 3) offsets in the formation frame, m
    parents: tuple[int, ...]  # (n,) parent UAV number (1-based), 0 for the leader
    start_jitter_m: float
    goal_tolerance_m: float
    cruise_speed_mps: float

    @property
    def n_uav(self) -> int:
        return len(self.formation)

    @property
    def heading(self) -> float:
        """Formation heading, rad: the direction from start to goal on the ground plane."""
        return math.atan2(self.goal[1] - self.start[1], self.goal[0] - self.start[0])


@dataclass(frozen=True)
class FaultSpec:
    """From t_s on, rotor `rotor` of UAV `uav` (1-based) gives `efficiency` times its commanded thrust."""

    uav: int
    rotor: str  # "fl", "fr", "rl" or "rr"
    t_s: float
    efficiency: float  # 0 (rotor lost) .. 1 (healthy)


ROTOR_NAMES = ("fl", "fr", "rl", "rr")


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration_s: float
    seed: int
    swarm: SwarmSpec
    obstacles: tuple[ObstacleSpec, ...]  # explicit obstacles, named obstacle_00, obstacle_01, ...
    random_obstacles: RandomObstaclesSpec | None
    planner_kind: str  # "improved" (default) or "traditional"
    planner_params: tuple[tuple[str, object], ...]  # the other keys of [planner], raw, in file order
    path: Path | None
    wind_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [environment] steady wind, world frame, m/s
    sensor_noise: SensorNoise = SensorNoise()  # [sensors] estimate errors seen by the flight software
    faults: tuple[FaultSpec, ...] = ()  # [[faults]] motor faults, in time order
    randomize: Any = None  # [randomize]: per-seed map ranges (swarm_mj.scenario.randomize.RandomizeSpec)
    controller: str | None = None  # [controller] kind: a built-in or plug-in name (None: cascade)
    airframe: str = "x2"  # [airframe] model: a shipped model's name, or the resolved path of a parameter file
    # the tables and keys as read (the file's TOML, or from_dict's dict): swarm_mj.run.resolved writes the
    # scenario as flown from it into the run folder
    source: Any = dataclasses.field(default=None, compare=False, repr=False)
    turbulence: Any = None  # [environment] turbulence (swarm_mj.loop.disturbances.TurbulenceSpec)
    mismatch: Any = None  # [mismatch] (swarm_mj.loop.disturbances.MismatchSpec)
    comms: Any = None  # [comms] (swarm_mj.loop.disturbances.CommsSpec)

    @classmethod
    def from_dict(cls, data: dict, origin: str = "scenario dict") -> "Scenario":
        """A scenario built in Python: the TOML file's tables and keys as a dict, with the same checks."""
        from swarm_mj.scenario.load import scenario_from_dict  # the parser builds Scenarios: imported when called

        return scenario_from_dict(data, origin)


@dataclass(frozen=True, eq=False)  # eq=False: holds arrays
class Layout:
    """A scenario resolved for one seed."""

    scenario: Scenario
    seed: int
    # Explicit first, then the random ones, stably grouped by kind (cylinders, boxes, spheres) so
    # that obstacles[j] is column j of `field` (ObstacleField stores kinds in that order).
    obstacles: tuple[ObstacleSpec, ...]
    field: ObstacleField  # same order; names = the specs' names
    start_positions: np.ndarray  # (n, 3) m, hover start of each UAV (slot at start + jitter)
    goal_slots: np.ndarray  # (n, 3) m, each UAV's formation slot at the goal
    heading: float  # rad



def obstacle_field(obstacles: tuple[ObstacleSpec, ...] | list[ObstacleSpec]) -> ObstacleField:
    """The `ObstacleField` of `obstacles` (names = the specs' names).

    ObstacleField stores columns by kind (cylinders, boxes, spheres); pass specs through
    `order_by_kind` first if column j must be obstacles[j] (`resolve` does).
    """
    ordered = order_by_kind(obstacles)
    rows = field_rows(ordered)
    tables = {m.FIELD_TABLE: np.array(rows[m.FIELD_TABLE], dtype=np.float64).reshape(-1, m.FIELD_WIDTH)
              for m in SHAPES.values()}
    return ObstacleField(**tables, names=tuple(o.name for o in ordered))
