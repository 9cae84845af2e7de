"""[swarm]: start, goal, formation, information topology, start jitter, goal tolerance, cruise speed."""

from __future__ import annotations

import math
from typing import Any

from swarm_mj.controllers.planning.planner_config import L_SAFE_M as SAFE_SEPARATION_M
from swarm_mj.limits import MAX_UAVS
from swarm_mj.scenario.readers import MISSING, Reader, describe, fmt
from swarm_mj.scenario.specs import DEFAULT_FORMATION, DEFAULT_PARENTS, UAV_RADIUS_M, SwarmSpec

SWARM_KEYS = ("start", "goal", "formation", "parents", "start_jitter_m", "goal_tolerance_m", "cruise_speed_mps")


def parse_swarm(r: Reader, t: dict) -> SwarmSpec:
    r.check_keys(t, "swarm", SWARM_KEYS, "[swarm]")
    start = r.vector(r.get(t, "swarm", "start", MISSING), "swarm.start", 3)
    goal = r.vector(r.get(t, "swarm", "goal", MISSING), "swarm.goal", 3)
    for key, p in (("swarm.start", start), ("swarm.goal", goal)):
        if p[2] <= 0.0:
            raise r.fail(key, f"z = {p[2]:g} m is not above the ground (expected z > 0; UAVs fly, z up)")
    if math.hypot(goal[0] - start[0], goal[1] - start[1]) < 1e-6:
        raise r.fail(
            "swarm.goal",
            f"goal {fmt(goal)} is not horizontally away from start {fmt(start)} (expected a different "
            "x or y: the formation heading is the horizontal direction from start to goal)",
        )

    if "formation" in t:
        raw = t["formation"]
        if not isinstance(raw, list) or not raw:
            raise r.fail("swarm.formation", f"expected a non-empty array of [x, y, z] rows, got {describe(raw)}")
        if len(raw) > MAX_UAVS:
            raise r.fail("swarm.formation", f"has {len(raw)} rows: a swarm has at most {MAX_UAVS} UAVs")
        formation = tuple(r.vector(row, f"swarm.formation[{i}]", 3) for i, row in enumerate(raw))
        if formation[0] != (0.0, 0.0, 0.0):
            raise r.fail(
                "swarm.formation[0]", f"the leader's row must be [0, 0, 0], got {list(raw[0])!r}"
            )
    else:
        formation = DEFAULT_FORMATION
    n = len(formation)
    for i in range(n):
        for j in range(i + 1, n):
            sep = math.dist(formation[i], formation[j])
            if sep < 2 * UAV_RADIUS_M:
                raise r.fail(
                    f"swarm.formation[{j}]",
                    f"slots of UAV{i + 1} and UAV{j + 1} are {sep:.2f} m apart (expected at least "
                    f"{2 * UAV_RADIUS_M:g} m, two UAV radii)",
                )

    if "parents" in t:
        parents = parse_parents(r, t["parents"], n)
    elif formation == DEFAULT_FORMATION:
        parents = DEFAULT_PARENTS
    else:
        parents = (0,) + (1,) * (n - 1)

    jitter = r.number(t.get("start_jitter_m", 0.0), "swarm.start_jitter_m", nonneg=True)
    tol = r.number(t.get("goal_tolerance_m", 0.5), "swarm.goal_tolerance_m", positive=True)
    speed = r.number(t.get("cruise_speed_mps", 6.0), "swarm.cruise_speed_mps", positive=True)
    if jitter > 0:
        min_sep = min(
            (math.dist(formation[i], formation[j]) for i in range(n) for j in range(i + 1, n)), default=math.inf
        )
        # jittered starts must keep the safe separation (or the slots' own, if closer): a run must
        # not begin in violation of the threshold its metrics are judged by
        need = min(min_sep, SAFE_SEPARATION_M)
        if min_sep - 2 * jitter < need - 1e-9:
            raise r.fail(
                "swarm.start_jitter_m",
                f"{jitter:g} m is too large: two UAVs whose slots are {min_sep:.2f} m apart could start "
                f"closer than {need:g} m (expected at most {(min_sep - need) / 2:.3f} m)",
            )
    return SwarmSpec(start, goal, formation, parents, jitter, tol, speed)


def parse_parents(r: Reader, raw: Any, n: int) -> tuple[int, ...]:
    key = "swarm.parents"
    if not isinstance(raw, list):
        raise r.fail(key, f"expected an array of {n} UAV numbers, got {describe(raw)}")
    if len(raw) != n:
        raise r.fail(key, f"has {len(raw)} entries, expected {n} (one per formation row)")
    parents = tuple(r.integer(p, f"{key}[{i}]") for i, p in enumerate(raw))
    for i, p in enumerate(parents):
        if not 0 <= p <= n:
            raise r.fail(f"{key}[{i}]", f"parent {p} is not a UAV number (expected 0..{n}, 0 = none)")
    if parents[0] != 0:
        raise r.fail(f"{key}[0]", f"the leader (UAV1) must have parent 0, got {parents[0]}")
    for i, p in enumerate(parents[1:], start=1):
        if p == 0:
            raise r.fail(f"{key}[{i}]", f"UAV{i + 1} has parent 0; only the leader (UAV1) may (expected 1..{n})")
        if p == i + 1:
            raise r.fail(f"{key}[{i}]", f"UAV{i + 1} is its own parent (expected another UAV number)")
    for i in range(1, n):  # every chain must reach the leader within n steps
        seen, u = [i + 1], parents[i]
        while u != 1:
            if u in seen:
                chain = " -> ".join(f"UAV{v}" for v in seen + [u])
                raise r.fail(key, f"the parents form a cycle ({chain}); expected a tree rooted at UAV1")
            seen.append(u)
            u = parents[u - 1]
    return parents
