"""ObstacleField and the one body of its distances (controllers/planning/sdf.py, compiled and
interpreted): exact signed distances and normals, against analytic cases, brute-force surface
sampling and the vectorised NumPy oracle (tests/oracles/sdf_numpy.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_mj.controllers.planning.obstacles import ObstacleField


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


# -- the one body (sdf.py, compiled and interpreted) against the NumPy oracle -----------------------
def _edge_points(f: ObstacleField, rng: np.random.Generator) -> np.ndarray:
    """Random points round every obstacle plus the edge cases of each shape's branches."""
    cyl, box, sph = f.cylinders, f.boxes, f.spheres
    pts = [rng.uniform([-6, -6, -1.0], [6, 6, 8.0], size=(600, 3))]
    for x, y, r, h in cyl:
        pts += [[x, y, 0.5 * h], [x, y, h + 1.0], [x, y, h], [x + r, y, 0.5 * h], [x + r, y, h],  # axis, top, rim
                [x + 0.5 * r, y, h - 0.5 * r], [x, y - 0.3 * r, h - 0.7 * r], [x + 2 * r, y, h + 2 * r],  # side = top tie
                [x + 0.3, y - 0.2, -0.5]]  # below the ground, inside the radius (no base cap)
        pts += list(np.c_[x + rng.uniform(-r, r, (40, 2)) * [1, 1], rng.uniform(h, h + 3, 40)])  # above the top
    for cx, cy, cz, hx, hy, hz, yaw in box:
        c, s = np.cos(yaw), np.sin(yaw)
        local = np.vstack([rng.uniform(-1, 1, (60, 3)) * [hx, hy, hz],  # inside
                           [[0, 0, 0], [hx, 0, 0], [hx, hy, hz], [-hx, -hy, -hz], [0.5 * hx, 0.5 * hx, 0],
                            [hx - 0.1, hy - 0.1, hz - 0.1], [2 * hx, 2 * hy, 2 * hz]]])  # centre, faces, corners, ties
        pts += list(local @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) + [cx, cy, cz])
    for cx, cy, cz, r in sph:
        pts += [[cx, cy, cz], [cx, cy, cz + r], [cx + r, cy, cz], [cx + 0.1 * r, cy, cz]]  # centre, surface, inside
    return np.vstack(pts).astype(float)


@pytest.mark.parametrize("run", ["compiled", "interpreted"])
def test_one_body_matches_the_numpy_oracle(mixed, run: str) -> None:
    """sdf.py's kernels, compiled (the flight) and interpreted (the engine "numpy", a scenario's load),
    against the vectorised derivation of tests/oracles/sdf_numpy.py on random and edge-case points:
    inside boxes, above cylinder tops, on axes and at sphere centres, on faces, rims and ties."""
    from swarm_mj.controllers.planning import compiled_sdf
    from oracles import sdf_numpy

    f, _ = mixed
    p = _edge_points(f, np.random.default_rng(5))
    kern = compiled_sdf.surface_distance if run == "compiled" else compiled_sdf.surface_distance.py_func
    d, n = np.zeros((len(p), f.count)), np.zeros((len(p), f.count, 3))
    best = kern(p, *compiled_sdf.pack(f), np.arange(f.count), d, n)
    d0, n0 = sdf_numpy.surface_distance(f, p)
    assert (d0 < 0).sum() > 100 and (d0 > 1).sum() > 1000  # inside and outside both exercised
    np.testing.assert_allclose(d, d0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(n, n0, rtol=0, atol=1e-12)
    assert best == d0.min()
    out = np.zeros(len(p))
    (compiled_sdf.min_distance if run == "compiled" else compiled_sdf.min_distance.py_func)(p, *compiled_sdf.pack(f), out)
    np.testing.assert_allclose(out, d0.min(axis=1), rtol=0, atol=1e-12)
    df, nf = f.surface_distance(p)  # the field's queries run the same body
    np.testing.assert_array_equal(df, d)
    np.testing.assert_array_equal(nf, n)
    np.testing.assert_array_equal(f.min_distance(p), out)


def test_compiled_and_interpreted_agree_bit_for_bit(mixed) -> None:
    """The two executions of the one body give the same bits (np.hypot: the C library's in both)."""
    from swarm_mj.controllers.planning import compiled_sdf

    f, _ = mixed
    p = _edge_points(f, np.random.default_rng(6))
    out = []
    for kern in (compiled_sdf.surface_distance, compiled_sdf.surface_distance.py_func):
        d, n = np.zeros((len(p), f.count)), np.zeros((len(p), f.count, 3))
        kern(p, *compiled_sdf.pack(f), np.arange(f.count), d, n)
        out.append((d, n))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_a_query_before_numba_loads_imports_none() -> None:
    """A field queried in a process without numba (loading a scenario: `swarm-mj list`) runs the
    interpreted body and loads no numba; its numbers are the compiled body's."""
    import json
    import subprocess
    import sys

    code = ("import json, sys, numpy as np\nfrom swarm_mj.controllers.planning.obstacles import ObstacleField\n"
            "f = ObstacleField(np.array([[0, 0, 1, 2.0]]), np.array([[3, 0, 1, 0.5, 0.5, 1, 0.3]]),"
            " np.array([[0, 3, 1, 0.5]]), ('c', 'b', 's'))\n"
            "p = np.random.default_rng(0).uniform(-2, 4, (50, 3))\n"
            "print(json.dumps(f.surface_distance(p)[0].tolist()), 'numba' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    values, loaded = r.stdout.rsplit(" ", 1)
    assert loaded.strip() == "False"
    f = ObstacleField(np.array([[0, 0, 1, 2.0]]), np.array([[3, 0, 1, 0.5, 0.5, 1, 0.3]]), np.array([[0, 3, 1, 0.5]]),
                      ("c", "b", "s"))
    p = np.random.default_rng(0).uniform(-2, 4, (50, 3))
    assert json.loads(values) == f.surface_distance(p)[0].tolist()  # this process has numba: the compiled body


def test_box_face_ties_take_the_first_axis() -> None:
    """Inside an axis-aligned box, equally near faces: the first axis (x before y before z), as the
    oracle's np.argmax; the distance is the same either way."""
    from oracles import sdf_numpy

    f = _field(box=[[0.0, 0.0, 2.0, 1.0, 1.0, 1.0, 0.0]])
    pts = np.array([[0.5, 0.5, 2.2], [0.0, 0.5, 2.5], [-0.5, 0.0, 1.5], [0.0, 0.0, 2.0]])
    d, n = f.surface_distance(pts)
    np.testing.assert_array_equal(d[:, 0], [-0.5, -0.5, -0.5, -1.0])
    np.testing.assert_array_equal(n[:, 0], [[1, 0, 0], [0, 1, 0], [-1, 0, 0], [1, 0, 0]])
    d0, n0 = sdf_numpy.surface_distance(f, pts)
    np.testing.assert_array_equal(d, d0)
    np.testing.assert_array_equal(n, n0)
