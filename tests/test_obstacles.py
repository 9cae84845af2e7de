"""ObstacleField: exact signed distances and normals, against analytic cases and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from controllers.planning.obstacles import ObstacleField


def _field(cyl=(), box=(), sph=()) -> ObstacleField:
    cyl = np.array(cyl, dtype=float).reshape(-1, 4)
    box = np.array(box, dtype=float).reshape(-1, 7)
    sph = np.array(sph, dtype=float).reshape(-1, 4)
    names = tuple(f"obstacle_{i:02d}" for i in range(len(cyl) + len(box) + len(sph)))
    return ObstacleField(cyl, box, sph, names)


def _cylinder_surface(x, y, r, h, m=200) -> np.ndarray:
    """Side (z in [0, h]) and top cap; the base rests on the ground and is not a surface."""
    th = np.linspace(0, 2 * np.pi, m, endpoint=False)
    z = np.linspace(0, h, m)
    T, Z = np.meshgrid(th, z)
    side = np.stack([x + r * np.cos(T).ravel(), y + r * np.sin(T).ravel(), Z.ravel()], axis=1)
    rr = np.linspace(0, r, m // 2)
    R, T2 = np.meshgrid(rr, th)
    top = np.stack([x + (R * np.cos(T2)).ravel(), y + (R * np.sin(T2)).ravel(), np.full(R.size, h)], axis=1)
    return np.vstack([side, top])


def _box_surface(c, he, yaw, m=80) -> np.ndarray:
    u = np.linspace(-1, 1, m)
    A, B = np.meshgrid(u, u)
    a, b = A.ravel(), B.ravel()
    faces = []
    for ax in range(3):
        o = [i for i in range(3) if i != ax]
        for s in (-1.0, 1.0):
            f = np.zeros((a.size, 3))
            f[:, ax] = s * he[ax]
            f[:, o[0]] = a * he[o[0]]
            f[:, o[1]] = b * he[o[1]]
            faces.append(f)
    local = np.vstack(faces)
    c_, s_ = np.cos(yaw), np.sin(yaw)
    R = np.array([[c_, -s_, 0], [s_, c_, 0], [0, 0, 1]])
    return local @ R.T + np.asarray(c)


def _sphere_surface(c, r, m=200) -> np.ndarray:
    th = np.linspace(0, np.pi, m)
    ph = np.linspace(0, 2 * np.pi, 2 * m, endpoint=False)
    T, P = np.meshgrid(th, ph)
    v = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1).reshape(-1, 3)
    return np.asarray(c) + r * v


def _brute(points: np.ndarray, surf: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest sampled surface point (exhaustive, via a k-d tree)."""
    return cKDTree(surf).query(points)[0]


# -------------------------------------------------------------------------------------------
def test_empty_field() -> None:
    f = ObstacleField.empty()
    assert f.count == 0
    d, n = f.surface_distance(np.zeros((4, 3)))
    assert d.shape == (4, 0) and n.shape == (4, 0, 3)
    assert np.all(np.isinf(f.min_distance(np.zeros((4, 3)))))


