"""Unit tests of the APF force terms (the oracle tests/oracles/apf.py) and the rows kernels against it."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.rows import saturate_rows
from oracles import apf

ETA, RHO0, L, MARGIN = 50.0, 5.0, 5.0, 0.4

FIELDS = {
    "cylinder": ObstacleField(np.array([[0.0, 0.0, 1.5, 6.0]]), np.zeros((0, 7)), np.zeros((0, 4)), ("c",)),
    "box": ObstacleField(np.zeros((0, 4)), np.array([[0.0, 0.0, 3.0, 0.5, 2.0, 3.0, 0.3]]), np.zeros((0, 4)), ("b",)),
    "sphere": ObstacleField(np.zeros((0, 4)), np.zeros((0, 7)), np.array([[0.0, 0.0, 2.0, 1.0]]), ("s",)),
    "mixed": ObstacleField(
        np.array([[3.0, 1.0, 0.5, 6.0]]), np.array([[-2.0, 0.0, 3.0, 0.5, 2.0, 3.0, 0.0]]),
        np.array([[0.0, 3.0, 2.0, 0.8]]), ("c", "b", "s"),
    ),
}


def _random_points(field: ObstacleField, rng: np.random.Generator, count: int) -> np.ndarray:
    """Points inside the influence region but well outside the margin and off the SDF's ridges."""
    pts = []
    while len(pts) < count:
        p = rng.uniform([-6, -6, 0.5], [6, 6, 4.5], size=(1, 3))
        d = field.surface_distance(p)[0][0]
        if np.all(d > MARGIN + 0.3) and np.any(d < RHO0 + MARGIN - 0.3) and not np.any(
            np.abs(d - (RHO0 + MARGIN)) < 0.3
        ):
            pts.append(p[0])
    return np.array(pts)


def _ridge_free(field: ObstacleField, p: np.ndarray, h: float) -> bool:
    """The finite-difference stencil stays on one smooth patch of the SDF (normal barely changes)."""
    _, n0 = field.surface_distance(p[None, :])
    for ax in range(3):
        for sgn in (-1, 1):
            q = p.copy()
            q[ax] += sgn * 10 * h
            _, n1 = field.surface_distance(q[None, :])
            if np.min(np.einsum("kc,kc->k", n0[0], n1[0])) < 1.0 - 1e-4:
                return False
    return True


@pytest.mark.parametrize("shape", list(FIELDS))
@pytest.mark.parametrize("m", [1.0, 2.0, 3.0])
def test_ge_cui_force_is_minus_gradient(shape: str, m: float) -> None:
    field = FIELDS[shape]
    rng = np.random.default_rng(1)
    goal = np.array([8.0, 1.0, 2.0])
    h = 1e-5
    checked = 0
    for p in _random_points(field, rng, 40):
        if not _ridge_free(field, p, h):
            continue
        dist, normal = field.surface_distance(p[None, :])
        f = apf.repulsion_improved(p[None, :], goal, dist, normal, ETA, RHO0, m, L, MARGIN)[0]
        grad = np.zeros(3)
        for ax in range(3):
            e = np.zeros(3)
            e[ax] = h
            up = apf.repulsion_improved_potential((p + e)[None, :], goal, field.surface_distance((p + e)[None, :])[0], ETA, RHO0, m, L, MARGIN)
            dn = apf.repulsion_improved_potential((p - e)[None, :], goal, field.surface_distance((p - e)[None, :])[0], ETA, RHO0, m, L, MARGIN)
            grad[ax] = (up[0] - dn[0]) / (2 * h)
        np.testing.assert_allclose(f, -grad, rtol=1e-4, atol=1e-6 * max(1.0, np.abs(grad).max()))
        checked += 1
    assert checked >= 10


def _terms(p: np.ndarray, goal: np.ndarray, field: ObstacleField, m: float) -> tuple[float, float]:
    """|F_rep1|, |F_rep2| separately (via eta-free decomposition: project on the goal direction)."""
    dist, normal = field.surface_distance(p[None, :])
    rho = apf.effective_distance(dist, MARGIN)
    a = np.where(rho <= RHO0, 1 / rho - 1 / RHO0, 0.0)
    rho_g = np.linalg.norm(goal - p)
    f1 = float(np.abs(ETA * a / rho**2 * (rho_g / L) ** m).sum())
    f2 = float(0.5 * m * ETA * (a**2).sum() * (rho_g / L) ** (m - 1) / L)
    # and the analytic sum equals F1 n_OR + F2 n_RG
    full = apf.repulsion_improved(p[None, :], goal, dist, normal, ETA, RHO0, m, L, MARGIN)[0]
    n_rg = (goal - p) / max(rho_g, 1e-12)
    expect = (ETA * a / rho**2 * (rho_g / L) ** m)[0] @ normal[0] + f2 * n_rg
    np.testing.assert_allclose(full, expect, rtol=1e-12, atol=1e-12)
    return f1, f2


