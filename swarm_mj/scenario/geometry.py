"""The geometric rules of a scenario: the goal beyond the tolerance; start, goal and every formation
slot clear of the explicit obstacles, the ground and the ceiling. A file is checked by them when it
loads, and every map `[randomize]` draws (swarm_mj.scenario.randomize) again."""

from __future__ import annotations

import math

import numpy as np

from swarm_mj.controllers.planning.formation import formation_slots
from swarm_mj.limits import CEILING_MARGIN_M, MAX_ALTITUDE_M
from swarm_mj.scenario.readers import Reader, fmt
from swarm_mj.scenario.specs import UAV_RADIUS_M, Scenario, obstacle_field


def check_geometry(r: Reader, sc: Scenario) -> None:
    """Raise `r.fail(...)` (file, key, what to move) for the first slot that breaks a rule."""
    sw = sc.swarm
    distance = math.hypot(sw.goal[0] - sw.start[0], sw.goal[1] - sw.start[1])
    if sw.goal_tolerance_m >= distance:
        raise r.fail("swarm.goal_tolerance_m", f"{sw.goal_tolerance_m:g} m is not below the start-goal "
                        f"distance {distance:.2f} m (the run would count as reached before it flies)")
    offsets = np.array(sw.formation)
    field = obstacle_field(sc.obstacles)
    index = {o.name: i for i, o in enumerate(sc.obstacles)}
    for where, anchor, margin in (
        ("start", sw.start, UAV_RADIUS_M + sw.start_jitter_m),
        ("goal", sw.goal, UAV_RADIUS_M),
    ):
        slots = formation_slots(np.array(anchor), offsets, sw.heading)
        for u, slot in enumerate(slots):
            key = f"swarm.{where}" if u == 0 else f"swarm.formation[{u}]"
            who = f"swarm.{where} {fmt(anchor)}" if u == 0 else f"UAV{u + 1}'s slot at the {where} {fmt(slot)}"
            if slot[2] < UAV_RADIUS_M:
                raise r.fail(
                    key, f"{who} is {slot[2]:.2f} m above the ground (expected at least {UAV_RADIUS_M:g} m)"
                )
            if slot[2] > MAX_ALTITUDE_M - CEILING_MARGIN_M:
                raise r.fail(
                    key, f"{who} is {slot[2]:.2f} m above the ground (expected at most "
                    f"{MAX_ALTITUDE_M - CEILING_MARGIN_M:g} m, {CEILING_MARGIN_M:g} m below the simulator's "
                    f"{MAX_ALTITUDE_M:g} m ceiling)",
                )
        if field.count == 0:
            continue
        dist = field.surface_distance(slots)[0]
        u, j = np.unravel_index(np.argmin(dist), dist.shape)
        d = float(dist[u, j])
        if d < margin:
            obs = field.names[j]
            ref = f"{obs} (obstacles[{index[obs]}])"
            key = f"swarm.{where}" if u == 0 else f"swarm.formation[{u}]"
            who = f"swarm.{where} {fmt(sw.start if where == 'start' else sw.goal)}" if u == 0 else (
                f"UAV{u + 1}'s formation slot at the {where} {fmt(slots[u])}"
            )
            state = "is inside" if d < 0 else f"is only {d:.2f} m from the surface of"
            extra = " plus swarm.start_jitter_m" if where == "start" and sw.start_jitter_m > 0 else ""
            raise r.fail(
                key,
                f"{who} {state} {ref} (expected at least {margin:g} m clearance, the UAV radius{extra}); "
                f"move the {where} or the obstacle",
            )

