"""Scenario files (TOML) loaded into validated, frozen dataclasses, and resolved per seed.

`load_scenario` parses and validates a file once, at the edge (docs/scenarios.md): every problem is
an `InputError` naming the file, the dotted key (`obstacles[2].radius`) and what is expected.
`resolve` turns a scenario and a seed into a `Layout`: the random obstacles drawn, the jittered start
positions, the goal slots and the `ObstacleField` the planner and metrics query.

The rooms of the package, each importing only those listed before it (tests/test_architecture.py;
`Scenario.from_dict` calls the loader when it is called):

- `specs`: the frozen dataclasses (`Scenario`, `SwarmSpec`, the obstacle specs, `Layout`, ...);
- `readers`: `Reader`, the checked readers every table's parser uses (type, range, file and key);
- `parse_swarm`, `parse_obstacles`, `parse_tables`: one parser per table;
- `geometry`: the rules across tables (slots clear of obstacles, ground and ceiling);
- `randomize`: `[randomize]`, per-seed map variations, parsed and drawn;
- `parse`: the dispatcher, top-level keys to a `Scenario`;
- `placement`: the random field of `[random_obstacles]`, placed for one seed;
- `layout`: `resolve`, a scenario and a seed to a `Layout`;
- `load`: `load_scenario`, `scenario_from_dict`, `list_scenarios`.

Units are SI (m, s, m/s); the world frame is x east, y north, z up, ground at z = 0.
"""

from __future__ import annotations

from swarm_mj.controllers.planning.formation import formation_slots
from swarm_mj.scenario.layout import resolve
from swarm_mj.scenario.load import SCENARIO_DIR, list_scenarios, load_scenario, locate, scenario_from_dict
from swarm_mj.limits import MAX_WIND_MPS
from swarm_mj.scenario.specs import (DEFAULT_FORMATION, DEFAULT_PARENTS, MAX_DURATION_S, MIN_DURATION_S,
                                     RANDOM_SHAPES, ROTOR_NAMES, UAV_RADIUS_M, BoxSpec, CylinderSpec, FaultSpec,
                                     Layout, ObstacleSpec, RandomObstaclesSpec, Scenario, SphereSpec, SwarmSpec,
                                     obstacle_field, order_by_kind)

__all__ = [
    "BoxSpec", "CylinderSpec", "DEFAULT_FORMATION", "DEFAULT_PARENTS", "FaultSpec", "Layout", "MAX_DURATION_S",
    "MAX_WIND_MPS", "MIN_DURATION_S", "ObstacleSpec", "RANDOM_SHAPES", "ROTOR_NAMES", "RandomObstaclesSpec",
    "SCENARIO_DIR", "Scenario", "SphereSpec", "SwarmSpec", "UAV_RADIUS_M", "formation_slots", "list_scenarios",
    "load_scenario", "locate", "obstacle_field", "order_by_kind", "resolve", "scenario_from_dict",
]
