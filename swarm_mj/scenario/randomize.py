"""Maps that vary with the seed: the scenario file's `[randomize]` table (docs/randomize.md).

    [randomize]
    nominal_seed = 0                  # this seed flies the file's map as written (optional)
    start_shift_m = 0.5               # the whole start formation moves within this horizontal disk
    goal_shift_m = 0.5                # ... and the goal
    wind_mps = [[-1, -1, 0], [1, 1, 0]]   # steady wind, uniform per component (optional)

    [[randomize.obstacles]]
    index = 0                         # the [[obstacles]] entry (0-based, file order), or a list
    shift = [[-2.0, -1.0], [2.0, 1.0]]    # [[dx_min, dy_min], [dx_max, dy_max]] m, one draw moves every listed obstacle
    size = [[0.25, 4.0, 3.0], [1.0, 6.0, 3.0]]   # boxes: half-extents [min, max] per axis, m
    # radius = [min, max] (cylinders, spheres), height = [min, max] (cylinders), yaw_deg = [min, max] (boxes)

`parse` validates the table when the scenario loads (every range ordered, holding the file's own
value, so the file's map is one of the maps drawn); `apply` draws one map for a seed from the
stream `SeedSequence([seed, 2])` (independent of the random field's `[seed, 0]` and the start
jitter's `[seed, 1]`), in a fixed order (obstacle entries in file order, each its shift then each
listed obstacle's size, radius, height, yaw; then start, goal, wind), so a seed always gives the
same map. A box standing on the ground keeps its base there when its height is drawn. The drawn
map is checked like the file's (start, goal and every slot clear of every obstacle).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarm_mj.errors import InputError
from swarm_mj.scenario.geometry import check_geometry
from swarm_mj.scenario.readers import Reader
from swarm_mj.shapes import shape_of

Range = tuple[tuple[float, ...], tuple[float, ...]]  # (low corner, high corner)
KEYS = ("nominal_seed", "start_shift_m", "goal_shift_m", "wind_mps", "obstacles")
OBSTACLE_KEYS = ("index", "shift", "size", "radius", "height", "yaw_deg")


@dataclass(frozen=True)
class ObstacleDraw:
    """One [[randomize.obstacles]] entry."""

    indices: tuple[int, ...]
    shift: Range | None = None  # 2 components
    size: Range | None = None  # 3 components (box half-extents)
    radius: Range | None = None  # 1 component
    height: Range | None = None
    yaw_deg: Range | None = None


@dataclass(frozen=True)
class RandomizeSpec:
    obstacles: tuple[ObstacleDraw, ...] = ()
    start_shift_m: float = 0.0
    goal_shift_m: float = 0.0
    wind_mps: Range | None = None
    nominal_seed: int | None = None


# ---------------------------------------------------------------------------------------------
# Parsing (with the scenario's readers, so messages look like every other key's)
def parse(p: Reader, raw: Any, obstacles: tuple, wind: tuple[float, float, float], max_wind: float) -> RandomizeSpec:
    """[randomize] of a file whose [[obstacles]] are `obstacles` and whose wind is `wind`, read by `p`."""
    t = p.table(raw, "randomize")
    p.check_keys(t, "randomize", KEYS, "[randomize]")
    nominal = p.integer(t["nominal_seed"], "randomize.nominal_seed", minimum=0) if "nominal_seed" in t else None
    start = p.number(t.get("start_shift_m", 0.0), "randomize.start_shift_m", nonneg=True)
    goal = p.number(t.get("goal_shift_m", 0.0), "randomize.goal_shift_m", nonneg=True)
    wind_range = None
    if "wind_mps" in t:
        wind_range = _range(p, t["wind_mps"], "randomize.wind_mps", 3, wind)
        for corner in wind_range:
            if math.hypot(*corner) > max_wind:
                raise p.fail("randomize.wind_mps", f"a corner {list(corner)} is beyond the airframe's {max_wind:g} m/s")
    raw_obs = t.get("obstacles", [])
    if not isinstance(raw_obs, list):
        raise p.fail("randomize.obstacles", "expected an array of tables ([[randomize.obstacles]])")
    draws = tuple(_obstacle_draw(p, o, i, obstacles) for i, o in enumerate(raw_obs))
    return RandomizeSpec(draws, start, goal, wind_range, nominal)


def _range(p: Reader, raw: Any, key: str, width: int, nominal: tuple[float, ...] | None,
           positive: bool = False) -> Range:
    """[[min...], [max...]] (width 1: [min, max]); ordered, and holding `nominal` if given."""
    if width == 1:
        lo, hi = p.vector(raw, key, 2, positive=positive)
        lo, hi = (lo,), (hi,)
    else:
        if not isinstance(raw, list) or len(raw) != 2:
            raise p.fail(key, f"expected [[min, ...], [max, ...]] ({width} numbers each), got {raw!r}")
        lo = p.vector(raw[0], f"{key}[0]", width, positive=positive)
        hi = p.vector(raw[1], f"{key}[1]", width, positive=positive)
    if any(a > b for a, b in zip(lo, hi)):
        raise p.fail(key, f"range {list(lo)} .. {list(hi)} is not ordered (expected min <= max in every component)")
    if nominal is not None and any(not a - 1e-9 <= v <= b + 1e-9 for a, v, b in zip(lo, nominal, hi)):
        raise p.fail(key, f"range {list(lo)} .. {list(hi)} does not hold the file's value {list(nominal)} "
                          "(expected a range around it, so the file's map is one of those drawn)")
    return lo, hi


def _obstacle_draw(p: Reader, raw: Any, i: int, obstacles: tuple) -> ObstacleDraw:
    key = f"randomize.obstacles[{i}]"
    t = p.table(raw, key)
    p.check_keys(t, key, OBSTACLE_KEYS, "[[randomize.obstacles]]")
    raw_idx = t.get("index")
    if raw_idx is None:
        raise p.fail(f"{key}.index", "required key 'index' is missing (the [[obstacles]] entry or entries to vary)")
    idx_list = raw_idx if isinstance(raw_idx, list) else [raw_idx]
    indices = tuple(p.integer(v, f"{key}.index", minimum=0) for v in idx_list)
    if not indices:
        raise p.fail(f"{key}.index", "expected an obstacle index or a non-empty list of them")
    for j in indices:
        if j >= len(obstacles):
            raise p.fail(f"{key}.index", f"there is no obstacles[{j}] (the file has {len(obstacles)} [[obstacles]])")
    out: dict[str, Range | None] = {}
    if "shift" in t:
        out["shift"] = _range(p, t["shift"], f"{key}.shift", 2, (0.0, 0.0))
    for name, width in (("size", 3), ("radius", 1), ("height", 1), ("yaw_deg", 1)):
        if name not in t:
            continue
        for j in indices:
            o = obstacles[j]
            shape = shape_of(o)  # which per-obstacle ranges each shape accepts: the spec fields it draws
            if name not in shape.DRAWN:
                raise p.fail(f"{key}.{name}", f"obstacles[{j}] is a {shape.NAME}: it has no "
                             f"'{name}' (expected one of: {', '.join(shape.DRAWN)})")
            value = getattr(o, name)
            out[name] = _range(p, t[name], f"{key}.{name}", width,
                               tuple(value) if width > 1 else (value,), positive=name != "yaw_deg")
    return ObstacleDraw(indices, **out)


# ---------------------------------------------------------------------------------------------
# Drawing
def _uniform(rng: np.random.Generator, r: Range) -> np.ndarray:
    return rng.uniform(np.asarray(r[0]), np.asarray(r[1]))


def _disk(rng: np.random.Generator, radius: float) -> np.ndarray:
    r, th = radius * math.sqrt(rng.uniform()), rng.uniform(0.0, 2.0 * math.pi)
    return np.array([r * math.cos(th), r * math.sin(th), 0.0])


def _shifted(o: Any, d: np.ndarray) -> Any:
    c = list(o.center)
    c[0], c[1] = c[0] + float(d[0]), c[1] + float(d[1])
    return dataclasses.replace(o, center=tuple(c))


def apply(scenario: Any, seed: int) -> Any:
    """The scenario with this seed's map drawn (the scenario itself if it has no [randomize], or
    for its nominal_seed). Raises InputError if the drawn map puts a slot into an obstacle."""
    spec: RandomizeSpec | None = scenario.randomize
    if spec is None or seed == spec.nominal_seed:
        return scenario
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    obs = list(scenario.obstacles)
    for draw in spec.obstacles:
        if draw.shift is not None:
            d = _uniform(rng, draw.shift)
            for j in draw.indices:
                obs[j] = _shifted(obs[j], d)
        for j in draw.indices:
            for field in ("size", "radius", "height", "yaw_deg"):
                r = getattr(draw, field)
                if r is not None:
                    obs[j] = shape_of(obs[j]).redrawn(obs[j], field, _uniform(rng, r))
    sw = scenario.swarm
    start = np.asarray(sw.start) + _disk(rng, spec.start_shift_m)
    goal = np.asarray(sw.goal) + _disk(rng, spec.goal_shift_m)
    wind = tuple(float(v) for v in _uniform(rng, spec.wind_mps)) if spec.wind_mps else scenario.wind_mps
    swarm = dataclasses.replace(sw, start=tuple(float(v) for v in start), goal=tuple(float(v) for v in goal))
    # the drawn map is a fixed map: resolving it again (any seed) must not draw a second time
    drawn = dataclasses.replace(scenario, obstacles=tuple(obs), swarm=swarm, wind_mps=wind, randomize=None)
    try:
        check_geometry(Reader(scenario.path), drawn)
    except InputError as e:
        raise InputError(f"seed {seed}: the map [randomize] drew fails: {e.problem} (narrow the ranges)",
                         file=e.file, key="randomize") from None
    return drawn
