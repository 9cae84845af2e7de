"""A vertical column standing on the ground: `{shape = "cylinder", center = [x, y], radius, height}`.

Its signed distance is the planner's (controllers/planning/obstacles.py, table `cylinders`: the side
and the top cap; the base rests on the ground), which the metrics query too.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from swarm_mj.ranges import Range

if TYPE_CHECKING:
    import numpy as np

NAME = "cylinder"
KEYS = ("shape", "center", "radius", "height")  # the keys of its [[obstacles]] table
RANGES = {  # its keys' accepted values (swarm_mj.limits.RANGES holds them as obstacles[].KEY)
    "radius": Range(0.0, 500.0, "m", "radius", lo_open=True),
    "height": Range(0.0, 1000.0, "m", "height", lo_open=True),
}
FIELD_TABLE, FIELD_WIDTH = "cylinders", 4  # ObstacleField's rows [x, y, radius, height]
DRAWN = ("radius", "height")  # what [[randomize.obstacles]] may draw for it
RANDOM = True  # [random_obstacles] shape = "cylinder" places it


@dataclass(frozen=True)
class CylinderSpec:
    """A vertical column standing on the ground (base at z = 0, top at `height`)."""

    name: str
    center: tuple[float, float]  # [x, y] m
    radius: float  # m
    height: float  # m


SPEC = CylinderSpec


def parse(r: Any, t: dict, prefix: str, name: str, missing: Any) -> CylinderSpec:
    """The spec of table `t` (keys already checked), read with the scenario's `Reader` r."""
    center = r.vector(r.get(t, prefix, "center", missing), f"{prefix}.center", 2)
    radius = r.number(r.get(t, prefix, "radius", missing), f"{prefix}.radius", positive=True)
    height = r.number(r.get(t, prefix, "height", missing), f"{prefix}.height", positive=True)
    return CylinderSpec(name, center, radius, height)  # type: ignore[arg-type]


def table(o: CylinderSpec) -> dict:
    """Its [[obstacles]] table (scenario.toml as flown)."""
    return {"shape": "cylinder", "center": list(o.center), "radius": o.radius, "height": o.height}


def field_row(o: CylinderSpec) -> tuple[float, ...]:
    return (o.center[0], o.center[1], o.radius, o.height)


def footprint_radius(o: CylinderSpec) -> float:
    """Radius of a circle in the xy plane that contains the footprint."""
    return o.radius


def footprint_at(radius: float) -> float:
    """The footprint radius of a random one drawn with this radius. It grows with the radius: at the
    bottom of the drawn range, the least footprint; at the top, the largest."""
    return radius


def draw(rng: np.random.Generator, xy: np.ndarray, radius: tuple[float, float], height: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """A batch of random candidates at centres xy (b, 2): (their field rows, their footprint radii)."""
    import numpy as np

    r = rng.uniform(radius[0], radius[1], size=len(xy))
    return np.column_stack([xy, r, np.full(len(xy), height)]), r


def from_row(name: str, c: np.ndarray, height: float) -> CylinderSpec:
    return CylinderSpec(name, (float(c[0]), float(c[1])), float(c[2]), height)


def redrawn(o: CylinderSpec, key: str, value: np.ndarray) -> CylinderSpec:
    """The spec with `key` (one of DRAWN) drawn as `value`."""
    return dataclasses.replace(o, **{key: float(value[0])})


def add_geom(body: Any, o: CylinderSpec, rgba: tuple[float, ...]) -> None:
    """Its MJCF geom, added to `body` (the world body)."""
    body.add("geom", name=o.name, type="cylinder", size=(o.radius, o.height / 2),
             pos=(o.center[0], o.center[1], o.height / 2), rgba=rgba)


def patch(row: np.ndarray, **style: Any) -> Any:
    """Its top view (a matplotlib patch) from a field row."""
    from matplotlib.patches import Circle

    x, y, r, _h = row
    return Circle((x, y), r, **style)
