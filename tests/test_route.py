"""The coarse global route (controllers/planning/route.py) and its pure-pursuit follower."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.route import RouteParams, plan_route, polyline_clearance
from swarm_mj.controllers.planning.route_follower import RouteFollower
from swarm_mj.scenario import load_scenario, resolve

P = RouteParams()


def _scenario_route(name: str, seed: int = 0):
    sc = load_scenario(name)
    lay = resolve(sc, seed)
    return lay.field, plan_route(lay.field, np.array(sc.swarm.start), np.array(sc.swarm.goal)), sc


def _dense(pts: np.ndarray, step: float = 0.05) -> np.ndarray:
    """Points every `step` m along a polyline."""
    out = [a + np.linspace(0.0, 1.0, max(2, int(np.linalg.norm(b - a) / step) + 1))[:, None] * (b - a)
           for a, b in zip(pts[:-1], pts[1:])]
    return np.vstack(out)


def test_long_wall_route_goes_through_the_off_line_gap():
    field, r, _ = _scenario_route("long_wall")
    assert r.found and not r.direct
    pts = _dense(r.waypoints)
    at_wall = pts[np.abs(pts[:, 0] - 20.5) < 0.5]  # the wall spans x 20..21, gap y 6.5..9.5
    assert len(at_wall) and np.all((at_wall[:, 1] > 6.5 + P.inflation) & (at_wall[:, 1] < 9.5 - P.inflation))
    assert r.clearance >= P.inflation
    assert r.length < 46.0  # the gap, not round a wall end (> 80 m)


def test_u_trap_route_never_enters_the_u_and_keeps_its_clearance():
    field, r, _ = _scenario_route("u_trap")
    assert r.found and not r.direct
    pts = _dense(r.waypoints)
    inside = (pts[:, 0] > 15.0) & (pts[:, 0] < 24.0) & (np.abs(pts[:, 1]) < 5.5)  # the U's interior
    assert not inside.any()
    assert float(field.min_distance(pts).min()) >= P.inflation
    # where there is room the route keeps the preferred clearance (round the arm's outside corner)
    assert r.clearance >= 0.9 * P.prefer


def test_route_clearance_is_the_exact_least_clearance_and_at_least_the_inflation():
    for name in ("target_behind_obstacle", "local_minimum", "random_forest", "long_wall"):
        field, r, _ = _scenario_route(name)
        exact = float(field.min_distance(_dense(r.waypoints)[20:-20]).min())  # ends: 1 m each side
        assert exact >= P.inflation, name
        assert abs(exact - r.clearance) < 0.05, name


def test_straight_line_when_nothing_is_in_the_way():
    field = ObstacleField(np.array([[20.0, 10.0, 1.0, 6.0]]), np.zeros((0, 7)), np.zeros((0, 4)), ("c",))
    r = plan_route(field, np.array([0.0, 0.0, 2.0]), np.array([40.0, 0.0, 2.0]))
    assert r.direct and r.found and r.waypoints.shape == (2, 3)
    assert plan_route(ObstacleField.empty(), np.zeros(3), np.ones(3)).direct


def test_obstacle_above_the_flight_band_does_not_block():
    # a box hanging from z = 4 m to 6 m across the route: the swarm flies under it at 2 m
    field = ObstacleField(np.zeros((0, 4)), np.array([[20.0, 0.0, 5.0, 1.0, 10.0, 1.0, 0.0]]), np.zeros((0, 4)), ("b",))
    r = plan_route(field, np.array([0.0, 0.0, 2.0]), np.array([40.0, 0.0, 2.0]))
    assert r.direct


def test_no_free_path_falls_back_to_the_straight_line():
    # the goal inside a closed square of walls
    walls = np.array([[30.0, 5.0, 3.0, 5.5, 0.5, 3.0, 0.0], [30.0, -5.0, 3.0, 5.5, 0.5, 3.0, 0.0],
                      [25.0, 0.0, 3.0, 0.5, 5.5, 3.0, 0.0], [35.0, 0.0, 3.0, 0.5, 5.5, 3.0, 0.0]])
    field = ObstacleField(np.zeros((0, 4)), walls, np.zeros((0, 4)), ("n", "s", "w", "e"))
    r = plan_route(field, np.array([0.0, 0.0, 2.0]), np.array([30.0, 0.0, 2.0]))
    assert not r.found and r.waypoints.shape == (2, 3)


def test_corridor_narrower_than_twice_the_inflation_is_not_used():
    # two blocks with a 1.6 m corridor (< 2 x 0.9 m): the route goes round them
    blocks = np.array([[20.0, 4.0, 3.0, 3.0, 3.2, 3.0, 0.0], [20.0, -4.0, 3.0, 3.0, 3.2, 3.0, 0.0]])
    field = ObstacleField(np.zeros((0, 4)), blocks, np.zeros((0, 4)), ("l", "r"))
    r = plan_route(field, np.array([0.0, 0.0, 2.0]), np.array([40.0, 0.0, 2.0]))
    assert r.found and not r.direct
    assert polyline_clearance(field, r.waypoints) >= P.inflation
    assert np.abs(r.waypoints[:, 1]).max() > 7.2  # round the outside of a block


def test_route_is_deterministic():
    a = _scenario_route("random_forest", 3)[1].waypoints
    b = _scenario_route("random_forest", 3)[1].waypoints
    assert np.array_equal(a, b)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError):
        RouteParams(inflation=2.0, prefer=1.0)
    with pytest.raises(ValueError):
        RouteParams(cell=0.0)


# --- the follower -------------------------------------------------------------------------------
def test_follower_on_a_direct_route_targets_the_goal():
    field = ObstacleField.empty()
    f = RouteFollower(plan_route(field, np.zeros(3), np.array([40.0, 0.0, 0.0])), field, 8.0, 0.9)
    assert not f.active
    assert np.array_equal(f.target(np.array([3.0, 1.0, 0.0])), np.array([40.0, 0.0, 0.0]))


def test_follower_carrot_leads_by_the_lookahead_stays_visible_and_never_runs_back():
    field, r, sc = _scenario_route("u_trap")
    f = RouteFollower(r, field, 8.0, P.inflation)
    x = np.array(sc.swarm.start, float)
    s_prev, rem_prev = 0.0, f.remaining(x)
    for _ in range(400):  # walk the leader toward each carrot at 0.12 m per step (6 m/s at 50 Hz)
        c = f.target(x)
        assert f.s >= s_prev
        seg = x + np.linspace(0.0, 1.0, 20)[:, None] * (c - x)
        assert field.min_distance(seg).min() >= min(P.inflation, field.min_distance(x[None])[0]) - 1e-9
        if not np.array_equal(c, r.waypoints[-1]):
            assert np.linalg.norm(c - x) <= 8.0 + np.linalg.norm(x - f.point(f.s)) + 1e-6
        rem = f.remaining(x)
        assert rem <= rem_prev + 1e-6
        s_prev, rem_prev = f.s, rem
        d = c - x
        x = x + d / max(np.linalg.norm(d), 1e-9) * min(0.12, np.linalg.norm(d))
    assert np.linalg.norm(x - r.waypoints[-1]) < 0.2  # arrived along the route
    assert f.remaining(x) < 0.2


def test_follower_reset_restarts_the_progress():
    field, r, sc = _scenario_route("target_behind_obstacle")
    f = RouteFollower(r, field, 8.0, P.inflation)
    f.target(r.waypoints[1])
    assert f.s > 10.0
    f.reset()
    assert f.s == 0.0
