"""The obstacle shapes, one module each, and their registry `SHAPES`.

A shape's module holds all the simulator knows of it: its spec (a frozen dataclass), the keys of its
`[[obstacles]]` table and their accepted ranges, its parser, its scenario.toml table, its row in the
planner's `ObstacleField` (whose signed distance is the planner's: controllers/planning/obstacles.py),
its footprint (for the random field's gaps), its random candidates if `[random_obstacles]` places it,
its `[randomize]` draws, its MJCF geom and its top-view plot patch. A new shape is one module here
plus one entry in `SHAPES` (and, on the planner's side, its table and distance in ObstacleField).

Import-light: NumPy and matplotlib are imported by the functions that use them, so that
swarm_mj.limits (read by the command line's argument checks) can hold the shapes' ranges.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from swarm_mj.ranges import Range
from swarm_mj.shapes import box, cylinder, sphere
from swarm_mj.shapes.box import BoxSpec
from swarm_mj.shapes.cylinder import CylinderSpec
from swarm_mj.shapes.sphere import SphereSpec

#: name -> module; the order is ObstacleField's column order (cylinders, boxes, spheres).
SHAPES: dict[str, ModuleType] = {m.NAME: m for m in (cylinder, box, sphere)}
ObstacleSpec = CylinderSpec | BoxSpec | SphereSpec
_BY_SPEC = {m.SPEC: m for m in SHAPES.values()}
RANDOM_SHAPES = tuple(name for name, m in SHAPES.items() if m.RANDOM)  # [random_obstacles] shape


def shape_of(o: Any) -> ModuleType:
    """The module of an obstacle spec."""
    try:
        return _BY_SPEC[type(o)]
    except KeyError:
        raise TypeError(f"unknown obstacle spec {o!r}") from None


def order_by_kind(obstacles: tuple | list) -> tuple:
    """Stable order by shape in the registry's order: the column order of `ObstacleField`."""
    return tuple(o for m in SHAPES.values() for o in obstacles if isinstance(o, m.SPEC))


def field_rows(obstacles: tuple | list) -> dict[str, list[tuple[float, ...]]]:
    """ObstacleField's tables (`cylinders`, `boxes`, `spheres`) of `obstacles`, each in the given order."""
    rows: dict[str, list[tuple[float, ...]]] = {m.FIELD_TABLE: [] for m in SHAPES.values()}
    for o in obstacles:
        m = shape_of(o)
        rows[m.FIELD_TABLE].append(m.field_row(o))
    return rows


def obstacle_ranges() -> dict[str, Range]:
    """The rows `obstacles[].KEY` of swarm_mj.limits.RANGES: each shape's, a key shared by shapes
    (a radius) once, with the same bounds, its reason naming them ("cylinder and sphere radius")."""
    merged: dict[str, tuple[Range, list[str]]] = {}
    for name, m in SHAPES.items():
        for key, r in m.RANGES.items():
            if key in merged:
                first, names = merged[key]
                if (first.lo, first.hi, first.unit, first.lo_open, first.why) != (r.lo, r.hi, r.unit, r.lo_open, r.why):
                    raise ValueError(f"shapes {names[0]} and {name} give obstacles[].{key} different ranges")
                names.append(name)
            else:
                merged[key] = (r, [name])
    return {f"obstacles[].{key}": Range(r.lo, r.hi, r.unit, f"{' and '.join(names)} {r.why}", r.lo_open)
            for key, (r, names) in merged.items()}


__all__ = ["SHAPES", "RANDOM_SHAPES", "BoxSpec", "CylinderSpec", "ObstacleSpec", "SphereSpec", "field_rows",
           "obstacle_ranges", "order_by_kind", "shape_of"]