def test_repulsion_vanishes_at_goal_for_m_above_one() -> None:
    field = FIELDS["cylinder"]
    goal = np.array([2.5, 0.0, 2.0])  # 1 m from the surface: the GNRON case
    for m in (1.5, 2.0, 3.0):
        prev = None
        for r in (1e-1, 1e-2, 1e-3):
            f1, f2 = _terms(goal + np.array([r, 0, 0]), goal, field, m)
            if prev is not None:
                assert f1 < prev[0] and f2 < prev[1]
            prev = (f1, f2)
        assert prev[0] < 1e-3 and prev[1] < 0.5
        dist, normal = field.surface_distance(goal[None, :])
        f = apf.repulsion_improved(goal[None, :], goal, dist, normal, ETA, RHO0, m, L, MARGIN)
        np.testing.assert_allclose(f, 0.0, atol=1e-12)


def test_rep2_constant_for_m_one() -> None:
    field = FIELDS["cylinder"]
    goal = np.array([2.5, 0.0, 2.0])
    # same obstacle distance (on a circle round the column), different goal distances
    vals = []
    for ang in (0.0, 0.5, 1.0, 2.0):
        p = np.array([3.0 * np.cos(ang), 3.0 * np.sin(ang), 2.0])
        vals.append(_terms(p, goal, field, 1.0)[1])
    np.testing.assert_allclose(vals, vals[0], rtol=1e-12)


def test_repulsion_zero_beyond_influence() -> None:
    field = FIELDS["mixed"]
    far = np.array([[30.0, 0.0, 2.0], [0.0, -30.0, 2.0], [0.0, 30.0, 2.0]])
    dist, normal = field.surface_distance(far)
    assert np.all(dist > RHO0 + MARGIN)
    goal = np.array([40.0, 0.0, 2.0])
    np.testing.assert_array_equal(apf.repulsion_traditional(dist, normal, ETA, RHO0, MARGIN), 0.0)
    np.testing.assert_array_equal(apf.repulsion_improved(far, goal, dist, normal, ETA, RHO0, 2.0, L, MARGIN), 0.0)
    # and just inside it is not
    near = np.array([[2.5 + RHO0 + MARGIN - 0.1 - 2.0, 0.0, 2.0]])
    d2, n2 = FIELDS["cylinder"].surface_distance(near)
    assert np.linalg.norm(apf.repulsion_traditional(d2, n2, ETA, RHO0, MARGIN)) > 0


def test_cap_respected() -> None:
    field = FIELDS["mixed"]
    rng = np.random.default_rng(0)
    pts = rng.uniform([-4, -4, 0.5], [4, 4, 4], size=(500, 3))
    dist, normal = field.surface_distance(pts)
    goal = np.array([40.0, 0.0, 2.0])
    f = apf.repulsion_improved(pts, goal, dist, normal, ETA, RHO0, 2.0, L, MARGIN, cap=1500.0)
    raw = apf.repulsion_improved(pts, goal, dist, normal, ETA, RHO0, 2.0, L, MARGIN)
    norms = np.linalg.norm(f, axis=1)
    assert norms.max() <= 1500.0 * (1 + 1e-12)
    assert np.linalg.norm(raw, axis=1).max() > 1500.0  # the cap actually bound somewhere
    big = np.linalg.norm(raw, axis=1) > 1500.0
    cos = np.einsum("nc,nc->n", f[big], raw[big]) / (norms[big] * np.linalg.norm(raw[big], axis=1))
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)  # direction kept
    u = apf.inter_uav_repulsion(np.array([[0, 0, 2.0], [0.75, 0, 2.0]]), 10.0, 1.3, 0.7, 0.5, 1500.0)
    assert np.linalg.norm(u, axis=1).max() <= 1500.0 * (1 + 1e-12)


def _head_on(kappa: float, steps: int = 1500) -> np.ndarray:
    """Two point-mass UAVs swapping places head-on along x under attraction + UAV repulsion."""
    pos = np.array([[-3.0, 0.0, 2.0], [3.0, 0.0, 2.0]])
    goal = pos[::-1].copy()
    traj = []
    for _ in range(steps):
        f = apf.saturate(apf.attraction(pos, goal, 100.0), 300.0)
        f += apf.inter_uav_repulsion(pos, 10.0, 1.3, 0.7, kappa, 1500.0)
        pos = pos + 0.01 * apf.saturate(0.01 * f, 3.0)
        traj.append(pos.copy())
    return np.array(traj)


