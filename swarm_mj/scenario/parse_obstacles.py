"""[[obstacles]] (explicit obstacles, one table each) and [random_obstacles] (a random field per seed)."""

from __future__ import annotations

from typing import Any

from swarm_mj.scenario.readers import MISSING, Reader, describe
from swarm_mj.scenario.specs import RANDOM_SHAPES, UAV_RADIUS_M, ObstacleSpec, RandomObstaclesSpec, SwarmSpec
from swarm_mj.shapes import SHAPES

SHAPE_KEYS = {name: m.KEYS for name, m in SHAPES.items()}  # each shape's table keys (swarm_mj.shapes)
RANDOM_KEYS = ("count", "shape", "region", "radius", "height", "min_gap_m", "keep_clear_m")


def parse_obstacle(r: Reader, raw: Any, i: int) -> ObstacleSpec:
    prefix = f"obstacles[{i}]"
    t = r.table(raw, prefix)
    shape = r.choice(r.get(t, prefix, "shape", MISSING), f"{prefix}.shape", tuple(SHAPE_KEYS))
    r.check_keys(t, prefix, SHAPE_KEYS[shape], f"a {shape} obstacle")
    return SHAPES[shape].parse(r, t, prefix, f"obstacle_{i:02d}", MISSING)


def parse_random_obstacles(r: Reader, t: dict, swarm: SwarmSpec) -> RandomObstaclesSpec:
    p = "random_obstacles"
    r.check_keys(t, p, RANDOM_KEYS, "[random_obstacles]")
    count = r.integer(r.get(t, p, "count", MISSING), f"{p}.count", minimum=0)
    shape = r.choice(r.get(t, p, "shape", MISSING), f"{p}.shape", RANDOM_SHAPES)
    raw_region = r.get(t, p, "region", MISSING)
    if not isinstance(raw_region, list) or len(raw_region) != 2:
        raise r.fail(f"{p}.region", f"expected [[xmin, ymin], [xmax, ymax]], got {describe(raw_region)}")
    lo = r.vector(raw_region[0], f"{p}.region[0]", 2)
    hi = r.vector(raw_region[1], f"{p}.region[1]", 2)
    if not (lo[0] < hi[0] and lo[1] < hi[1]):
        raise r.fail(
            f"{p}.region", f"corners {list(lo)} and {list(hi)} are not ordered (expected xmin < xmax and ymin < ymax)"
        )
    radius = r.vector(r.get(t, p, "radius", MISSING), f"{p}.radius", 2, positive=True)
    if radius[0] > radius[1]:
        raise r.fail(f"{p}.radius", f"range {list(radius)} is not ordered (expected [min, max], min <= max)")
    height = r.number(r.get(t, p, "height", MISSING), f"{p}.height", positive=True)
    gap = r.number(t.get("min_gap_m", 2.0), f"{p}.min_gap_m", nonneg=True)
    clear = r.number(t.get("keep_clear_m", 3.0), f"{p}.keep_clear_m", nonneg=True)
    need = UAV_RADIUS_M + swarm.start_jitter_m
    if clear < need:
        raise r.fail(
            f"{p}.keep_clear_m",
            f"{clear:g} m is too small: a random obstacle could touch a UAV at its slot (expected at least "
            f"{need:g} m, the UAV radius {UAV_RADIUS_M:g} m plus swarm.start_jitter_m)",
        )
    return RandomObstaclesSpec(count, shape, (lo, hi), radius, height, gap, clear)  # type: ignore[arg-type]

