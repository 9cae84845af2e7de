"""A sphere: `{shape = "sphere", center = [x, y, z], radius}`.

Its signed distance is the planner's (controllers/planning/obstacles.py, table `spheres`), which the
metrics query too.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from swarm_mj.ranges import Range

if TYPE_CHECKING:
    import numpy as np

NAME = "sphere"
KEYS = ("shape", "center", "radius")  # the keys of its [[obstacles]] table
RANGES = {  # its keys' accepted values (swarm_mj.limits.RANGES holds them as obstacles[].KEY)
    "radius": Range(0.0, 500.0, "m", "radius", lo_open=True),
}
FIELD_TABLE, FIELD_WIDTH = "spheres", 4  # ObstacleField's rows [cx, cy, cz, r]
DRAWN = ("radius",)  # what [[randomize.obstacles]] may draw for it
RANDOM = False  # not a [random_obstacles] shape


@dataclass(frozen=True)
class SphereSpec:
    name: str
    center: tuple[float, float, float]  # m
    radius: float  # m


SPEC = SphereSpec


def parse(r: Any, t: dict, prefix: str, name: str, missing: Any) -> SphereSpec:
    """The spec of table `t` (keys already checked), read with the scenario's `Reader` r."""
    center = r.vector(r.get(t, prefix, "center", missing), f"{prefix}.center", 3)
    radius = r.number(r.get(t, prefix, "radius", missing), f"{prefix}.radius", positive=True)
    return SphereSpec(name, center, radius)  # type: ignore[arg-type]


def table(o: SphereSpec) -> dict:
    """Its [[obstacles]] table (scenario.toml as flown)."""
    return {"shape": "sphere", "center": list(o.center), "radius": o.radius}


def field_row(o: SphereSpec) -> tuple[float, ...]:
    return (*o.center, o.radius)


def footprint_radius(o: SphereSpec) -> float:
    """Radius of a circle in the xy plane that contains the footprint."""
    return o.radius


def redrawn(o: SphereSpec, key: str, value: np.ndarray) -> SphereSpec:
    """The spec with `key` (one of DRAWN) drawn as `value`."""
    return dataclasses.replace(o, **{key: float(value[0])})


def add_geom(body: Any, o: SphereSpec, rgba: tuple[float, ...]) -> None:
    """Its MJCF geom, added to `body` (the world body)."""
    body.add("geom", name=o.name, type="sphere", size=(o.radius,), pos=o.center, rgba=rgba)


def patch(row: np.ndarray, **style: Any) -> Any:
    """Its top view (a matplotlib patch) from a field row: the equator's disc, hatched (it floats)."""
    from matplotlib.patches import Circle

    cx, cy, _cz, r = row
    return Circle((cx, cy), r, hatch="..", **style)