def test_twist_resolves_symmetric_head_on() -> None:
    plain = _head_on(kappa=0.0)
    # plain repulsion: exact deadlock on the x axis, never passing
    np.testing.assert_array_equal(plain[:, :, 1:], np.array([0.0, 2.0])[None, None, :] * np.ones_like(plain[:, :, 1:]))
    assert plain[-1, 0, 0] < plain[-1, 1, 0]
    assert np.linalg.norm(plain[-1, 0] - plain[-1, 1]) > 0.8
    np.testing.assert_allclose(plain[-200:, 0], np.broadcast_to(plain[-1, 0], (200, 3)), atol=1e-6)  # stalled
    twisted = _head_on(kappa=0.5)
    assert twisted[-1, 0, 0] > 2.5 and twisted[-1, 1, 0] < -2.5  # swapped
    sep = np.linalg.norm(twisted[:, 0] - twisted[:, 1], axis=1)
    assert sep.min() > 0.72  # never touching (airframe tip to tip)


def test_tie_breaking_deterministic_and_antisymmetric() -> None:
    pos = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.5, 0.0, 2.0 + 1e-9]])
    a = apf.inter_uav_repulsion(pos, 10.0, 1.3, 0.7, 0.5, 1500.0)
    b = apf.inter_uav_repulsion(pos, 10.0, 1.3, 0.7, 0.5, 1500.0)
    np.testing.assert_array_equal(a, b)
    two = apf.inter_uav_repulsion(pos[:2], 10.0, 1.3, 0.7, 0.5, 1500.0)
    np.testing.assert_allclose(two[0], -two[1], atol=1e-12)  # pair forces opposite
    assert two[0, 2] > 0 and two[1, 2] < 0  # dz = 0 tie: the lower index goes up
    s = apf.tie_sign(np.array([[0.0, 1e-9], [-1e-9, 0.0]]), np.array([[False, True], [False, False]]), 1e-6)
    np.testing.assert_array_equal(s, [[-1.0, 1.0], [-1.0, -1.0]])


@pytest.mark.parametrize("shape", list(FIELDS))
def test_bounded_ge_cui_force_is_minus_gradient(shape: str) -> None:
    """The planner's bounded weight w = q/(1+q) keeps F = -grad U exactly (finite differences)."""
    field = FIELDS[shape]
    rng = np.random.default_rng(2)
    goal = np.array([8.0, 1.0, 2.0])
    h = 1e-5
    checked = 0
    for p in _random_points(field, rng, 30):
        if not _ridge_free(field, p, h):
            continue
        dist, normal = field.surface_distance(p[None, :])
        f = apf.repulsion_improved(p[None, :], goal, dist, normal, ETA, RHO0, 2.0, L, MARGIN, bounded=True)[0]
        grad = np.zeros(3)
        for ax in range(3):
            e = np.zeros(3)
            e[ax] = h
            u = [apf.repulsion_improved_potential(q[None, :], goal, field.surface_distance(q[None, :])[0], ETA, RHO0,
                                                  2.0, L, MARGIN, bounded=True)[0] for q in (p + e, p - e)]
            grad[ax] = (u[0] - u[1]) / (2 * h)
        np.testing.assert_allclose(f, -grad, rtol=1e-4, atol=1e-6 * max(1.0, np.abs(grad).max()))
        checked += 1
    assert checked >= 8


def test_bounded_weight_vanishes_at_goal_and_tends_to_one() -> None:
    rg = np.array([0.0, 1e-3, 5.0, 50.0, 500.0])
    w = apf.goal_weight(rg, 2.0, 5.0, bounded=True)
    assert w[0] == 0.0 and w[1] < 1e-7
    np.testing.assert_allclose(w[2], 0.5)
    assert 0.99 < w[3] < 1.0 and w[4] > 0.9999
    field = FIELDS["cylinder"]
    goal = np.array([2.5, 0.0, 2.0])  # 1 m from the surface
    for r in (1e-2, 1e-3):
        p = goal + np.array([r, 0.0, 0.0])
        d, n = field.surface_distance(p[None, :])
        f = apf.repulsion_improved(p[None, :], goal, d, n, ETA, RHO0, 2.0, L, MARGIN, bounded=True)
        assert np.linalg.norm(f) < 200.0 * r  # both terms -> 0 at the goal, linearly for m = 2


@pytest.mark.parametrize("run", ["compiled", "interpreted"])
def test_saturate_rows_matches_saturate(run: str) -> None:
    """The planner's row saturation (rows.saturate_rows) against the oracle's: scaled rows, untouched rows."""
    kernel = saturate_rows if run == "compiled" else saturate_rows.py_func
    rng = np.random.default_rng(4)
    v = rng.normal(size=(9, 3)) * 5
    lim = rng.uniform(0.5, 6, 9)
    out = v.copy()
    kernel(out, lim)
    np.testing.assert_allclose(out, apf.saturate(v, lim), atol=1e-12)
    assert (np.linalg.norm(v, axis=1) > lim).sum() >= 3  # some rows were scaled
    out = v.copy()
    kernel(out, np.full(9, 100.0))
    np.testing.assert_array_equal(out, v)  # within the limit: bit for bit unchanged
