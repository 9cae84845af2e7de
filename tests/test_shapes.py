"""The obstacle shapes' registry (swarm_mj.shapes): every shape's module is complete, and its parts agree.

Each shape's MJCF geom (what MuJoCo collides with) and its row in the planner's ObstacleField (what the
planner and the metrics measure) are the same solid: MuJoCo's own signed distance between the geom
and a small probe sphere equals the field's distance at the probe's centre less the probe's radius.
Its scenario table reads back as the same spec, and its footprint circle contains its top view tightly.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.scenario import obstacle_field, scenario_from_dict
from swarm_mj.shapes import SHAPES, BoxSpec, CylinderSpec, SphereSpec, shape_of

SPECS = [CylinderSpec("obstacle_00", (1.0, -2.0), 0.8, 3.0),
         BoxSpec("obstacle_00", (-1.0, 2.0, 1.5), (0.6, 1.4, 1.5), 35.0),
         SphereSpec("obstacle_00", (2.0, 1.0, 2.5), 1.2)]
CONTRACT = ("NAME", "KEYS", "RANGES", "FIELD_TABLE", "FIELD_WIDTH", "DRAWN", "RANDOM", "SPEC", "parse", "table",
            "field_row", "footprint_radius", "redrawn", "add_geom", "patch")
RANDOM_CONTRACT = ("draw", "from_row", "footprint_at")


def test_every_registered_shape_has_the_whole_contract_and_a_field_table():
    empty = ObstacleField.empty()
    assert list(SHAPES) == ["cylinder", "box", "sphere"]  # ObstacleField's column order
    for name, m in SHAPES.items():
        missing = [a for a in CONTRACT + (RANDOM_CONTRACT if m.RANDOM else ()) if not hasattr(m, a)]
        assert not missing, f"shape {name} lacks {missing}"
        assert m.NAME == name and m.KEYS[0] == "shape" and set(m.DRAWN) <= set(m.KEYS)
        assert getattr(empty, m.FIELD_TABLE).shape == (0, m.FIELD_WIDTH)
    assert sorted(type(s).__name__ for s in SPECS) == sorted(m.SPEC.__name__ for m in SHAPES.values())


def _world(spec) -> tuple[mujoco.MjModel, mujoco.MjData]:
    from dm_control import mjcf

    root = mjcf.RootElement()
    shape_of(spec).add_geom(root.worldbody, spec, (0.5, 0.5, 0.5, 1.0))
    probe = root.worldbody.add("body", name="probe", mocap=True)
    probe.add("geom", name="probe", type="sphere", size=(0.01,), contype=0, conaffinity=0)
    physics = mjcf.Physics.from_mjcf_model(root)
    return physics.model.ptr, physics.data.ptr


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: type(s).__name__)
def test_the_mjcf_geom_and_the_field_row_are_the_same_solid(spec):
    m, d = _world(spec)
    field = obstacle_field([spec])
    rng = np.random.default_rng(3)
    c = np.array([*spec.center[:2], 1.5 if len(spec.center) == 2 else spec.center[2]])
    pts = c + rng.uniform(-3.0, 3.0, size=(200, 3))
    pts = pts[pts[:, 2] > 0.3]  # above the ground (a column's base is no surface of the field)
    fromto = np.zeros(6)
    worst = 0.0
    for p in pts:
        d.mocap_pos[0] = p
        mujoco.mj_forward(m, d)
        dist = mujoco.mj_geomDistance(m, d, 0, 1, 10.0, fromto)
        want = float(field.surface_distance(p[None])[0][0, 0]) - 0.01
        if want < 0 and spec.__class__ is CylinderSpec and p[2] < -want:
            continue  # inside a column, nearer its base than its side or top: MuJoCo's cylinder has a base
        if want < 9.9:
            worst = max(worst, abs(dist - want))
    assert len(pts) > 100 and worst < 1e-3, worst


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: type(s).__name__)
def test_the_table_reads_back_as_the_same_spec(spec):
    table = shape_of(spec).table(spec)
    sc = scenario_from_dict({"name": "t", "swarm": {"start": [-30.0, 0.0, 2.0], "goal": [30.0, 0.0, 2.0]},
                             "obstacles": [table]})
    assert sc.obstacles == (spec,)


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: type(s).__name__)
def test_the_footprint_circle_holds_the_obstacle_and_touches_it(spec):
    m = shape_of(spec)
    r = m.footprint_radius(spec)
    field = obstacle_field([spec])
    z = spec.center[2] if len(spec.center) == 3 else 1.0  # the widest section
    th = np.linspace(0.0, 2 * np.pi, 3600, endpoint=False)
    ring = np.column_stack([spec.center[0] + r * np.cos(th), spec.center[1] + r * np.sin(th), np.full(th.size, z)])
    dist = field.surface_distance(ring)[0][:, 0]
    assert dist.min() >= -1e-9 and dist.min() < 2e-3 * r, dist.min()
    row = np.asarray(getattr(field, m.FIELD_TABLE)[0])
    patch = m.patch(row)  # the plot's top view: inside the circle, and as far out where the solid is
    from matplotlib.path import Path

    path = patch.get_transform().transform_path(patch.get_path())  # curves sampled as segments:
    outline = Path(np.vstack([bez(np.linspace(0.0, 1.0, 30)) for bez, _ in path.iter_bezier()]))
    assert not outline.contains_points(ring[:, :2] + (ring[:, :2] - spec.center[:2]) * 1e-3).any()
    touch = ring[np.argmin(dist), :2]
    assert outline.contains_point(spec.center[:2] + (touch - spec.center[:2]) * 0.999)
