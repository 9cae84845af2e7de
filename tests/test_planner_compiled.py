"""The planner's compiled kernels against the NumPy oracle (tests/oracles/planner_numpy.py) and
against their own interpreted body (``SwarmPlanner(compiled=False)``, the engine "numpy").

The exact surface distances to 1e-12 of the NumPy oracle (tests/oracles/sdf_numpy.py), the route pursuit to 1e-12, and whole planners fed the same
recorded inputs tick by tick to 1e-9 in every output (setpoints, targets, virtual targets), with the
same virtual-target and formation-break events; and a closed-loop flight with either engine to 1e-6 m.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarm_mj.controllers.planning import compiled_grid, compiled_sdf
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.planner import SwarmPlanner
from swarm_mj.controllers.planning.planner_config import PAPER_VARIANT, PlannerConfig
from swarm_mj.controllers.planning.route import RouteParams, plan_route
from swarm_mj.controllers.planning.route_follower import RouteFollower
from swarm_mj.controllers.planning.state import FormationSpec
from oracles import sdf_numpy
from oracles.planner_numpy import numpy_planner

V_OFFSETS = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]], float)
PARENTS = np.array([0, 1, 1, 2, 3])
START, GOAL = np.array([0.0, 0.0, 2.0]), np.array([40.0, 0.0, 2.0])

# a wall across the way (two yawed boxes with a gap off the straight line), columns, a sphere
FIELD = ObstacleField(
    np.array([[8.0, 3.0, 0.5, 6.0], [9.0, -4.0, 0.6, 6.0], [26.0, 1.5, 0.7, 1.5], [30.0, -2.0, 0.4, 6.0]]),
    np.array([[18.0, 3.5, 2.0, 0.3, 4.0, 2.0, 0.1], [18.0, -6.0, 2.0, 0.3, 3.5, 2.0, -0.05]]),
    np.array([[34.0, 1.0, 2.5, 0.6]]),
    ("c0", "c1", "c2", "c3", "wall_left", "wall_right", "s0"),
)


def _random_points(rng: np.random.Generator, field: ObstacleField, m: int) -> np.ndarray:
    """Points around every obstacle: outside, inside, above the column tops, on axes and centres."""
    centres = np.vstack([np.c_[field.cylinders[:, :2], field.cylinders[:, 3] * 0.7], field.boxes[:, :3],
                         field.spheres[:, :3]])
    p = centres[rng.integers(len(centres), size=m)] + rng.normal(0.0, 1.2, (m, 3))
    p[: len(centres)] = centres  # on a cylinder's axis, a box's and a sphere's centre exactly
    p[len(centres): 2 * len(centres), 2] += 3.0  # above the tops
    return p


def test_surface_distance_matches_reference() -> None:
    """The packed kernels on the planner's field against the NumPy oracle (tests/oracles/sdf_numpy.py),
    also on a selection of columns (the reach pre-filter's)."""
    rng = np.random.default_rng(3)
    p = _random_points(rng, FIELD, 4000)
    d_ref, n_ref = sdf_numpy.surface_distance(FIELD, p)
    kind, par = compiled_sdf.pack(FIELD)
    cols = np.arange(FIELD.count)
    d, nrm = np.zeros_like(d_ref), np.zeros_like(n_ref)
    dmin = compiled_sdf.surface_distance(p, kind, par, cols, d, nrm)
    assert (d_ref < 0).sum() > 50 and (d_ref > 2).sum() > 1000  # inside and outside both exercised
    np.testing.assert_allclose(d, d_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nrm, n_ref, rtol=0, atol=1e-12)
    assert dmin == pytest.approx(d_ref.min(), abs=1e-12)
    out = np.zeros(len(p))
    compiled_sdf.min_distance(p, kind, par, out)
    np.testing.assert_allclose(out, d_ref.min(axis=1), rtol=0, atol=1e-12)
    sub = np.array([1, 4, 6])  # a selection (the reach pre-filter's columns)
    ds, ns = np.zeros((len(p), 3)), np.zeros((len(p), 3, 3))
    compiled_sdf.surface_distance(p, kind, par, sub, ds, ns)
    np.testing.assert_allclose(ds, d_ref[:, sub], rtol=0, atol=1e-12)


def _random_field(rng: np.random.Generator, k: int) -> ObstacleField:
    kc, kb = k // 2, k // 3
    ks = k - kc - kb
    cyl = np.c_[rng.uniform(0, 100, kc), rng.uniform(-40, 40, kc), rng.uniform(0.2, 1.0, kc), rng.uniform(1, 8, kc)]
    box = np.c_[rng.uniform(0, 100, kb), rng.uniform(-40, 40, kb), rng.uniform(0, 4, kb), rng.uniform(0.1, 3, (kb, 3)),
                rng.uniform(-3, 3, kb)]
    sph = np.c_[rng.uniform(0, 100, ks), rng.uniform(-40, 40, ks), rng.uniform(0, 6, ks), rng.uniform(0.2, 1.5, ks)]
    return ObstacleField(cyl, box, sph, tuple(map(str, range(k))))


@pytest.mark.parametrize("k", [1, 20, 47, 48, 500])
def test_grid_queries_equal_brute_force(k: int) -> None:
    """The grid's ring search finds exactly the brute-force nearest surface, inside, outside and far
    beyond the grid; the reach query is exact below the reach and +inf-or-beyond above it."""
    rng = np.random.default_rng(k)
    field = _random_field(rng, k)
    kind, par, grid = compiled_grid.packed_field(field)
    p = np.c_[rng.uniform(-30, 130, 5000), rng.uniform(-70, 70, 5000), rng.uniform(-1, 10, 5000)]
    ref, out = np.empty(len(p)), np.empty(len(p))
    compiled_sdf.min_distance(p, kind, par, ref)
    compiled_grid.grid_min_distance(p, kind, par, grid, out)
    np.testing.assert_array_equal(out, ref)
    oracle = sdf_numpy.surface_distance(field, p[:500])[0].min(axis=1)
    np.testing.assert_array_equal(out[:500], oracle)  # the NumPy oracle, bit for bit
    pts = p[:100] * 0.1 + np.array([50.0, 0.0, 0.0])  # a compact swarm in the middle of the field
    near_ref, near = sdf_numpy.surface_distance(field, pts)[0].min(axis=0), np.empty(k)  # brute force
    compiled_grid.grid_nearest_over_points(pts, 10.0, kind, par, grid, near)
    inside = near_ref < 10.0
    np.testing.assert_array_equal(near[inside], near_ref[inside])
    assert np.all(near[~inside] >= 10.0)


def test_route_search_same_with_the_compiled_query() -> None:
    """The route search's exact distances from the grid query: the same route as with NumPy's."""
    a = plan_route(FIELD, START, GOAL, compiled=False)
    b = plan_route(FIELD, START, GOAL, compiled=True)
    assert not a.direct
    np.testing.assert_array_equal(b.waypoints, a.waypoints)
    assert b.clearance == a.clearance


def test_route_pursuit_matches_reference() -> None:
    route = plan_route(FIELD, START, GOAL, RouteParams(cell=0.25, inflation=0.9, prefer=3.0, weight=1.0))
    assert not route.direct  # the wall forces a detour
    ref = RouteFollower(route, FIELD, 8.0, 0.9)
    fast = RouteFollower(route, FIELD, 8.0, 0.9, packed=compiled_grid.packed_field(FIELD))
    rng = np.random.default_rng(1)
    x = START.copy()
    for _ in range(400):  # fly toward the carrot with noise, both followers see the same positions
        t_ref = ref.target(x).copy()
        t_fast = fast.target(x).copy()
        np.testing.assert_allclose(t_fast, t_ref, rtol=0, atol=1e-12)
        assert fast.s == pytest.approx(ref.s, abs=1e-12)
        assert fast.remaining(x) == pytest.approx(ref.remaining(x), abs=1e-12)
        step = t_ref - x
        x = x + 0.12 * step / max(np.linalg.norm(step), 1e-9) + rng.normal(0.0, 0.05, 3)
    assert np.linalg.norm(x - GOAL) < 2.0  # the pursuit really flew the route to the goal


CASES = {
    "improved": {},
    "traditional": {"kind": "traditional"},
    "improved-paper": {"variant": "paper", **PAPER_VARIANT},
    "traditional-paper": {"kind": "traditional", "variant": "paper", **PAPER_VARIANT},
    "improved-other-laws": {"uav_repulsion": "paper", "trap_detector": "force", "vt_mode": "add",
                            "limit_override": True, "reform_guard": True},
}


def _reference(cfg: PlannerConfig, spec: FormationSpec, field: ObstacleField, ref: str) -> SwarmPlanner:
    """The planner the compiled one is held to: the NumPy oracle, or the same kernels interpreted."""
    if ref == "oracle":
        return numpy_planner(cfg, spec, field, 0.02)
    return SwarmPlanner(cfg, spec, field, 0.02, compiled=False)


def _fly_both(cfg: PlannerConfig, field: ObstacleField, ticks: int, noise: float,
              ref_kind: str = "oracle") -> tuple[float, list, list]:
    """Both planners fed the same inputs (a kinematic stand-in of the vehicles flying the reference's
    setpoints, with position noise); returns the worst output difference and both planners."""
    spec = FormationSpec(V_OFFSETS, PARENTS, START, GOAL, 0.5)
    ref, fast = _reference(cfg, spec, field, ref_kind), SwarmPlanner(cfg, spec, field, 0.02, compiled=True)
    rng = np.random.default_rng(7)
    pos = START + V_OFFSETS
    vel = np.zeros_like(pos)
    worst = 0.0
    names = ("pos_sp", "vel_sp", "acc_sp", "slots", "virtual_target", "formation_error")
    for k in range(ticks):
        meas = pos + rng.normal(0.0, noise, pos.shape)
        a, b = ref.step(k * 0.02, meas, vel), fast.step(k * 0.02, meas, vel)
        for name in names:
            worst = max(worst, float(np.abs(getattr(a, name) - getattr(b, name)).max()))
        assert np.array_equal(a.vt_active, b.vt_active), f"tick {k}: virtual-target activity differs"
        for _ in range(4):  # the vehicles: first-order lag toward the setpoints (tau = 0.1 s)
            vel = a.vel_sp + (a.pos_sp - pos) / 0.1
            pos = pos + vel * 0.005
    return worst, ref, fast


@pytest.mark.parametrize("case", list(CASES))
def test_planner_paths_agree_tick_by_tick(case: str) -> None:
    cfg = PlannerConfig(**CASES[case])
    worst, ref, fast = _fly_both(cfg, FIELD, 700, noise=0.004)
    assert worst < 1e-9, f"{case}: compiled planner and NumPy oracle differ by {worst:.3g}"
    assert fast.vt_events == ref.vt_events
    assert fast.break_events == ref.break_events
    if case == "improved":  # the case exercises the stages it is meant to: route, single file, filter
        assert ref.break_events and ref.position_filter.engaged
        assert ref.st.p_ref[0, 0] > 25.0  # through the wall's gap (x = 18) within the 14 s


def test_interpreted_kernels_agree_with_compiled() -> None:
    """The engine "numpy" runs the same kernels interpreted (py_func): the same outputs and events."""
    worst, ref, fast = _fly_both(PlannerConfig(), FIELD, 700, noise=0.004, ref_kind="interpreted")
    assert worst < 1e-9
    assert ref.vt_events == fast.vt_events and ref.break_events == fast.break_events and ref.break_events


def test_planner_paths_agree_jerk_limited() -> None:
    """The jerk-limited shaper (off by default) grows a 1e-15 rounding difference about 6 % per tick
    (its switching logic; measured on this case), so the two paths are held together for 3 s only."""
    worst, ref, fast = _fly_both(PlannerConfig(jerk_limit=True), FIELD, 150, noise=0.004)
    assert worst < 1e-9


def test_planner_paths_agree_without_obstacles() -> None:
    worst, ref, fast = _fly_both(PlannerConfig(), ObstacleField.empty(), 400, noise=0.0)
    assert worst < 1e-9


def test_planner_paths_agree_for_a_large_swarm() -> None:
    """100 UAVs (a 10 x 10 grid following the leader): the n > 16 paths of every stage."""
    xs, ys = np.meshgrid(-1.5 * np.arange(10), 1.5 * (np.arange(10) - 5), indexing="ij")
    off = np.c_[xs.ravel(), ys.ravel(), np.zeros(100)]
    off -= off[5]
    off = np.vstack([off[5], np.delete(off, 5, axis=0)])
    spec = FormationSpec(off, np.array([0] + [1] * 99), START, GOAL, 0.5)
    cfg = PlannerConfig()
    ref, fast = numpy_planner(cfg, spec, FIELD, 0.02), SwarmPlanner(cfg, spec, FIELD, 0.02, compiled=True)
    pos = START + off
    vel = np.zeros_like(pos)
    for k in range(150):
        a, b = ref.step(k * 0.02, pos, vel), fast.step(k * 0.02, pos, vel)
        np.testing.assert_allclose(b.pos_sp, a.pos_sp, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.acc_sp, a.acc_sp, rtol=0, atol=1e-9)
        vel = a.vel_sp + (a.pos_sp - pos) / 0.1
        pos = pos + vel * 0.02


@pytest.mark.slow
def test_closed_loop_flight_same_with_either_path() -> None:
    import swarm_mj

    runs = {eng: swarm_mj.fly("random_forest", seed=0, engine=eng) for eng in ("numpy", "compiled")}
    a, b = runs["numpy"], runs["compiled"]
    assert a.status == b.status == "reached"
    assert a.metrics["time_to_goal_s"] == b.metrics["time_to_goal_s"]
    assert len(a.log.t) == len(b.log.t)
    assert float(np.abs(a.log.pos - b.log.pos).max()) < 1e-6


def test_config_switches_reach_the_compiled_path() -> None:
    """A config field the kernels read (not a constant baked in): changing it changes the output."""
    spec = FormationSpec(V_OFFSETS, PARENTS, START, GOAL, 0.5)
    outs = []
    for cfg in (PlannerConfig(), dataclasses.replace(PlannerConfig(), K=50.0)):
        p = SwarmPlanner(cfg, spec, FIELD, 0.02, compiled=True)
        pos = START + V_OFFSETS
        for k in range(30):
            o = p.step(k * 0.02, pos, np.zeros_like(pos))
        outs.append(o.vel_sp.copy())
    assert np.abs(outs[0] - outs[1]).max() > 0.01
