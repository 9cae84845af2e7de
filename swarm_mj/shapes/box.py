"""A box yawed about +z: `{shape = "box", center = [x, y, z], size = [hx, hy, hz], yaw_deg}`, half-extents.

Its signed distance is the planner's (controllers/planning/obstacles.py, table `boxes`), which the
metrics query too.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from swarm_mj.ranges import Range

if TYPE_CHECKING:
    import numpy as np

NAME = "box"
KEYS = ("shape", "center", "size", "yaw_deg")  # the keys of its [[obstacles]] table
RANGES = {  # its keys' accepted values (swarm_mj.limits.RANGES holds them as obstacles[].KEY)
    "size[]": Range(0.0, 500.0, "m", "half-extents", lo_open=True),
    "yaw_deg": Range(-360.0, 360.0, "deg", "yaw, one turn either way"),
}
FIELD_TABLE, FIELD_WIDTH = "boxes", 7  # ObstacleField's rows [cx, cy, cz, hx, hy, hz, yaw_rad]
DRAWN = ("size", "yaw_deg")  # what [[randomize.obstacles]] may draw for it
RANDOM = True  # [random_obstacles] shape = "box" places it (standing on the ground, random yaw)


@dataclass(frozen=True)
class BoxSpec:
    """A box; `size` are half-extents (as MuJoCo's box), yawed about +z."""

    name: str
    center: tuple[float, float, float]  # m
    size: tuple[float, float, float]  # half-extents, m
    yaw_deg: float = 0.0


SPEC = BoxSpec


def parse(r: Any, t: dict, prefix: str, name: str, missing: Any) -> BoxSpec:
    """The spec of table `t` (keys already checked), read with the scenario's `Reader` r."""
    center = r.vector(r.get(t, prefix, "center", missing), f"{prefix}.center", 3)
    size = r.vector(r.get(t, prefix, "size", missing), f"{prefix}.size", 3, positive=True)
    yaw = r.number(t.get("yaw_deg", 0.0), f"{prefix}.yaw_deg")
    return BoxSpec(name, center, size, yaw)  # type: ignore[arg-type]


def table(o: BoxSpec) -> dict:
    """Its [[obstacles]] table (scenario.toml as flown)."""
    return {"shape": "box", "center": list(o.center), "size": list(o.size), "yaw_deg": o.yaw_deg}


def field_row(o: BoxSpec) -> tuple[float, ...]:
    return (*o.center, *o.size, math.radians(o.yaw_deg))


def footprint_radius(o: BoxSpec) -> float:
    """Radius of a circle in the xy plane that contains the footprint (any yaw)."""
    return math.hypot(o.size[0], o.size[1])


def footprint_at(radius: float) -> float:
    """The footprint radius of a random one drawn with both half-extents `radius`. It grows with them:
    at the bottom of the drawn range, the least footprint; at the top, the largest (each half-extent
    is drawn on its own)."""
    return radius * math.sqrt(2.0)


def draw(rng: np.random.Generator, xy: np.ndarray, radius: tuple[float, float], height: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """A batch of random candidates at centres xy (b, 2): (their field rows, their footprint radii)."""
    import numpy as np

    b, half_h = len(xy), height / 2
    half = rng.uniform(radius[0], radius[1], size=(b, 2))
    yaw = rng.uniform(0.0, math.pi, size=b)
    rows = np.column_stack([xy, np.full(b, half_h), half, np.full(b, half_h), yaw])
    return rows, np.hypot(half[:, 0], half[:, 1])


def from_row(name: str, c: np.ndarray, height: float) -> BoxSpec:
    half_h = height / 2
    return BoxSpec(name, (float(c[0]), float(c[1]), half_h), (float(c[3]), float(c[4]), half_h),
                   math.degrees(float(c[6])))


def redrawn(o: BoxSpec, key: str, value: np.ndarray) -> BoxSpec:
    """The spec with `key` (one of DRAWN) drawn as `value`; a box standing on the ground keeps its base there."""
    if key == "size":
        size = tuple(float(v) for v in value)
        cz = o.center[2] - o.size[2] + size[2] if abs(o.center[2] - o.size[2]) < 1e-9 else o.center[2]
        return dataclasses.replace(o, size=size, center=(o.center[0], o.center[1], cz))
    return dataclasses.replace(o, **{key: float(value[0])})


def add_geom(body: Any, o: BoxSpec, rgba: tuple[float, ...]) -> None:
    """Its MJCF geom, added to `body` (the world body)."""
    yaw = math.radians(o.yaw_deg)
    body.add("geom", name=o.name, type="box", size=o.size, pos=o.center,
             quat=(math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)), rgba=rgba)


def patch(row: np.ndarray, **style: Any) -> Any:
    """Its top view (a matplotlib patch) from a field row: the yawed rectangle."""
    import numpy as np
    from matplotlib.patches import Polygon

    cx, cy, _cz, hx, hy, _hz, yaw = row
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) @ np.array([[c, s], [-s, c]])
    return Polygon(corners + [cx, cy], closed=True, **style)
