"""The paper's formulas pinned to hand-computed values (on the oracle tests/oracles/apf.py), and every
force stage's kernel checked against the oracle (docs/apf_math.md), compiled and interpreted.

A sign flip or a wrong factor in a stage's kernel (e.g. the Ge-Cui F_rep2 term) makes one of the
`*_stage_equals_reference` tests fail; they are fast (no simulation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_mj.controllers.planning.attraction import AttractiveField
from swarm_mj.controllers.planning.formation import PAPER_TREE
from swarm_mj.controllers.planning.obstacle_repulsion import GeCuiRepulsion, KhatibRepulsion
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.planner import SwarmPlanner
from swarm_mj.controllers.planning.planner_config import PAPER_VARIANT, PlannerConfig
from swarm_mj.controllers.planning.state import FormationSpec
from swarm_mj.controllers.planning.trap_detection import ForceTrapDetector
from swarm_mj.controllers.planning.uav_repulsion import KhatibPairRepulsion, PaperPairRepulsion
from swarm_mj.controllers.planning.virtual_targets import VirtualTargets
from oracles import apf

V_OFFSETS = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]], float)
START = np.array([0.0, 0.0, 2.0])
GOAL = np.array([30.0, 0.0, 2.0])
FIELD = ObstacleField(np.array([[10.0, 1.0, 0.5, 6.0], [12.0, -2.0, 0.8, 6.0]]),
                      np.array([[11.0, 3.5, 2.0, 0.5, 1.0, 3.0, 0.3]]), np.array([[9.0, -1.0, 2.5, 0.6]]),
                      ("c0", "c1", "b0", "s0"))


# --- the formulas, hand-computed ------------------------------------------------------------------
def test_attraction_hand_value() -> None:
    f = apf.attraction(np.array([[1.0, 2.0, 3.0]]), np.array([4.0, 6.0, 3.0]), K=100.0)
    np.testing.assert_allclose(f, [[300.0, 400.0, 0.0]])


def test_khatib_hand_values() -> None:
    # eta (1/rho - 1/rho0) / rho^2 along n: rho = 1 -> 50 * 0.8 = 40; rho = 2 -> 50 * 0.3 / 4 = 3.75; rho > rho0 -> 0
    n = np.array([[[1.0, 0, 0]], [[0, 1.0, 0]], [[0, 0, 1.0]]])
    f = apf.repulsion_traditional(np.array([[1.0], [2.0], [5.5]]), n, eta=50.0, rho0=5.0)
    np.testing.assert_allclose(f, [[40.0, 0, 0], [0, 3.75, 0], [0, 0, 0]])


@pytest.mark.parametrize("bounded, f1, f2", [(False, 160.0, 12.8), (True, 32.0, 0.512)])
def test_ge_cui_hand_values(bounded: bool, f1: float, f2: float) -> None:
    """rho = 1, rho_g = 10, L = 5, m = 2: q = 4, a = 0.8.
    literal: F1 = eta a / rho^2 q = 160, F2 = 1/2 eta a^2 m q / rho_g = 12.8;
    bounded: w = q/(1+q) = 0.8 -> F1 = 32, dw/drho_g = (m q / rho_g)/(1+q)^2 = 0.032 -> F2 = 0.512."""
    pos = np.array([[0.0, 0.0, 0.0]])
    goal = np.array([10.0, 0.0, 0.0])  # n_RG = +x
    normal = np.array([[[0.0, 1.0, 0.0]]])  # n_OR = +y
    f = apf.repulsion_improved(pos, goal, np.array([[1.0]]), normal, eta=50.0, rho0=5.0, m=2.0, length=5.0,
                               bounded=bounded)
    np.testing.assert_allclose(f, [[f2, f1, 0.0]], rtol=1e-12)


def test_paper_inter_uav_law_hand_values() -> None:
    """F = eta cos(l) below l_safe, followers only: two followers 0.6 m apart feel 10 cos 0.6 = 8.2534."""
    pos = np.array([[0.0, 0.0, 2.0], [5.0, 0.0, 2.0], [5.6, 0.0, 2.0], [0.5, 0.0, 2.0]])  # 0 = leader
    f = apf.inter_uav_repulsion_paper(pos, eta_uav=10.0, l_safe=1.0, kappa=0.0)
    m = 10.0 * math.cos(0.6)
    np.testing.assert_allclose(f, [[0, 0, 0], [-m, 0, 0], [m, 0, 0], [0, 0, 0]], atol=1e-12)  # leader pair: none
    assert abs(m - 8.253356149) < 1e-8


def test_twist_hand_value() -> None:
    """d = (0.6, 0, 0), kappa = 0.5, i < j: f = [0.6 + 0.5 (tie +1), 0 + 0.5 sgn 0.6, 0 + 0.5 (tie +1)]."""
    d = np.zeros((2, 2, 3))
    d[0, 1] = [0.6, 0.0, 0.0]
    d[1, 0] = [-0.6, 0.0, 0.0]
    u = apf.twist_directions(d, 0.5)
    np.testing.assert_allclose(u[0, 1], np.array([1.1, 0.5, 0.5]) / math.sqrt(1.71), rtol=1e-12)
    np.testing.assert_allclose(u[1, 0], -u[0, 1], rtol=1e-12)  # antisymmetric


def test_force_trap_detector_hand_values() -> None:
    assert apf.trapped_by_force(np.array([[0.05, 0.05, 0.0], [0.2, 0.0, 0.0], [0.0, 0.0, 0.0999]]), 0.1).tolist() == [
        True, False, True]


# --- the stages against the references ------------------------------------------------------------
def _planner(field: ObstacleField = FIELD, kind: str = "improved", compiled: bool = True, **params) -> SwarmPlanner:
    cfg = PlannerConfig(kind=kind, **params)
    return SwarmPlanner(cfg, FormationSpec(V_OFFSETS, np.array(PAPER_TREE), START, GOAL, 0.5), field, 0.02,
                        compiled=compiled)


COMPILED = pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "interpreted"])


def _place(p: SwarmPlanner, x: np.ndarray, targets: np.ndarray | None = None) -> None:
    """Put the reference points (and measured positions) at x; targets default to the goal slots."""
    st = p.st
    st.p_ref[:] = x
    st.pos = x.copy()
    st.slot_v[:] = st.goal_slots
    st.targets[:] = st.goal_slots if targets is None else targets
    st.measure_targets()
    p.obstacle_geometry.refilter = True
    p.obstacle_geometry.update(st)
    p.pair_geometry.update(st)
    st.force[:] = 0.0


def _near_points(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform([7.0, -4.0, 1.0], [14.0, 5.0, 3.5], size=(5, 3))


@pytest.mark.parametrize("bounded", [True, False])
@pytest.mark.parametrize("margin", [0.0, 0.4])
@COMPILED
def test_ge_cui_stage_equals_reference(bounded: bool, margin: float, compiled: bool) -> None:
    p = _planner(goal_weight_bounded=bounded, obstacle_margin=margin, compiled=compiled)
    stage = p.stage(GeCuiRepulsion)
    cfg = p.config
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(30):
        x = _near_points(rng)
        _place(p, x)
        if not p.obstacle_geometry.near:
            continue
        stage.force(0.0, p.st)
        dist, normal = FIELD.surface_distance(x)
        ref = apf.repulsion_improved(x, p.st.goal_slots, dist, normal, cfg.eta, cfg.rho0, cfg.m,
                                     cfg.goal_weight_length, margin, cfg.rep_cap, bounded)
        np.testing.assert_allclose(p.st.force, ref, rtol=1e-9, atol=1e-9)
        checked += float(np.abs(ref).max() > 1.0)
    assert checked >= 20  # the cases exercised a real force


@COMPILED
def test_khatib_stage_equals_reference(compiled: bool) -> None:
    p = _planner(kind="traditional", obstacle_margin=0.4, compiled=compiled)
    stage = p.stage(KhatibRepulsion)
    cfg = p.config
    rng = np.random.default_rng(2)
    for _ in range(20):
        x = _near_points(rng)
        _place(p, x)
        stage.force(0.0, p.st)
        dist, normal = FIELD.surface_distance(x)
        ref = apf.repulsion_traditional(dist, normal, cfg.eta, cfg.rho0, 0.4)
        np.testing.assert_allclose(p.st.force, ref, rtol=1e-9, atol=1e-9)


def _pair_cases(rng: np.random.Generator) -> list[np.ndarray]:
    cases = [rng.uniform([0, -1.5, 1.5], [2, 1.5, 2.5], size=(5, 3)) for _ in range(20)]
    cases.append(np.array([[0, 0, 2.0], [1.0, 0, 2.0], [0.5, 0, 2.0], [0.5, 0.8, 2.0], [5, 5, 2.0]]))  # ties
    return cases


@COMPILED
def test_khatib_pair_stage_equals_reference(compiled: bool) -> None:
    p = _planner(field=ObstacleField.empty(), compiled=compiled)
    stage, cfg = p.stage(KhatibPairRepulsion), p.config
    for x in _pair_cases(np.random.default_rng(5)):
        _place(p, x)
        stage.force(0.0, p.st)
        ref = apf.inter_uav_repulsion(x, cfg.eta_uav, cfg.uav_influence, cfg.uav_core, cfg.kappa, cfg.uav_cap)
        np.testing.assert_allclose(p.st.force, ref, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("kind", ["improved", "traditional"])
def test_paper_pair_stage_equals_reference(kind: str) -> None:
    p = _planner(field=ObstacleField.empty(), kind=kind, uav_repulsion="paper")
    stage, cfg = p.stage(PaperPairRepulsion), p.config
    kappa = cfg.kappa if kind == "improved" else 0.0
    hits = 0
    for x in _pair_cases(np.random.default_rng(6)):
        _place(p, x)
        stage.force(0.0, p.st)
        ref = apf.inter_uav_repulsion_paper(x, cfg.eta_uav, cfg.l_safe, kappa)
        np.testing.assert_allclose(p.st.force, ref, rtol=1e-10, atol=1e-12)
        hits += float(np.abs(ref).max() > 0.0)
    assert hits >= 10


@pytest.mark.parametrize("saturate", [False, True])
@COMPILED
def test_attraction_stage(saturate: bool, compiled: bool) -> None:
    p = _planner(attraction_saturation=saturate, compiled=compiled)
    x = np.random.default_rng(3).uniform(-5, 5, size=(5, 3)) + START
    _place(p, x)
    p.stage(AttractiveField).force(0.0, p.st)
    ref = apf.attraction(x, p.st.goal_slots, p.config.K)
    if saturate:  # horizontal part saturated at the cap, vertical part clipped
        cap = p.config.attraction_cap
        ref[:, :2] = apf.saturate(ref[:, :2], cap)
        ref[:, 2] = np.clip(ref[:, 2], -cap, cap)
    np.testing.assert_allclose(p.st.force, ref, rtol=1e-12)


@pytest.mark.parametrize("law", ["potential", "force"])
def test_virtual_target_is_added_in_paper_mode(law: str) -> None:
    """Paper: F_total = F_rep + F_att + F_vir with Table 1's phi = 10 (phi_scale 1); F_vir = -phi (X - X_v)
    (the potential's gradient) or the printed 1/2 phi d^2 along X_v - X (the force reading)."""
    p = _planner(**(PAPER_VARIANT | {"vt_law": law}))
    vt = p.stage(VirtualTargets)
    x = np.random.default_rng(4).uniform([7, -4, 1.5], [14, 5, 3], size=(5, 3))
    _place(p, x)
    base_stages = [s for s in p.stages if hasattr(s, "force") and s is not vt]
    for s in base_stages:
        s.force(0.0, p.st)
    without = p.st.force.copy()
    vt.pos[:] = x + np.array([0.0, 5.0, 0.0])
    vt.engaged[:] = [True, False, True, False, False]
    vt.any = True
    _place(p, x)
    for f in p._force:
        f(0.0, p.st)
    added = apf.virtual_target_attraction(x, vt.pos, p.config.phi * p.config.phi_scale)
    if law == "force":  # 1/2 phi d^2 in the direction of X_v - X: the gradient's phi d, times d / 2
        added *= 0.5 * np.linalg.norm(vt.pos - x, axis=1)[:, None]
    added[~vt.engaged] = 0.0
    assert p.config.phi * p.config.phi_scale == 10.0
    np.testing.assert_allclose(p.st.force, without + added, rtol=1e-12, atol=1e-9)


@COMPILED
def test_virtual_target_replaces_attraction_in_engineered_mode(compiled: bool) -> None:
    p = _planner(compiled=compiled)
    vt = p.stage(VirtualTargets)
    x = np.random.default_rng(7).uniform([0, -4, 1.5], [4, 4, 3], size=(5, 3))  # far from obstacles
    vt.pos[:] = x + np.array([0.0, 3.0, 0.0])
    vt.engaged[:] = True
    vt.any = True
    _place(p, x)
    p.stage(AttractiveField).force(0.0, p.st)
    vt.force(0.0, p.st)
    ref = apf.saturate(apf.virtual_target_attraction(x, vt.pos, p.config.phi * p.config.phi_scale),
                       p.config.attraction_cap)
    np.testing.assert_allclose(p.st.force, ref, rtol=1e-12)


def test_force_trap_detector_stage() -> None:
    p = _planner(trap_detector="force")
    det = p.stage(VirtualTargets).detector
    assert isinstance(det, ForceTrapDetector)
    _place(p, START + V_OFFSETS + np.array([5.0, 0, 0]))
    p.st.force[:] = [[0.05, 0, 0], [0.5, 0, 0], [0.0, 0.09, 0], [0, 0, 0], [3, 0, 0]]
    p.st.targets[:] = p.st.p_ref  # on the target: a zero force is no trap
    p.st.targets[0] = GOAL
    p.st.targets[2] = GOAL
    p.st.measure_targets()
    assert det.candidates(p.st, p.st.v_des).tolist() == [True, False, True, False, False]
