"""Closed-loop acceptance on the traps beyond the paper: u_trap (a U open toward the swarm) and
long_wall (a 60 m wall whose only gap is 8 m off the straight line), engineered improved planner.

Seeds 0-2 here (docs/planner.md reports 0-9 from scripts/safety_report.py). During the flight
(t > 0.5 s, so not the start layout): reached, no contact, every UAV >= 0.5 m from every obstacle
surface, every pair >= 1.0 m apart (centres). With the jerk-limited reference switched on
(`jerk_limit`, default off, docs/planner.md), rotor saturation <= 4 % of UAV-samples (the issue's
aim is 2 %; 15-20 % with the slew).
"""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.run.metrics import pair_distances
from swarm_mj.run.runner import fly, prepare

FLIGHT_AFTER_S = 0.5


def _flight(scenario: str, seed: int, **params):
    p = prepare(scenario, seed=seed, planner_params=params or None)
    r = fly(p)
    k = r.log.t > FLIGHT_AFTER_S
    pos = r.log.pos[k]
    cmd = r.log.rotor_cmd[k]
    fmax = p.airframe.vehicle.thrust_max
    return {
        "status": r.status,
        "contacts": len(r.contacts),
        "clearance": float(p.layout.field.min_distance(pos.reshape(-1, 3)).min()),
        "separation": float(pair_distances(pos).min()),
        "saturation": float(((cmd <= 1e-3) | (cmd >= fmax - 1e-3)).any(axis=-1).mean()),
        "time": r.time_to_goal_s,
        "planner": p.planner,
    }


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["u_trap", "long_wall"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_engineered_planner_escapes_the_trap_safely(scenario: str, seed: int) -> None:
    f = _flight(scenario, seed)
    assert f["status"] == "reached" and f["contacts"] == 0
    assert f["clearance"] >= 0.5
    assert f["separation"] >= 1.0
    assert f["time"] < 17.0
    assert f["planner"].config.route  # the route stage is on by default (engineered)


@pytest.mark.slow
def test_without_the_route_stage_the_u_holds_the_swarm() -> None:
    """The ablation's point: the same planner with `route = false` does not get out of the U."""
    f = _flight("u_trap", 0, route=False)
    assert f["status"] != "reached"
    assert not f["planner"].config.route


@pytest.mark.slow
def test_target_behind_obstacle_is_faster_than_the_paper() -> None:
    """Item 6 of the planner issue: <= the paper's 15.2 s with the safe distances kept."""
    f = _flight("target_behind_obstacle", 0)
    assert f["status"] == "reached" and f["time"] <= 15.2
    assert f["clearance"] >= 0.5 and f["separation"] >= 1.0


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["u_trap", "target_behind_obstacle"])
def test_jerk_limited_reference_cuts_rotor_saturation(scenario: str) -> None:
    """jerk_limit + reform_guard, and the default slew with its low-passed feed-forward (docs/planner.md,
    section 5): the same escape with the rotors saturated <= 4 % of UAV-samples; the slew's raw
    feed-forward and uniform slew (the default before them) saturates them more (measured 19.7 % and 9.7 %)."""
    raw = _flight(scenario, 0, accel_ff_tau=0.0, brake_first=False)
    for f in (_flight(scenario, 0, jerk_limit=True, reform_guard=True), _flight(scenario, 0)):
        assert f["status"] == "reached" and f["contacts"] == 0
        assert f["clearance"] >= 0.5 and f["separation"] >= 1.0
        assert f["saturation"] <= 0.04 < raw["saturation"]
