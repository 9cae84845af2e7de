"""Reference shaping (controllers/planning/shaping.py): jerk and acceleration bounds, arrival, overshoot."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.planning.shaping import JerkLimitedShaper, SlewShaper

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


def test_slew_shaper_is_the_acceleration_limited_reference():
    sh = SlewShaper(2, DT, np.array([3.5, 4.375]))
    v, a = _fly(sh, lambda k: np.array([[6.0, 0.0, 0.0], [6.0, 0.0, 0.0]]), 150, 2)
    dv = np.linalg.norm(np.diff(np.concatenate([np.zeros((1, 2, 3)), v]), axis=0), axis=-1)
    assert np.allclose(dv.max(axis=0), [3.5 * DT, 4.375 * DT])
    assert np.array_equal(v[-1], [[6.0, 0.0, 0.0], [6.0, 0.0, 0.0]])  # exactly there, no overshoot


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError):
        JerkLimitedShaper(1, DT, 3.5, 0.0)
    with pytest.raises(ValueError):
        JerkLimitedShaper(1, DT, 3.5, 10.0, settle_tau=0.001)
    with pytest.raises(ValueError):
        SlewShaper(1, 0.0, 3.5)
