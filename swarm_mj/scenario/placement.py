"""The random field of `[random_obstacles]`, placed for one seed by rejection sampling.

`place_random(scenario, rng, slots, seed)` draws whole batches of candidates (so the draw sequence
depends only on the seed), keeps those clear of the start and goal slots and apart from each other,
and refuses (InputError naming `random_obstacles.count`) a field that cannot fit.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.errors import InputError
from swarm_mj.scenario.specs import ObstacleSpec, RandomObstaclesSpec, Scenario
from swarm_mj.shapes import SHAPES, shape_of

_MAX_CANDIDATES_PER_OBSTACLE = 100  # rejection-sampling budget: tries per random obstacle
_MIN_CANDIDATES = 2000
_BATCH = 256  # candidates drawn at a time (deterministic: always whole batches)


def most_that_fit(spec: RandomObstaclesSpec) -> int:
    """An upper bound on how many random obstacles can be placed: the densest packing of their discs.

    Each footprint contains a disc of radius rho = (least footprint radius) + min_gap_m / 2 around its
    centre, and these discs are disjoint; their centres lie in the region, so they lie in the region
    grown by rho, and no packing of equal discs in the plane is denser than pi / (2 sqrt 3).
    """
    (xmin, ymin), (xmax, ymax) = spec.region
    foot = SHAPES[spec.shape].footprint_at(spec.radius[0])  # the least
    rho = foot + spec.min_gap_m / 2
    area = (xmax - xmin + 2 * rho) * (ymax - ymin + 2 * rho)
    return int(math.pi / (2 * math.sqrt(3.0)) * area / (math.pi * rho * rho)) + 1


def place_random(
    scenario: Scenario, rng: np.random.Generator, slots: np.ndarray, seed: int
) -> tuple[ObstacleSpec, ...]:
    """Rejection-sample the random field: footprints `min_gap_m` apart, `keep_clear_m` from slots.

    Candidates are drawn in whole batches (so the draw sequence depends only on the seed), at most
    `max(_MIN_CANDIDATES, _MAX_CANDIDATES_PER_OBSTACLE * count)` of them. Gaps between obstacles
    are measured between circles containing their footprints (exact for cylinders, conservative
    for boxes and for explicit spheres); clearance from the start and goal slots is the exact
    surface distance.
    """
    spec = scenario.random_obstacles
    assert spec is not None
    (xmin, ymin), (xmax, ymax) = spec.region
    rmin = spec.radius[0]
    fits = most_that_fit(spec)
    if spec.count > fits:
        raise InputError(
            f"{spec.count} random obstacles cannot fit: discs of radius {rmin:g} m{' x sqrt 2 (boxes)' if spec.shape == 'box' else ''}"
            f" kept {spec.min_gap_m:g} m apart fit at most {fits} times in the region {list(spec.region[0])} .. "
            f"{list(spec.region[1])}; expected a count of at most {fits}, a larger region, or a smaller radius or min_gap_m",
            file=scenario.path,
            key="random_obstacles.count",
        )
    first = k0 = len(scenario.obstacles)
    cap = k0 + spec.count
    placed_xy = np.empty((cap, 2))
    placed_r = np.empty(cap)
    for i, o in enumerate(scenario.obstacles):
        placed_xy[i] = o.center[:2]
        placed_r[i] = shape_of(o).footprint_radius(o)
    k = k0
    out: list[ObstacleSpec] = []
    budget = max(_MIN_CANDIDATES, _MAX_CANDIDATES_PER_OBSTACLE * spec.count)
    tried = 0
    shape = SHAPES[spec.shape]
    empty = {m.FIELD_TABLE: np.zeros((0, m.FIELD_WIDTH)) for m in SHAPES.values()}
    while len(out) < spec.count and tried < budget:
        xy = rng.uniform((xmin, ymin), (xmax, ymax), size=(_BATCH, 2))
        cands, foot = shape.draw(rng, xy, spec.radius, spec.height)
        field = ObstacleField(**(empty | {shape.FIELD_TABLE: cands}), names=("",) * _BATCH)
        clear_ok = field.surface_distance(slots)[0].min(axis=0) >= spec.keep_clear_m
        for i in range(_BATCH):
            if len(out) == spec.count or tried >= budget:
                break
            tried += 1
            if not clear_ok[i]:
                continue
            if k:
                d = placed_xy[:k] - xy[i]
                gaps = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) - placed_r[:k] - foot[i]
                if gaps.min() < spec.min_gap_m:
                    continue
            name = f"obstacle_{first + len(out):02d}"
            out.append(shape.from_row(name, cands[i], spec.height))
            placed_xy[k] = xy[i]
            placed_r[k] = foot[i]
            k += 1
    if len(out) < spec.count:
        raise InputError(
            f"could place only {len(out)} of {spec.count} random obstacles for seed {seed} in {tried} tries "
            f"(min_gap_m {spec.min_gap_m:g}, keep_clear_m {spec.keep_clear_m:g}); expected fewer obstacles, "
            "a larger random_obstacles.region, or smaller radius or gaps",
            file=scenario.path,
            key="random_obstacles.count",
        )
    return tuple(out)
