"""The `adapted` variant on the rigid X2: the paper's improved method plus the few declared changes a
rigid body needs (reference slew, stopping-distance governor), no route, no single file: its own
virtual targets take it round target_behind_obstacle's varied walls (docs/planner.md, section 10)."""

from __future__ import annotations

import pytest

from swarm_mj.controllers.planning.planner_config import OBSTACLE_SAFE_M
from swarm_mj.run.runner import fly, metrics_of, prepare


@pytest.mark.slow
def test_adapted_escapes_by_virtual_targets_on_the_rigid_x2_seeds_0_to_4() -> None:
    for seed in range(5):
        p = prepare("target_behind_obstacle", planner="improved", variant="adapted", seed=seed, duration_s=30.0)
        m = metrics_of(p, fly(p))
        sw = m["planner_switches"]
        assert not sw["route"] and not sw["single_file"] and not sw["safety_filter"] and sw["governor"]
        assert m["status"] == "reached" and m["contacts"] == 0, (seed, m["status"], m["end_reason"])
        assert m["virtual_target_events"] > 0, seed  # the paper's mechanism did the escaping
        assert m["min_obstacle_clearance_m"] > 0.45, seed  # measured 0.49-0.52 m on seeds 0-9
        assert m["min_inter_uav_distance_flight_m"] > 1.0, seed
        assert m["time_within_rotor_radius_s"] == 0.0


@pytest.mark.slow
def test_paper_traditional_still_fails_where_adapted_arrives() -> None:
    p = prepare("target_behind_obstacle", planner="traditional", variant="adapted", seed=0, duration_s=30.0)
    m = metrics_of(p, fly(p))
    assert m["status"] != "reached" and m["contacts"] == 0  # stalled in front of the wall, no contact
    assert m["min_obstacle_clearance_m"] > OBSTACLE_SAFE_M * 0.6


@pytest.mark.slow
def test_adapted_leaves_the_concave_arc_of_local_minimum_without_contact_seeds_0_to_2() -> None:
    """local_minimum on the rigid X2: with the lateral escape placement seeds 0 and 1 ended in a rotor contact
    (the reference held between two columns chattered and the cascade lost altitude); measured now on seeds
    0-4: reached in 18.3-18.5 s, 2 VT events each, least clearance 0.419-0.424 m (0.477-0.487 m before the
    low-passed feed-forward; docs/planner.md 10.4), the rotor tips (0.358 m) never on a surface."""
    for seed in range(3):
        p = prepare("local_minimum", planner="improved", variant="adapted", seed=seed, duration_s=30.0)
        m = metrics_of(p, fly(p))
        assert m["status"] == "reached" and m["contacts"] == 0, (seed, m["end_reason"])
        assert m["virtual_target_events"] > 0, seed
        assert m["min_obstacle_clearance_m"] > 0.40, seed
        assert m["time_within_rotor_radius_s"] == 0.0


@pytest.mark.slow
def test_adapted_stays_in_the_u_trap_without_contact() -> None:
    """u_trap, the classic failure of a reactive APF: the paper's detector fires, no straight escape exists,
    the swarm waits in the U's inner corner (measured: timeout, 2 VT events, clearance 0.41 m) - no contact."""
    p = prepare("u_trap", planner="improved", variant="adapted", seed=0, duration_s=30.0)
    m = metrics_of(p, fly(p))
    assert m["status"] == "timeout" and m["contacts"] == 0, m["end_reason"]
    assert m["virtual_target_events"] > 0
    assert m["min_obstacle_clearance_m"] > 0.36  # the rotor tips stay off the walls


@pytest.mark.slow
def test_the_low_passed_feed_forward_keeps_the_traditional_planner_off_the_forests_columns() -> None:
    """random_forest seed 0, the traditional planner with the adapted changes: with the slew's raw acceleration
    as the feed-forward (accel_ff_tau = 0) the governor's on-off limit made it a square wave at +-accel_max,
    UAV2's rotors alternated between 0 and 13 N from 12.25 s, it climbed 1.3 m off its reference and its rotor
    struck a column at 13.59 s (tracking error 1.30 m). Low-passed (the adapted default, 0.1 s): no contact,
    tracking error at most 0.36 m over 60 s (docs/planner.md 10.4)."""
    def flight(**params):
        p = prepare("random_forest", planner="traditional", variant="adapted", seed=0, duration_s=20.0,
                    planner_params=params)
        return metrics_of(p, fly(p))

    m = flight()
    assert m["contacts"] == 0 and m["status"] == "timeout", m["end_reason"]
    assert m["tracking_error_max_m"] < 0.6
    raw = flight(accel_ff_tau=0.0)  # the control: the contact this change removed
    assert raw["status"] == "collision" and raw["tracking_error_max_m"] > 1.0, raw["end_reason"]
