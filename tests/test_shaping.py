"""Reference shaping (controllers/planning/shaping.py): jerk and acceleration bounds, arrival, overshoot."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.planning.shaping import JerkLimitedShaper

DT = 0.02  # the planner period (50 Hz)


def _fly(shaper, v_des_of_k, steps: int, n: int):
    v = np.zeros((n, 3))
    vs, acc = [], []
    for k in range(steps):
        acc.append(shaper.step(v, v_des_of_k(k)).copy())
        vs.append(v.copy())
    return np.array(vs), np.array(acc)


@pytest.mark.parametrize("jerk", [10.0, 30.0])
def test_step_response_respects_jerk_and_acceleration_and_does_not_overshoot(jerk):
    a_max = np.array([3.5, 4.375])  # leader and follower limits
    sh = JerkLimitedShaper(2, DT, a_max, jerk)
    target = np.array([[6.0, 0.0, 0.0], [0.0, -4.0, 0.5]])
    v, a = _fly(sh, lambda k: target, 250, 2)
    amag = np.linalg.norm(a, axis=-1)
    assert np.all(amag <= a_max + 1e-9)
    j = np.linalg.norm(np.diff(np.concatenate([np.zeros((1, 2, 3)), a]), axis=0), axis=-1) / DT
    assert j.max() <= jerk + 1e-6
    # no overshoot beyond 0.5 % of the step along it, and arrived within 1 % by the ideal time + 0.5 s
    along = np.einsum("tnc,nc->tn", v, target) / np.einsum("nc,nc->n", target, target)
    assert along.max() <= 1.005
    t_ideal = 6.0 / 3.5 + 3.5 / jerk  # ramp up, plateau, ramp down for the leader's 6 m/s step
    k_arrive = int(np.argmax(along[:, 0] >= 0.99))
    assert along[k_arrive, 0] >= 0.99 and k_arrive * DT <= t_ideal + 0.5
    assert np.linalg.norm(v[-1] - target, axis=-1).max() < 0.01


def test_a_turn_and_a_stop_keep_the_bounds():
    sh = JerkLimitedShaper(1, DT, 3.5, 20.0)
    v_des = lambda k: np.array([[6.0, 0.0, 0.0]]) if k < 100 else (np.array([[0.0, 6.0, 0.0]]) if k < 300 else np.zeros((1, 3)))  # noqa: E731
    v, a = _fly(sh, v_des, 450, 1)
    j = np.linalg.norm(np.diff(a, axis=0), axis=-1) / DT
    assert j.max() <= 20.0 + 1e-6 and np.linalg.norm(a, axis=-1).max() <= 3.5 + 1e-9
    assert np.linalg.norm(v[-1]) < 0.01  # stopped
    assert np.linalg.norm(v[299] - [0.0, 6.0, 0.0]) < 0.05  # completed the turn (8.5 m/s of change)


def test_reset_zeroes_the_acceleration_and_a_zero_error_stays_still():
    sh = JerkLimitedShaper(3, DT, 3.5, 20.0)
    v = np.zeros((3, 3))
    sh.step(v, np.ones((3, 3)))
    assert np.abs(sh.acc).max() > 0.0
    sh.reset()
    v[:] = 2.0
    sh.step(v, np.full((3, 3), 2.0))
    assert np.abs(sh.acc).max() == 0.0 and np.all(v == 2.0)


def test_after_limits_drops_the_acceleration_against_a_cut_only():
    sh = JerkLimitedShaper(2, DT, 3.5, 40.0)
    sh.acc[:] = [[2.0, 1.0, 0.0], [2.0, 1.0, 0.0]]
    before = np.array([[3.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    after = np.array([[1.0, 0.0, 0.0], [3.0, 0.0, 0.0]])  # UAV 1's approach speed cut, UAV 2 untouched
    sh.after_limits(before, after)
    assert np.allclose(sh.acc, [[0.0, 1.0, 0.0], [2.0, 1.0, 0.0]])
    sh.acc[:] = [[-2.0, 1.0, 0.0], [0.0, 0.0, 0.0]]  # already braking along the cut: kept
    sh.after_limits(before, after)
    assert np.allclose(sh.acc[0], [-2.0, 1.0, 0.0])


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError):
        JerkLimitedShaper(1, DT, 3.5, 0.0)
    with pytest.raises(ValueError):
        JerkLimitedShaper(1, DT, 3.5, 10.0, settle_tau=0.001)
    with pytest.raises(ValueError):
        JerkLimitedShaper(1, 0.0, 3.5, 10.0)


def test_acceleration_feed_forward_follows_a_ramp_without_lag():
    """A follower's v_des ramps with its parent's acceleration: with a_ff it keeps up, without it lags."""
    ramp_a = np.array([[2.0, 0.0, 0.0]])
    lags = {}
    for use_ff in (False, True):
        sh = JerkLimitedShaper(1, DT, 4.375, 40.0, settle_tau=0.04)
        v = np.zeros((1, 3))
        for k in range(100):  # 2 s of a 2 m/s^2 ramp
            v_des = ramp_a * (k + 1) * DT
            sh.step(v, v_des, ramp_a if use_ff else None)
        lags[use_ff] = float(v_des[0, 0] - v[0, 0])
    assert lags[False] > 0.05  # the plain chase lags (about a^2/(2 j) + a tau)
    assert abs(lags[True]) <= 2.0 * DT + 1e-9  # within one tick of the ramp
