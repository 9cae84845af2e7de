"""The adapted variant's stopping-distance governor (controllers/planning/stopping_governor.py), against
the stopping distance derived by hand: from speed v, after a reaction time t_r, braking at a, a vehicle
covers v t_r + v^2 / (2 a); the governor's speed is the largest v for which that fits in rho - hold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_mj.controllers.planning.stopping_governor import governed_speed

A, TR, HOLD, PAIR_HOLD = 2.0, 0.25, 0.45, 0.8


def _limit(v_des, dist, normal, pos=None, v_ref=None, p_ref=None):
    n = len(v_des)
    pos = np.zeros((n, 3)) if pos is None else pos
    p_ref = pos if p_ref is None else p_ref
    diff = pos[:, None, :] - pos[None, :, :]
    lim = np.full(n, 6.0)
    v_ref = np.zeros((n, 3)) if v_ref is None else v_ref
    for kernel in (governed_speed, governed_speed.py_func):  # the compiled body and its interpreted path
        out = lim.copy()
        kernel(np.asarray(v_des, float), v_ref, p_ref, np.asarray(dist, float), np.asarray(normal, float), diff,
               HOLD, PAIR_HOLD, A, TR, out)
        yield out


@pytest.mark.parametrize("rho", [0.3, 0.6, 1.5, 4.0])
def test_head_on_the_speed_is_the_one_that_stops_at_the_hold(rho: float) -> None:
    for lim in _limit([[6.0, 0.0, 0.0]], [[rho]], [[[-1.0, 0.0, 0.0]]]):
        v = lim[0]
        if rho <= HOLD:
            assert v == 0.0
            continue
        assert v * TR + v * v / (2 * A) == pytest.approx(rho - HOLD, rel=1e-9)  # stops exactly at the hold
        assert v < 6.0


def test_oblique_approach_limits_the_approach_component_only() -> None:
    c = math.cos(math.radians(60.0))
    u = [math.sin(math.radians(60.0)) * 6.0, -c * 6.0, 0.0]  # 60 deg from the wall's normal
    head_on = next(_limit([[6.0, 0.0, 0.0]], [[1.5]], [[[-1.0, 0.0, 0.0]]]))[0]
    for lim in _limit([u], [[1.5]], [[[0.0, 1.0, 0.0]]]):
        assert lim[0] == pytest.approx(head_on / c, rel=1e-9)


def test_motion_along_or_away_from_a_surface_is_not_limited() -> None:
    for lim in _limit([[6.0, 0.0, 0.0], [0.0, 6.0, 0.0]], [[0.5], [0.5]], [[[0.0, 1.0, 0.0]], [[0.0, 1.0, 0.0]]]):
        assert list(lim) == [6.0, 6.0]


def test_two_uavs_closing_each_brake_half() -> None:
    pos = np.array([[0.0, 0.0, 2.0], [2.0, 0.0, 2.0]])
    v = [[6.0, 0.0, 0.0], [-6.0, 0.0, 0.0]]
    for lim in _limit(v, np.zeros((2, 0)), np.zeros((2, 0, 3)), pos):
        room = 2.0 - PAIR_HOLD
        want = math.sqrt(A * room + (A * TR) ** 2) - A * TR  # 2 (a/2) room: half the braking each
        assert lim == pytest.approx([want, want], rel=1e-9)
    # the neighbour flying away at 3 m/s lets the follower close 3 m/s faster
    for lim in _limit(v, np.zeros((2, 0)), np.zeros((2, 0, 3)), pos, np.array([[0.0, 0, 0], [3.0, 0, 0]])):
        assert lim[0] == pytest.approx(want + 3.0, rel=1e-9)


def test_the_pair_term_also_holds_for_the_references() -> None:
    """Measured 3 m apart (one vehicle far off its reference), the references 1.2 m apart and closing: the
    references' distance governs (random_forest seed 10: references converged under a vehicle 1.8 m above
    its own, and the pair collided when it came back down)."""
    pos = np.array([[0.0, 0.0, 2.0], [1.2, 0.0, 5.0]])
    p_ref = np.array([[0.0, 0.0, 2.0], [1.2, 0.0, 2.0]])
    v = [[6.0, 0.0, 0.0], [-6.0, 0.0, 0.0]]
    room = 1.2 - PAIR_HOLD
    want = math.sqrt(A * room + (A * TR) ** 2) - A * TR
    for lim in _limit(v, np.zeros((2, 0)), np.zeros((2, 0, 3)), pos, p_ref=p_ref):
        assert lim == pytest.approx([want, want], rel=1e-9)
    far = next(_limit(v, np.zeros((2, 0)), np.zeros((2, 0, 3)), pos))  # references where the vehicles are
    assert far[0] > want + 0.5
