"""A scenario file's tables, validated into a `Scenario`: the top-level keys here, each table by its
own parser (swarm, obstacles, planner, ...), then the rules across tables (geometry, memory).

Every problem is an `InputError` naming the file and the dotted key (`obstacles[2].radius`) and what
is expected; the checks run in a fixed order, so the same file always gets the same message.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from swarm_mj.loop import disturbances
from swarm_mj.limits import MAX_NAME_CHARS, MAX_OBSTACLES, MAX_WIND_MPS, check_memory
from swarm_mj.scenario import randomize
from swarm_mj.scenario.geometry import check_geometry
from swarm_mj.scenario.parse_obstacles import parse_obstacle, parse_random_obstacles
from swarm_mj.scenario.parse_swarm import parse_swarm
from swarm_mj.scenario.parse_tables import (parse_airframe, parse_controller, parse_environment,
                                            parse_faults, parse_planner, parse_sensors)
from swarm_mj.scenario.readers import MISSING, TOP_KEYS, Reader, describe
from swarm_mj.scenario.specs import Scenario

NAME_RE = re.compile(r"[a-z0-9_-]+")


def parse_scenario(path: Path, data: dict) -> Scenario:
    """The `Scenario` of the tables `data` read from `path` (a file, or the origin of a dict)."""
    r = Reader(path)
    r.check_keys(data, "", TOP_KEYS, "the top level")
    name = r.string(r.get(data, "", "name", MISSING), "name")
    if not NAME_RE.fullmatch(name):
        raise r.fail("name", f"{name!r} is not a valid name (expected lowercase letters, digits, '_' or '-')")
    if len(name) > MAX_NAME_CHARS:
        raise r.fail("name", f"is {len(name)} characters long (expected at most {MAX_NAME_CHARS}: it names "
                     "the run folder)")
    description = r.string(data.get("description", ""), "description")
    duration = r.number(data.get("duration_s", 60.0), "duration_s", positive=True)
    seed = r.integer(data.get("seed", 0), "seed", minimum=0)
    swarm = parse_swarm(r, r.table(r.get(data, "", "swarm", MISSING), "swarm"))

    raw_obs = data.get("obstacles", [])
    if not isinstance(raw_obs, list):
        raise r.fail("obstacles", f"expected an array of tables ([[obstacles]]), got {describe(raw_obs)}")
    if len(raw_obs) > MAX_OBSTACLES:
        raise r.fail("obstacles", f"has {len(raw_obs)} obstacles (expected at most {MAX_OBSTACLES})")
    obstacles = tuple(parse_obstacle(r, o, i) for i, o in enumerate(raw_obs))

    random_spec = None
    if "random_obstacles" in data:
        random_spec = parse_random_obstacles(r, r.table(data["random_obstacles"], "random_obstacles"), swarm)
        if len(obstacles) + random_spec.count > MAX_OBSTACLES:
            raise r.fail("random_obstacles.count", f"{random_spec.count} random obstacles and {len(obstacles)} "
                         f"[[obstacles]] make {len(obstacles) + random_spec.count} (expected at most "
                         f"{MAX_OBSTACLES} in all: the planner checks every one each tick)")

    kind, params, planner_cfg = parse_planner(r, r.table(data.get("planner", {}), "planner"), swarm.cruise_speed_mps)
    controller = parse_controller(r, r.table(data.get("controller", {}), "controller"))
    airframe = parse_airframe(r, r.table(data.get("airframe", {}), "airframe"))
    env = r.table(data.get("environment", {}), "environment")
    wind = parse_environment(r, env)
    noise = parse_sensors(r, r.table(data.get("sensors", {}), "sensors"))
    faults = parse_faults(r, data.get("faults", []), swarm.n_uav)

    scenario = Scenario(
        name, description, duration, seed, swarm, obstacles, random_spec, kind, params, path.resolve(),
        wind, noise, faults, controller=controller, airframe=airframe,
    )
    check_geometry(r, scenario)
    check_memory(planner_cfg, scenario)  # every buffer the input sizes, before any exists
    if "randomize" in data:
        spec = randomize.parse(r, data["randomize"], obstacles, wind, MAX_WIND_MPS)
        scenario = dataclasses.replace(scenario, randomize=spec)
    # [environment] turbulence, [mismatch], [comms]
    return dataclasses.replace(scenario, **disturbances.parse(r, data, env))
