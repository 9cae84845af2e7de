"""Closed-loop acceptance in MuJoCo: every shipped scenario with the improved planner, the paper's
failure modes of the traditional one, and the dense-gap break / re-form.

Each flight is cached for the module (random_forest seeds 0-9 serve both the all-scenario test and
the 30-seed attainment test). Budget: ~100 closed-loop flights, about 3 min on 2 cores.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import dataclasses  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from swarm_mj.run.runner import fly, metrics_of, prepare  # noqa: E402
from swarm_mj.scenario import load_scenario  # noqa: E402
from swarm_mj.controllers.planning.planner_config import L_SAFE_M, OBSTACLE_SAFE_M  # noqa: E402

SCENARIOS = (
    "open_field",
    "sparse_columns",
    "dense_gap",
    "target_behind_obstacle",
    "goal_near_obstacles",
    "local_minimum",
    "random_forest",
)

RANDOMIZED = ("target_behind_obstacle", "dense_gap")  # [randomize]: seed k >= 1 flies another map

_CACHE: dict[tuple, tuple] = {}


def flight(scenario: str, planner: str, seed: int, duration_s: float | None = None, nominal: bool = False):
    """(prepared, result, metrics) of one closed-loop flight, cached for the module.

    nominal: fly the file's map as written for every seed (its [randomize] table off)."""
    key = (scenario, planner, seed, duration_s, nominal)
    if key not in _CACHE:
        sc = load_scenario(scenario)
        if nominal:
            sc = dataclasses.replace(sc, randomize=None)
        p = prepare(sc, planner=planner, seed=seed, duration_s=duration_s)
        r = fly(p)
        _CACHE[key] = (p, r, metrics_of(p, r))
    return _CACHE[key]


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_improved_reaches_safely_seeds_0_to_9(scenario: str) -> None:
    """On the file's map (start jitter only); the varied maps have their own test below."""
    bad = []
    for seed in range(10):
        _, r, m = flight(scenario, "improved", seed, nominal=True)
        ok = (
            m["status"] == "reached"
            and m["contacts"] == 0
            and (m["min_obstacle_clearance_m"] is None or m["min_obstacle_clearance_m"] >= OBSTACLE_SAFE_M)
            and m["min_inter_uav_distance_m"] >= L_SAFE_M
        )
        if not ok:
            bad.append((seed, m["status"], m["contacts"], m["min_obstacle_clearance_m"], m["min_inter_uav_distance_m"]))
    assert not bad, f"{scenario}: (seed, status, contacts, clearance, separation) failing: {bad}"


@pytest.mark.slow
@pytest.mark.parametrize("scenario", RANDOMIZED)
def test_improved_on_varied_maps_seeds_0_to_9(scenario: str) -> None:
    """Seeds 1-9 are other walls / corridors: reached, no contact, the 0.5 m obstacle clearance and
    the 1.0 m separation held in flight (docs/RESULTS.md: 90 varied maps)."""
    bad = []
    for seed in range(10):
        _, _, m = flight(scenario, "improved", seed)
        ok = (m["status"] == "reached" and m["contacts"] == 0
              and m["min_obstacle_clearance_m"] >= OBSTACLE_SAFE_M
              and m["min_inter_uav_distance_flight_m"] >= L_SAFE_M)
        if not ok:
            bad.append((seed, m["status"], m["contacts"], m["min_obstacle_clearance_m"], m["min_inter_uav_distance_flight_m"]))
    assert not bad, f"{scenario}: (seed, status, contacts, clearance, separation) failing: {bad}"


@pytest.mark.slow
def test_random_forest_30_seeds_no_contact_and_95_percent_reached() -> None:
    statuses = []
    for seed in range(30):
        _, _, m = flight("random_forest", "improved", seed)
        assert m["contacts"] == 0, f"seed {seed}: {m['contact_events']}"
        statuses.append(m["status"])
    assert statuses.count("reached") >= 29, statuses  # >= 95 % of 30


