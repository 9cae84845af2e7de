"""Test helpers: a scenario that uses every key, a TOML writer, and dotted-key access to parsed scenarios."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path
from typing import Any, Iterator

from swarm_mj.run.resolved import toml_value

#: A valid scenario with every section and every key of the format (explicit values everywhere).
KITCHEN_SINK = """
name = "kitchen_sink"
description = "every key of the format"
duration_s = 20.0
seed = 3

[swarm]
start = [0.0, 0.0, 2.0]
goal = [40.0, 0.0, 2.0]
formation = [[0.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0], [-2.0, 2.0, 0.0], [-2.0, -2.0, 0.0]]
parents = [0, 1, 1, 2, 3]
start_jitter_m = 0.05
goal_tolerance_m = 0.5
cruise_speed_mps = 6.0

[[obstacles]]
shape = "cylinder"
center = [20.0, 9.0]
radius = 1.0
height = 5.0

[[obstacles]]
shape = "box"
center = [20.0, -9.0, 1.5]
size = [1.0, 1.0, 1.5]
yaw_deg = 30.0

[[obstacles]]
shape = "sphere"
center = [26.0, 10.0, 3.0]
radius = 1.0

[random_obstacles]
count = 3
shape = "cylinder"
region = [[10.0, -30.0], [30.0, -15.0]]
radius = [0.3, 0.6]
height = 4.0
min_gap_m = 2.0
keep_clear_m = 3.0

[planner]
kind = "improved"
rho0 = 5.0

[environment]
wind_mps = [1.0, 0.0, 0.0]

[sensors]
position_noise_m = 0.01
velocity_noise_mps = 0.02
attitude_noise_deg = 0.1
gyro_noise_dps = 0.2

[randomize]
nominal_seed = 0
start_shift_m = 0.2
goal_shift_m = 0.2
wind_mps = [[0.0, -1.0, 0.0], [2.0, 1.0, 0.0]]

[[randomize.obstacles]]
index = 0
shift = [[-1.0, -1.0], [1.0, 1.0]]
radius = [0.5, 1.5]
height = [4.0, 6.0]

[[randomize.obstacles]]
index = 1
size = [[0.5, 0.5, 1.0], [1.5, 1.5, 2.0]]
yaw_deg = [0.0, 45.0]

[[faults]]
uav = 2
rotor = "fl"
t_s = 5.0
efficiency = 0.8
"""


def kitchen_sink() -> dict:
    return tomllib.loads(KITCHEN_SINK)


def _value(v: Any) -> str:
    return toml_value(v, ascii_only=True)


def dumps(data: dict) -> str:
    """TOML text of a parsed scenario (top-level keys; tables and arrays of tables written inline)."""
    return "".join(f"{json.dumps(k)} = {_value(v)}\n" for k, v in data.items())


def write(path: Path, data: dict) -> Path:
    path.write_text(dumps(data))
    return path


def numeric_leaves(data: Any, key: str = "", path: tuple = ()) -> Iterator[tuple[str, tuple, Any]]:
    """(dotted key as the messages write it, access path, value) of every number in `data`."""
    if isinstance(data, (int, float)) and not isinstance(data, bool):
        yield key, path, data
    elif isinstance(data, dict):
        for k, v in data.items():
            yield from numeric_leaves(v, f"{key}.{k}" if key else k, path + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from numeric_leaves(v, f"{key}[{i}]", path + (i,))


def path_of(key: str) -> tuple:
    """The access path of a dotted key: 'obstacles[2].center[1]' -> ('obstacles', 2, 'center', 1)."""
    out: list = []
    for name, index in re.findall(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]", key):
        out.append(name if name else int(index))
    return tuple(out)


def set_at(data: Any, path: tuple, value: Any) -> None:
    for p in path[:-1]:
        data = data[p]
    data[path[-1]] = value


def get_at(data: Any, path: tuple) -> Any:
    for p in path:
        data = data[p]
    return data
