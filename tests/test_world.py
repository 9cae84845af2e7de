"""Generated worlds: every shipped scenario compiles with no MuJoCo warning, and every element is named."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from swarm_mj.model.airframe import load_airframe
from swarm_mj.model.compile import compile_model
from swarm_mj.scenario import list_scenarios, resolve
from swarm_mj.model.world import build_world

SCENARIOS = [s.name for s in list_scenarios()]
NAMED = [
    (mujoco.mjtObj.mjOBJ_BODY, "nbody"), (mujoco.mjtObj.mjOBJ_JOINT, "njnt"), (mujoco.mjtObj.mjOBJ_GEOM, "ngeom"),
    (mujoco.mjtObj.mjOBJ_SITE, "nsite"), (mujoco.mjtObj.mjOBJ_CAMERA, "ncam"), (mujoco.mjtObj.mjOBJ_LIGHT, "nlight"),
    (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"), (mujoco.mjtObj.mjOBJ_SENSOR, "nsensor"),
    (mujoco.mjtObj.mjOBJ_MATERIAL, "nmat"), (mujoco.mjtObj.mjOBJ_TEXTURE, "ntex"),
]


@pytest.fixture(scope="module", params=SCENARIOS)
def compiled(request):
    layout = resolve(next(s for s in list_scenarios() if s.name == request.param))
    return layout, compile_model(build_world(layout))


def test_scenarios_are_shipped():
    assert {"open_field", "sparse_columns"} <= set(SCENARIOS)


def test_compiles_and_steps_without_warnings(compiled):
    layout, model = compiled
    data = mujoco.MjData(model)
    data.ctrl[:] = load_airframe().vehicle.hover_thrust
    data.act[:] = data.ctrl
    mujoco.mj_forward(model, data)
    for _ in range(200):
        mujoco.mj_step(model, data)
    assert [int(w.number) for w in data.warning] == [0] * len(data.warning)
    assert data.ncon == 0, "UAVs must start clear of everything"


def test_every_element_has_a_name(compiled):
    _, model = compiled
    for obj, count in NAMED:
        for i in range(getattr(model, count)):
            name = mujoco.mj_id2name(model, obj, i)
            assert name, f"unnamed {obj.name} #{i}"


def test_uavs_obstacles_cameras_named_as_documented(compiled):
    layout, model = compiled
    n = layout.scenario.swarm.n_uav
    for i in range(1, n + 1):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"uav{i}/") >= 0
        for r in ("fl", "fr", "rl", "rr"):
            assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"uav{i}/rotor_{r}") >= 0
            assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"uav{i}/motor_{r}") >= 0
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"uav{i}/imu") >= 0
    for spec in layout.obstacles:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, spec.name) >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "overview") >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "uav1/chase") >= 0


def test_airframe_mass_inertia_limits_and_yaw_signs():
    a = load_airframe()
    layout = resolve(next(s for s in list_scenarios() if s.name == "open_field"))
    model = compile_model(build_world(layout, a))
    core = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "uav1/core")
    assert model.body_subtreemass[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "uav1/")] == pytest.approx(1.325)
    np.testing.assert_allclose(model.body_inertia[core], a.vehicle.inertia, rtol=1e-6)
    # computed by hand from models/x2.toml: solid body box (offset below the CoM) + four thin disks
    np.testing.assert_allclose(a.vehicle.inertia, (0.03776, 0.02565, 0.06192), rtol=1e-3)
    assert 0.70 < 2 * a.radius < 0.75  # X2 class: about 0.72 m tip to tip
    for j in range(4):
        np.testing.assert_allclose(model.actuator_ctrlrange[j], [0.0, 13.0])
        assert model.actuator_dyntype[j] == mujoco.mjtDyn.mjDYN_FILTER
        assert model.actuator_dynprm[j, 0] == pytest.approx(a.vehicle.motor_tau)
        # CCW rotor (spin +1) pushes the body clockwise: negative yaw gear
        assert np.sign(model.actuator_gear[j, 5]) == -a.vehicle.spin[j]
    # diagonal rotors spin alike, adjacent ones opposite
    assert a.vehicle.spin.sum() == 0 and a.vehicle.spin[0] == a.vehicle.spin[3]
    # the collision disks cover the rotor disks
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "uav1/rotor_fl")
    assert model.geom_size[g, 0] >= 0.13 and model.geom_contype[g] == 1 and model.geom_group[g] == 3