def _leader_tail(r, seconds: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    log = r.log
    last = log.t >= log.t[-1] - seconds
    return log.pos[last, 0], log.vel[last, 0]


@pytest.mark.slow
def test_traditional_stalls_behind_wide_obstacle() -> None:
    """Local minimum (paper Figure 16a): the leader stops in front of the wall, far from the goal."""
    p, r, m = flight("target_behind_obstacle", "traditional", 0, duration_s=30.0)
    assert m["status"] == "timeout"
    pos, vel = _leader_tail(r)
    goal = np.asarray(p.scenario.swarm.goal)
    assert np.linalg.norm(pos[-1] - goal) > 8.0  # stuck ~10 m short
    assert pos[-1, 0] < 29.5  # on the near side of the wall (x 29.5..30.5)
    assert np.linalg.norm(vel, axis=1).mean() < 0.3  # stalled, not creeping round
    assert np.ptp(pos, axis=0).max() < 0.5  # and not oscillating widely
    assert m["contacts"] == 0
    # the improved planner reaches the same goal from the same start
    _, _, mi = flight("target_behind_obstacle", "improved", 0)
    assert mi["status"] == "reached"
    # ... and, without the route stage (the paper's mechanism alone), by virtual targets
    pv = prepare("target_behind_obstacle", planner="improved", seed=0, planner_params={"route": False})
    mv = metrics_of(pv, fly(pv))
    assert mv["status"] == "reached" and mv["virtual_target_events"] >= 2


@pytest.mark.slow
def test_traditional_gnron_stops_short_of_goal_slots() -> None:
    """GNRON (paper Figures 2-3): the swarm settles in an equilibrium short of its goal slots."""
    p, r, m = flight("goal_near_obstacles", "traditional", 0, duration_s=30.0)
    assert m["status"] == "timeout"
    log = r.log
    slots = p.layout.goal_slots
    err = np.linalg.norm(log.pos[-1] - np.asarray(slots), axis=1)
    assert err.max() > 0.5  # at least one UAV held off its slot by the repulsion
    last = log.t >= log.t[-1] - 5.0
    speed = np.linalg.norm(log.vel[last], axis=-1)
    assert speed.mean() < 0.1  # at rest: an equilibrium, not a slow approach
    err_5s_ago = np.linalg.norm(log.pos[np.argmax(last)] - np.asarray(slots), axis=1)
    assert abs(err.max() - err_5s_ago.max()) < 0.05  # no progress over the last 5 s
    _, _, mi = flight("goal_near_obstacles", "improved", 0)
    assert mi["status"] == "reached"


@pytest.mark.slow
def test_dense_gap_breaks_and_reforms() -> None:
    """Figures 12-14: the V breaks before the corridor, flies it single file and re-forms after."""
    p, r, m = flight("dense_gap", "improved", 0)
    assert m["status"] == "reached"
    log = r.log
    worst = log.formation_error[:, 1:].max(axis=1)
    x_lead = log.pos[:, 0, 0]
    in_gap = (x_lead > 11.0) & (x_lead < 17.0)  # the corridor: x 11..17
    assert worst[in_gap].max() > 1.0  # broken while passing (the V does not fit)
    assert m["formation_break_t_s"] is not None and m["formation_reform_t_s"] is not None
    assert m["formation_break_t_s"] < float(log.t[np.argmax(in_gap)])  # breaks before the gap
    assert m["formation_reform_t_s"] < m["time_to_goal_s"]  # re-formed before the goal
    after = log.t >= m["formation_reform_t_s"]
    rms_after = float(np.sqrt(np.mean(log.formation_error[after, 1:] ** 2)))
    assert rms_after < 0.2
    events = [e for _, e in p.planner.break_events]
    assert events[:2] == ["break", "reform"]


@pytest.mark.slow
@pytest.mark.parametrize("planner", ["traditional", "improved"])
def test_paper_variant_hits_the_wall_and_says_so(planner: str) -> None:
    """The paper's method as printed (no margin, no safety filter, unbounded attraction) flies into
    target_behind_obstacle's wall: the repulsion beats the attraction only ~0.35 m from the surface,
    far inside the 6 m/s reference's braking distance (docs/planner.md, section 10). The run must end
    as a collision with the contact reported, never as 'reached'."""
    p = prepare("target_behind_obstacle", planner=planner, variant="paper", seed=0, duration_s=20.0)
    r = fly(p)
    m = metrics_of(p, r)
    assert m["variant"] == "paper" and m["planner_switches"]["safety_filter"] is False
    assert m["status"] == "collision" and m["contacts"] >= 1 and not m["reached_goal"]
    assert m["min_obstacle_clearance_m"] < OBSTACLE_SAFE_M
    assert 4.5 < m["sim_time_s"] < 7.0  # at the wall (x = 29.5 m), after ~5 s at cruise
