"""ORCA (controllers/planning/orca_kernel.py) and the CBF safety filter (cbf_kernel.py, cbf_filter.py):
their defining properties checked against independent geometry, and their closed-loop outcomes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from swarm_mj.controllers.planning.cbf_kernel import cbf_filter, project_qp
from swarm_mj.controllers.planning.compiled_sdf import pack
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.orca_kernel import orca_velocities

EMPTY = pack(ObstacleField.empty())
# agent radius, obstacle radius, tau, tau_obstacle, dt, v_max, neighbour dist, obstacle reach
PRM = np.array([0.5, 0.8, 2.0, 1.0, 0.02, 3.0, 20.0, 8.0])


def orca2(pos, vel, v_pref, field=EMPTY, prm=PRM):
    n = len(pos)
    nb_pos = np.broadcast_to(pos, (n, n, 3)).copy()
    nb_vel = np.broadcast_to(vel, (n, n, 3)).copy()
    out, act = np.zeros((n, 2)), np.zeros(n, np.int64)
    orca_velocities(pos, vel, nb_pos, nb_vel, ~np.eye(n, dtype=bool), v_pref, field[0], field[1], prm, out, act)
    return out


def closest_in(p_rel, v_rel, horizon):
    """Least distance of p_rel + v_rel t over t in [0, horizon] (independent of the kernel's geometry)."""
    vv = v_rel @ v_rel
    t = 0.0 if vv < 1e-12 else min(max(-(p_rel @ v_rel) / vv, 0.0), horizon)
    return float(np.linalg.norm(p_rel + v_rel * t))


def test_orca_pair_new_velocities_leave_the_truncated_velocity_obstacle():
    """ORCA's guarantee: when both agents take their new velocities, they do not come closer than the
    combined radius within tau (each took half of the avoidance). 400 random feasible encounters."""
    rng = np.random.default_rng(3)
    worst, checked = math.inf, 0
    for _ in range(400):
        pos = np.zeros((2, 3))
        pos[1, :2] = rng.uniform(-6, 6, 2)
        if np.linalg.norm(pos[1, :2]) < 1.2:
            continue
        vel = np.zeros((2, 3))
        vel[:, :2] = rng.uniform(-2, 2, (2, 2))
        pref = rng.uniform(-2, 2, (2, 2))
        new = orca2(pos, vel, pref)
        if np.linalg.norm(new, axis=1).max() > PRM[5] - 1e-6:  # on the speed disc: the LP may have relaxed
            continue
        checked += 1
        worst = min(worst, closest_in(pos[1, :2] - pos[0, :2], new[1] - new[0], PRM[2]))
    assert checked > 200
    assert worst >= 2 * PRM[0] - 1e-6, worst


def test_orca_head_on_pair_passes_without_contact():
    """Two agents swapping places head-on (a symmetric encounter), flown as single integrators at 50 Hz:
    both arrive and never come within the combined radius 1.0 m."""
    pos = np.array([[0.0, 0.0, 2.0], [10.0, 0.001, 2.0]])
    goal = pos[::-1, :2].copy()
    vel = np.zeros((2, 3))
    dmin = math.inf
    for _ in range(1500):
        to = goal - pos[:, :2]
        d = np.linalg.norm(to, axis=1, keepdims=True)
        pref = to / np.maximum(d, 1e-9) * np.minimum(2.0, d)
        vel[:, :2] = orca2(pos, vel, pref)
        pos[:, :2] += vel[:, :2] * PRM[4]
        dmin = min(dmin, float(np.linalg.norm(pos[0] - pos[1])))
    assert dmin >= 1.0 - 1e-3, dmin
    assert np.linalg.norm(pos[:, :2] - goal, axis=1).max() < 0.05


def test_orca_obstacle_half_plane_stops_short_of_a_wall():
    """An agent driven straight at a wall face keeps its surface distance >= obstacle radius 0.8 m."""
    wall = ObstacleField(np.zeros((0, 4)), np.array([[5.0, 0.0, 3.0, 0.5, 5.0, 3.0, 0.0]]), np.zeros((0, 4)), ("w",))
    f = pack(wall)
    pos = np.array([[0.0, 0.0, 2.0]])
    vel = np.zeros((1, 3))
    for _ in range(1000):
        vel[:, :2] = orca2(pos, vel, np.array([[3.0, 0.0]]), f)
        pos[:, :2] += vel[:, :2] * PRM[4]
    d = wall.min_distance(pos)[0]
    assert 0.8 - 1e-6 <= d < 0.9, d


def test_cbf_qp_is_the_exact_projection():
    """project_qp against SciPy's SLSQP on 300 random feasible QPs: the same optimum to 1e-6."""
    rng = np.random.default_rng(0)
    worst, n_feasible = 0.0, 0
    for _ in range(300):
        m = int(rng.integers(1, 7))
        A = rng.normal(size=(m, 3))
        A /= np.linalg.norm(A, axis=1)[:, None]
        b, v0, out = rng.normal(size=m), rng.normal(size=3) * 2, np.zeros(3)
        viol = project_qp(A, b, m, v0, out)
        ref = minimize(lambda v: ((v - v0) ** 2).sum(), v0, method="SLSQP", options={"ftol": 1e-12},
                       constraints=[{"type": "ineq", "fun": lambda v: A @ v - b}])
        if viol == 0.0 and ref.success:
            n_feasible += 1
            assert (A @ out - b).min() >= -1e-9
            worst = max(worst, abs(((out - v0) ** 2).sum() - ref.fun))
    assert n_feasible > 150 and worst < 1e-6, (n_feasible, worst)


def test_cbf_keeps_barriers_nonnegative_on_scripted_approaches():
    """A UAV commanded at 4 m/s straight at a column and at a hovering neighbour, integrated at 50 Hz:
    h = distance - margin never goes negative (discrete CBF: h_k+1 >= (1 - alpha dt) h_k for a convex
    obstacle); without the filter both would be hit."""
    col = ObstacleField(np.array([[6.0, 0.0, 1.0, 6.0]]), np.zeros((0, 7)), np.zeros((0, 4)), ("c",))
    kind, par = pack(col)
    alpha, d_o, d_p, dt = 1.0, 0.5, 0.9, 0.02
    prm = np.array([alpha, d_o, d_p, 8.0])
    pos = np.array([[0.0, 0.0, 2.0], [0.0, 6.0, 2.0], [6.0, 6.0, 2.0]])  # UAV 3 hovers: UAV 2 flies at it
    v_nom = np.array([[4.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    v, h, ch = np.zeros((3, 3)), np.zeros(3), np.zeros(3, dtype=bool)
    h_obst, h_pair, changed = [], [], 0
    for _ in range(400):
        nb = np.broadcast_to(pos, (3, 3, 3)).copy()
        cbf_filter(pos, pos, v_nom, nb, nb, ~np.eye(3, dtype=bool), np.zeros(3), kind, par, prm, v, h, ch)
        pos += v * dt
        changed += int(ch[0])
        h_obst.append(col.min_distance(pos[:1])[0] - d_o)
        h_pair.append(np.linalg.norm(pos[1] - pos[2]) - d_p)
    assert min(h_obst) >= -1e-9 and min(h_pair) >= -1e-9, (min(h_obst), min(h_pair))
    assert min(h_obst) < 0.05 and min(h_pair) < 0.15  # it did approach the barriers (the pair at rate alpha / 2)
    assert changed > 50


def test_cbf_leaves_a_safe_command_untouched():
    """Far from everything the filter is the identity (so it changes nothing of a safe flight)."""
    pos = np.array([[0.0, 0.0, 2.0], [0.0, 5.0, 2.0]])
    v_nom = np.array([[3.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    v, h, ch = np.zeros((2, 3)), np.zeros(2), np.zeros(2, dtype=bool)
    nb = np.broadcast_to(pos, (2, 2, 3)).copy()
    cbf_filter(pos, pos + 0.5 * v_nom, v_nom, nb, nb + 0.5 * v_nom[None], ~np.eye(2, dtype=bool), np.zeros(2),
               *EMPTY, np.array([1.0, 0.5, 0.9, 8.0]), v, h, ch)
    assert not ch.any() and np.array_equal(v, v_nom)


def test_cbf_constrains_by_the_present_face_when_the_prediction_rounds_a_corner():
    """A UAV 0.43 m in front of a block's face (normal -x), carried sideways so that its predicted point
    has rounded the corner (nearest face there: -y), commanded at 10 m/s into the first face (the
    dense_gap contact under moderate turbulence): the filtered velocity must not approach that face
    faster than the barrier allows, v . n >= -alpha h with h the smaller of the two points' values."""
    box = ObstacleField(np.zeros((0, 4)), np.array([[14.0, 4.2, 3.0, 1.5, 1.5, 3.0, 0.0]]), np.zeros((0, 4)), ("b",))
    kind, par = pack(box)
    alpha, d_o = 1.0, 0.5
    prm = np.array([alpha, d_o, 0.9, 8.0])
    pos = np.array([[12.07, 2.9, 2.0]])  # 0.43 m before the x = 12.5 face, 0.2 m inside its y-extent
    ahead = np.array([[12.4, 2.6, 2.0]])  # round the corner: 0.1 m below the y = 2.7 face
    v_nom = np.array([[9.9, -1.2, 0.1]])
    v, h, ch = np.zeros((1, 3)), np.zeros(1), np.zeros(1, dtype=bool)
    cbf_filter(pos, ahead, v_nom, pos[None].copy(), ahead[None].copy(), np.zeros((1, 1), dtype=bool), np.zeros(1),
               kind, par, prm, v, h, ch)
    h_min = min(box.min_distance(pos)[0], box.min_distance(ahead)[0]) - d_o
    assert ch[0] and h[0] == pytest.approx(h_min, abs=1e-9)
    assert -v[0, 0] >= -alpha * h_min - 1e-9, v  # along the present face's normal (-1, 0, 0)
    assert v[0, 0] < 0.0  # h < 0 there: it backs away from the face it was sliding along


@pytest.mark.slow
def test_paper_variant_with_cbf_flies_without_contact():
    """The paper's method as printed hits the wall of target_behind_obstacle; inside the CBF filter the
    same planner touches nothing (it does not arrive: the filter keeps it safe, not clever)."""
    from swarm_mj.run import runner

    bare = runner.prepare("target_behind_obstacle", variant="paper", seed=0)
    assert runner.fly(bare).status == "collision"
    p = runner.prepare("target_behind_obstacle", variant="paper", seed=0, safety="cbf")
    r = runner.fly(p)
    m = runner.metrics_of(p, r)
    assert r.contacts == [] and r.status != "collision", r.reason
    assert m["safety"] == "cbf" and m["cbf_time_on_barrier_s"] > 1.0
    assert m["min_obstacle_clearance_m"] > 0.3


@pytest.mark.slow
def test_orca_reaches_target_behind_obstacle_without_contact():
    from swarm_mj.run import runner

    p = runner.prepare("target_behind_obstacle", planner="orca", seed=0)
    r = runner.fly(p)
    m = runner.metrics_of(p, r)
    assert r.status == "reached" and r.contacts == [], r.reason
    assert m["planner"] == "orca" and m["min_inter_uav_distance_m"] > 0.9 and m["min_obstacle_clearance_m"] > 0.8


@pytest.mark.slow
def test_cbf_keeps_the_traditional_planner_off_a_column_it_passes_fast():
    """random_forest, seed 0, undisturbed: the paper's traditional APF touches a column; inside the filter
    with the barrier's gradient at the predicted point (0.5 s ahead, already past the column at 2.2 m/s)
    it still did. With the present gradient it touches nothing (docs/baselines.md)."""
    from swarm_mj.run import runner

    p = runner.prepare("random_forest", planner="traditional", variant="paper", seed=0, safety="cbf")
    r = runner.fly(p)
    m = runner.metrics_of(p, r)
    assert r.contacts == [] and r.status != "collision", r.reason
    assert m["min_obstacle_clearance_m"] > 0.5 and m["cbf_time_on_barrier_s"] > 1.0


def test_sweep_crosses_safety_and_disturbance_axes():
    """--safety and --disturbances are sweep axes; ORCA has no variants (flown once per combination)."""
    from swarm_mj.campaign.sweep import plan, record_head

    items = plan(["open_field"], [0], ["improved", "orca"], ["engineered", "paper"], 5.0,
                 safeties=["none", "cbf"], disturbances=["none", "severe"])
    assert len(items) == (2 + 1) * 2 * 2 and len({i.key for i in items}) == len(items)
    assert {i.variant for i in items if i.planner == "orca"} == {None}
    heads = [record_head(i) for i in items]
    assert {h["planner"] for h in heads} == {"improved", "improved+cbf", "orca", "orca+cbf"}
    assert {h["disturbance"] for h in heads} == {"none", "severe"}


def test_sweep_pins_a_planners_variant_with_at():
    """--planners traditional@paper flies the traditional planner in the paper variant only, beside
    the other planners' --variants; a bad pin is one clear InputError."""
    from swarm_mj.errors import InputError
    from swarm_mj.campaign.sweep import plan

    items = plan(["open_field"], [0], ["traditional@paper", "improved", "orca"], ["engineered", "adapted"], 5.0)
    assert sorted((i.planner, i.variant) for i in items) == [
        ("improved", "adapted"), ("improved", "engineered"), ("orca", None), ("traditional", "paper")]
    assert "open_field|traditional|paper|0" in {i.key for i in items}
    for bad in (["traditional@papr"], ["orca@paper"], ["improved", "improved@paper"]):
        with pytest.raises(InputError, match="--planners"):
            plan(["open_field"], [0], bad, ["engineered"], 5.0)


def test_cbf_commands_v_safe_without_the_planners_acceleration_feed_forward():
    """A UAV the filter changes flies v_safe: its acceleration feed-forward is dropped, also the part
    orthogonal to the change (here 8 m/s^2 down beside a column the QP slows it for: the filter once
    kept that part, and such parts drove UAVs into columns); an unchanged UAV keeps the planner's setpoints."""
    from swarm_mj.controllers.planning.cbf_filter import CbfSafety
    from swarm_mj.controllers.protocols import Setpoints

    class Straight:  # a planner that flies both UAVs at 3 m/s along +x, accelerating down
        def reset(self, pos):
            pass

        def step(self, t, pos, vel):
            sp = Setpoints.zeros(2)
            sp.pos_sp[:] = pos
            sp.vel_sp[:] = (3.0, 0.0, 0.0)
            sp.acc_sp[:] = (0.0, 0.0, -8.0)
            return sp

    col = ObstacleField(np.array([[6.0, 0.0, 0.5, 6.0]]), np.zeros((0, 7)), np.zeros((0, 4)), ("c",))
    f = CbfSafety(Straight(), col, 2, 0.02, 0.358)
    pos = np.array([[4.8, 0.0, 2.0], [0.0, 20.0, 2.0]])  # UAV 1 0.7 m from the column's surface
    f.reset(pos)
    out = f.step(0.0, pos, np.array([[3.0, 0.0, 0.0], [3.0, 0.0, 0.0]]))
    v1 = out.vel_sp[0] + np.asarray(f.params.position_gain) * (out.pos_sp[0] - pos[0])
    assert f._changed[0] and not f._changed[1]
    assert v1[0] < 0.5 and np.allclose(v1, f._v[0])  # the commanded velocity is v_safe
    assert np.array_equal(out.acc_sp[0], np.zeros(3)) and np.array_equal(out.acc_sp[1], [0.0, 0.0, -8.0])
