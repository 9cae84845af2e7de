"""The reference's slew and acceleration feed-forward (controllers/planning/reference.py): braking first,
the feed-forward the reference's own acceleration, low-passed. Fast: kernels and planner ticks, no simulation."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.planning.formation import PAPER_TREE
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.planner import SwarmPlanner
from swarm_mj.controllers.planning.planner_config import PlannerConfig
from swarm_mj.controllers.planning.reference import reference_accel, reference_slew
from swarm_mj.controllers.planning.state import FormationSpec

V_OFFSETS = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]], float)
DV = 4.375 * 0.02  # m/s per tick: a follower's slew (accel_max 3.5 x 1.25) at the planner's 50 Hz


@pytest.mark.parametrize("slew", [reference_slew, reference_slew.py_func], ids=["compiled", "python"])
def test_the_slew_brakes_before_it_turns(slew):
    V = np.array([[5.0, 0.0, 0.0], [5.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    v_des = np.array([[3.0, 3.0, 0.0], [6.0, 3.0, 0.0], [1.02, 0.01, 0.0]])  # brake+turn, speed up+turn, small
    v_old, da = np.zeros((3, 3)), np.zeros((3, 3))
    slew(V, v_des, v_old, np.full(3, DV), da)
    np.testing.assert_allclose(v_old[:, 0], [5.0, 5.0, 1.0])
    # slowing down takes the whole budget: no turn this tick (a uniform scaling braked at 2.4 of 4.4 m/s^2)
    np.testing.assert_allclose(da[0], [-DV, 0.0, 0.0], atol=1e-15)
    # no slowing: the change scaled to the budget, its direction kept
    np.testing.assert_allclose(da[1], DV * np.array([1.0, 3.0, 0.0]) / np.sqrt(10.0), rtol=1e-12)
    np.testing.assert_array_equal(da[2], v_des[2] - [1.0, 0.0, 0.0])  # within the budget: taken whole
    np.testing.assert_allclose(V, v_old + da, rtol=0, atol=1e-15)
    # a change that slows a little and turns a lot: the slowing whole, the turn gets what is left
    V, v_des = np.array([[5.0, 0.0, 0.0]]), np.array([[4.97, 3.0, 0.0]])
    slew(V, v_des, np.zeros((1, 3)), np.array([DV]), da[:1])
    assert da[0, 0] == pytest.approx(-0.03) and np.hypot(*da[0, :2]) == pytest.approx(DV)


def _planner(**params) -> SwarmPlanner:
    start, goal = np.array([0.0, 0.0, 1.0]), np.array([30.0, 0.0, -3.0])  # a goal under the 1 m floor
    cfg = PlannerConfig(**params)
    return SwarmPlanner(cfg, FormationSpec(V_OFFSETS, np.array(PAPER_TREE), start, goal, 0.5),
                        ObstacleField.empty(), 0.02)


@pytest.mark.parametrize("tau,worst", [(0.1, 0.05), (0.0, -2.5)], ids=["feed-forward", "slew-raw"])
def test_at_the_altitude_floor_the_feed_forward_does_not_pull_down(tau, worst):
    """The ground held v_ref's descent at 0 while the slew's -4.4 m/s^2 went on as the feed-forward: the
    vehicle sat 0.27 m under its reference, its integrator wound up (forest_denser seed 26's contact)."""
    p = _planner(accel_ff_tau=tau)
    pos = np.array([[0.0, 0.0, 1.0]]) + V_OFFSETS
    p.reset(pos)
    az = []
    for k in range(100):  # 2 s, the vehicles exactly on their references
        out = p.step(0.02 * k, p.st.p_ref.copy(), p.st.v_ref.copy())
        az.append(out.acc_sp[:, 2].min())
    assert np.all(p.st.p_ref[:, 2] >= 1.0 - 1e-12) and np.all(out.vel_sp[:, 2] >= -1e-12)
    if tau > 0.0:
        assert min(az[50:]) > -worst and max(az[50:]) < worst, az[50:]  # no acceleration the reference lacks
    else:
        assert min(az[50:]) < worst  # the slew's raw value (the paper variants): what the fix removes


def test_the_feed_forward_is_low_passed_and_bounded():
    V, v_old = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), np.zeros((2, 3))  # row 0: 1 m/s in one tick
    v_slew = V.copy()
    V[1] = [5.0, 0.0, 0.0]  # row 1: a limit changed v_ref after the slew by 5 m/s in one tick
    acc, acc_f, a_ref = np.array([[50.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), np.zeros((2, 3)), np.zeros((2, 3))
    alpha = 0.02 / (0.1 + 0.02)
    reference_accel(V, v_slew, v_old, np.full(2, DV), 50.0, alpha, acc_f, acc, a_ref)
    np.testing.assert_allclose(a_ref[:, 0], [50.0, DV * 50.0])  # untouched row: the slew's; the other: bounded
    np.testing.assert_allclose(acc[:, 0], alpha * a_ref[:, 0])  # one tick of the 0.1 s low-pass
    for _ in range(60):
        acc[:] = [[50.0, 0.0, 0.0], [0.0, 0.0, 0.0]]  # the slew's value, every tick
        reference_accel(V, v_slew, v_old, np.full(2, DV), 50.0, alpha, acc_f, acc, a_ref)
    np.testing.assert_allclose(acc[:, 0], [50.0, DV * 50.0], rtol=1e-4)