def test_cylinder_analytic_cases() -> None:
    f = _field(cyl=[[0.0, 0.0, 1.0, 6.0]])
    pts = np.array(
        [
            [3.0, 0.0, 2.0],  # outside, beside the side
            [0.0, 0.0, 8.0],  # above the top cap, on the axis
            [0.5, 0.0, 7.0],  # above the cap, inside the radius
            [4.0, 0.0, 10.0],  # beyond the top edge: distance to the rim (1, 0, 6)
            [0.0, 0.0, 3.0],  # inside on the axis: nearest is the side at distance 1
            [0.0, 0.0, 5.8],  # inside just below the top
            [0.0, 0.0, 0.1],  # inside near the ground: no base cap, so the side (1.0)
            [1.0, 0.0, 3.0],  # on the side
        ]
    )
    d, n = f.surface_distance(pts)
    expect = [2.0, 2.0, 1.0, 5.0, -1.0, -0.2, -1.0, 0.0]
    np.testing.assert_allclose(d[:, 0], expect, atol=1e-12)
    np.testing.assert_allclose(n[0, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(n[1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(n[3, 0], [0.6, 0, 0.8], atol=1e-12)
    np.testing.assert_allclose(n[5, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(n[7, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)


def test_box_analytic_cases() -> None:
    yaw = np.pi / 2  # a box 2 m long in x becomes 2 m long in y
    f = _field(box=[[0.0, 0.0, 3.0, 1.0, 0.5, 3.0, yaw]])
    pts = np.array(
        [
            [0.0, 3.0, 3.0],  # beyond the long end (local +x face at y=1)
            [2.0, 0.0, 3.0],  # beside the short side (x half-extent 0.5 after yaw)
            [1.5, 2.0, 7.0],  # beyond a corner (0.5, 1, 6): offset (1, 1, 1)
            [0.0, 0.0, 3.0],  # centre: nearest face is 0.5 away
        ]
    )
    d, n = f.surface_distance(pts)
    np.testing.assert_allclose(d[:, 0], [2.0, 1.5, np.sqrt(3.0), -0.5], atol=1e-12)
    np.testing.assert_allclose(n[0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(n[2, 0], np.ones(3) / np.sqrt(3), atol=1e-12)
    assert abs(abs(n[3, 0, 0]) - 1.0) < 1e-12  # centre: the +-x face (short side after yaw)


def test_sphere_analytic_cases() -> None:
    f = _field(sph=[[1.0, 2.0, 3.0, 0.5]])
    d, n = f.surface_distance(np.array([[1.0, 2.0, 5.0], [1.0, 2.2, 3.0], [1.0, 2.0, 3.0]]))
    np.testing.assert_allclose(d[:, 0], [1.5, -0.3, -0.5], atol=1e-12)
    np.testing.assert_allclose(n[0, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(n[1, 0], [0, 1, 0], atol=1e-12)
    assert np.all(np.isfinite(n))


@pytest.fixture(scope="module")
def mixed() -> tuple[ObstacleField, list[np.ndarray]]:
    cyl = [[2.0, -1.0, 0.8, 4.0], [-3.0, 2.0, 0.4, 6.0]]
    box = [[0.0, 3.0, 1.5, 1.2, 0.4, 1.5, 0.6], [-1.0, -3.0, 4.0, 0.5, 0.9, 0.3, -1.1]]
    sph = [[3.0, 3.0, 2.0, 0.7]]
    f = _field(cyl, box, sph)
    surfaces = [_cylinder_surface(*c) for c in cyl]
    surfaces += [_box_surface(b[:3], b[3:6], b[6]) for b in box]
    surfaces += [_sphere_surface(s[:3], s[3]) for s in sph]
    return f, surfaces


def test_matches_brute_force_surface_sampling(mixed) -> None:
    f, surfaces = mixed
    rng = np.random.default_rng(1)
    pts = rng.uniform([-5, -5, 0.0], [5, 5, 7.0], size=(300, 3))
    d, n = f.surface_distance(pts)
    assert d.shape == (300, 5) and n.shape == (300, 5, 3)
    for j, surf in enumerate(surfaces):
        brute = _brute(pts, surf)
        # sampling spacing bounds the brute-force error (a few cm at these densities)
        np.testing.assert_allclose(np.abs(d[:, j]), brute, atol=0.03)
        # the surface point implied by dist and normal is on the surface
        foot = pts - d[:, j, None] * n[:, j]
        np.testing.assert_allclose(_brute(foot, surf), 0.0, atol=0.03)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(f.min_distance(pts), d.min(axis=1))


def test_sign_is_negative_inside(mixed) -> None:
    f, _ = mixed
    # one point inside each obstacle, in column order (cylinders, boxes, spheres)
    inside = np.array([[2.0, -1.0, 1.0], [-3.0, 2.0, 5.9], [0.0, 3.0, 1.5], [-1.0, -3.0, 4.0], [3.0, 3.0, 2.0]])
    d, _ = f.surface_distance(inside)
    assert np.all(np.diag(d) < 0)


def test_normal_is_gradient_outside(mixed) -> None:
    f, _ = mixed
    rng = np.random.default_rng(2)
    pts = rng.uniform([-5, -5, 0.0], [5, 5, 7.0], size=(200, 3))
    d, n = f.surface_distance(pts)
    h = 1e-6
    grad = np.empty_like(n)
    for ax in range(3):
        e = np.zeros(3)
        e[ax] = h
        grad[..., ax] = (f.surface_distance(pts + e)[0] - f.surface_distance(pts - e)[0]) / (2 * h)
    mask = d > 1e-3  # outside (the gradient is the normal there)
    assert mask.sum() > 500
    np.testing.assert_allclose(grad[mask], n[mask], atol=1e-5)


def test_validation_and_immutability() -> None:
    with pytest.raises(ValueError, match="names"):
        ObstacleField(np.zeros((1, 4)) + 1, np.zeros((0, 7)), np.zeros((0, 4)), ())
    with pytest.raises(ValueError, match="shape"):
        ObstacleField(np.zeros((1, 3)), np.zeros((0, 7)), np.zeros((0, 4)), ("a",))
    with pytest.raises(ValueError, match="radius"):
        _field(sph=[[0, 0, 0, -1.0]])
    f = _field(cyl=[[0, 0, 1, 2]])
    with pytest.raises(ValueError):
        f.cylinders[0, 0] = 5.0  # read-only
