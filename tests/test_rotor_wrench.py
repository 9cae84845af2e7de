"""The rotors without MuJoCo actuators (swarm_mj.loop.rotors) against the actuator model they replace:
the same generalized forces and accelerations on random states, the same motor lag over many steps
(command clamping included), the compiled kernel's copy of the formulas, and whole flights as they
flew with MuJoCo's actuators."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from swarm_mj.model.airframe import load_airframe
from swarm_mj.model.compile import compile_model
from swarm_mj.loop.rotors import RotorLoop, RotorSet
from swarm_mj.model.world import build_arena

STARTS = np.array([[0.0, 0.0, 3.0], [4.0, 1.0, 3.0], [-3.0, 4.0, 5.0]])


def _pair():
    """(actuated model, actuator-free model) of the same three-UAV arena."""
    a = load_airframe()
    models = [compile_model(build_arena("pair", STARTS, 0.3, (), np.array([20.0, 0.0, 2.0]), a, actuators=act))
              for act in (True, False)]
    return a.vehicle, models


def _random_state(rng, n):
    qpos = np.zeros((n, 7))
    qpos[:, 0:3] = STARTS + rng.normal(0, 0.5, (n, 3))
    q = rng.normal(size=(n, 4))
    qpos[:, 3:7] = q / np.linalg.norm(q, axis=1)[:, None]
    qvel = np.hstack([rng.normal(0, 3, (n, 3)), rng.normal(0, 4, (n, 3))])
    return qpos.ravel(), qvel.ravel()


def test_the_wrench_makes_the_actuators_generalized_force_and_acceleration():
    vehicle, (ma, mb) = _pair()
    n = len(STARTS)
    assert (ma.nu, ma.na, mb.nu, mb.na) == (4 * n, 4 * n, 0, 0)
    da, db = mujoco.MjData(ma), mujoco.MjData(mb)
    loop = RotorLoop(RotorSet.from_model(mb, n, vehicle), db.xfrc_applied, db.qpos.reshape(n, 7)[:, 3:7], 0.002)
    rng = np.random.default_rng(3)
    worst_f = worst_a = 0.0
    for _ in range(200):
        qpos, qvel = _random_state(rng, n)
        act = rng.uniform(0.0, vehicle.thrust_max, 4 * n)
        eff = rng.choice([1.0, 0.6, 0.0], 4 * n)
        for d in (da, db):
            d.qpos[:], d.qvel[:] = qpos, qvel
        da.act[:] = act
        ma.actuator_gainprm[:, 0] = eff  # a fault as the actuator model had it: the gain scaled
        loop.act[:] = act.reshape(n, 4)
        loop.efficiency[:] = eff.reshape(n, 4)
        loop.apply_wrench()
        mujoco.mj_forward(ma, da)
        mujoco.mj_forward(mb, db)
        qfrc = np.zeros(mb.nv)
        for b in loop.rotors.body:
            mujoco.mj_applyFT(mb, db, db.xfrc_applied[b, 0:3].copy(), db.xfrc_applied[b, 3:6].copy(),
                              db.xipos[b].copy(), int(b), qfrc)
        scale_f = np.abs(da.qfrc_actuator).max()
        worst_f = max(worst_f, float(np.abs(qfrc - da.qfrc_actuator).max() / scale_f))
        worst_a = max(worst_a, float(np.abs(db.qacc - da.qacc).max() / np.abs(da.qacc).max()))
    assert scale_f > 1.0  # forces of newtons were compared
    assert worst_f <= 1e-12, worst_f  # measured ~3e-16: rounding only
    assert worst_a <= 1e-12, worst_a


def test_the_motor_lag_and_the_flight_match_mujoco_filter_actuators_step_by_step():
    """500 steps from one state with random commands, some outside 0..thrust_max (MuJoCo clamps
    them): the same motor states (Euler, force from the state before the step) and the same motion."""
    vehicle, (ma, mb) = _pair()
    n = len(STARTS)
    da, db = mujoco.MjData(ma), mujoco.MjData(mb)
    loop = RotorLoop(RotorSet.from_model(mb, n, vehicle), db.xfrc_applied, db.qpos.reshape(n, 7)[:, 3:7],
                     mb.opt.timestep)
    rng = np.random.default_rng(5)
    qpos, qvel = _random_state(rng, n)
    for d in (da, db):
        d.qpos[:], d.qvel[:] = qpos, 0.1 * qvel
    da.act[:] = vehicle.hover_thrust
    loop.act[:] = vehicle.hover_thrust
    worst_act = worst_q = 0.0
    clamped = 0
    for _ in range(500):
        ctrl = rng.uniform(-3.0, vehicle.thrust_max + 3.0, 4 * n)
        clamped += int(((ctrl < 0) | (ctrl > vehicle.thrust_max)).sum())
        da.ctrl[:] = ctrl
        loop.ctrl[:] = ctrl.reshape(n, 4)
        mujoco.mj_step(ma, da)
        loop.step()
        mujoco.mj_step(mb, db)
        worst_act = max(worst_act, float(np.abs(loop.act.ravel() - da.act).max()))
        worst_q = max(worst_q, float(np.abs(db.qpos - da.qpos).max()))
    assert clamped > 1000
    assert worst_act == 0.0  # the same floating-point operations as MuJoCo's filter
    assert worst_q <= 1e-9, worst_q  # m, over 1 s of tumbling flight
    assert np.abs(db.qpos - qpos).max() > 0.5  # it did move


def test_the_compiled_kernel_computes_the_numpy_rotor_step():
    from swarm_mj.loop.engine import _rotor_step
    vehicle, (_, mb) = _pair()
    n = len(STARTS)
    rng = np.random.default_rng(11)
    xa, xb = np.zeros((mb.nbody, 6)), np.zeros((mb.nbody, 6))
    qpos = np.zeros((n, 7))
    r = RotorSet.from_model(mb, n, vehicle)
    loop = RotorLoop(r, xa, qpos[:, 3:7], 0.002)
    for _ in range(50):
        qpos[:] = _random_state(rng, n)[0].reshape(n, 7)
        qpos[:, 3:7] *= rng.uniform(0.9, 1.1, (n, 1))  # not quite unit: both normalise
        loop.ctrl[:] = rng.uniform(-2.0, 15.0, (n, 4))
        loop.act[:] = rng.uniform(0.0, 13.0, (n, 4))
        loop.efficiency[:] = rng.choice([1.0, 0.5], (n, 4))
        act, ctrl, eff = (a.ravel().copy() for a in (loop.act, loop.ctrl, loop.efficiency))
        loop.step()
        _rotor_step(qpos, ctrl, act, eff, r.body, r.arm, r.yaw, r.tau, r.thrust_max, xb, 0.002)
        assert np.abs(xa - xb).max() <= 1e-12 and np.abs(act - loop.act.ravel()).max() <= 1e-12
        assert np.abs(xa[r.body, 2]).min() > 0.0


# Flown with MuJoCo's rotor actuators (the code before swarm_mj.loop.rotors), seed 0, NumPy and compiled
# loops alike: time to goal and the UAVs' positions half way (log row len // 2) and at the end.
# (random_forest's flight was pinned here too until the safety filter's obstacle limit became the
# nearest command meeting every surface's limit (issue 16's forest stalls: docs/RESULTS.md, "Harder
# maps"): that planner has no switch back to the two simultaneous passes, and this old planner's
# followers, with the raw feed-forward and no guard, climb and sink by metres among the columns
# either way (zmax 4.2 m before, 6.7 m after), so their positions no longer say anything of the rotors.)
BEFORE = {
    "target_behind_obstacle": (13.32, 6660, [
        [30.34027114705015, 6.648838824399793, 2.0009858742003854], [28.60364029921451, 7.2475899596582725, 2.324791509888021],
        [27.04755815396556, 5.973607328745556, 2.0077064596374297], [26.412330381061427, 8.312889223854679, 1.9885080309966452],
        [25.425624185130662, 5.528238824404494, 1.9779932427352935]], [
        [39.96360530552238, 0.033694657150584985, 2.0024181000560977], [38.96926120921411, 1.0391472659155627, 2.004509842291658],
        [38.849995858312205, -0.8247668653960839, 1.9874629631269858], [37.87664638628966, 2.0932548444726695, 1.996823538185507],
        [37.6967080104165, -1.6194989067697065, 2.0716730276264173]]),
}


def _planner_of_then(scenario: str) -> dict:
    import tomllib

    from swarm_mj.scenario import SCENARIO_DIR

    d = tomllib.loads((SCENARIO_DIR / f"{scenario}.toml").read_text())
    d.setdefault("planner", {}).update(safety_guard=False, trail_lookahead=1e6, accel_ff_tau=0.0, brake_first=False,
                                       vertical_rates=False)
    return d


@pytest.mark.parametrize("scenario", sorted(BEFORE))
def test_flights_are_the_ones_flown_with_mujoco_actuators(scenario):
    import swarm_mj
    t_goal, steps, mid, end = BEFORE[scenario]
    # the planner of that time: without the safety filter's guard, the trail pursuit, the reference's
    # low-passed feed-forward and its braking-first slew (issue 16), and the airframe's vertical rates on
    # the command, which change these flights (their effect: docs/planner.md, sections 5, 6 and 13)
    run = swarm_mj.fly(swarm_mj.Scenario.from_dict(_planner_of_then(scenario)), seed=0)
    assert run.prepared.model.nu == 0
    assert (run.status, run.result.steps) == ("reached", steps)
    assert run.result.time_to_goal_s == pytest.approx(t_goal, abs=1e-9)
    pos = run.log.pos
    assert np.abs(pos[len(pos) // 2] - mid).max() <= 1e-6  # measured ~1e-12 m
    assert np.abs(pos[-1] - end).max() <= 1e-6


def test_a_model_with_rotor_actuators_is_refused_by_the_simulation():
    """Its actuators would push on top of the loop's own rotor wrench: one clear error instead."""
    from swarm_mj.loop.sim import Simulation
    vehicle, (ma, _) = _pair()
    with pytest.raises(ValueError, match="without actuators.*nu=12"):
        Simulation(ma, len(STARTS), vehicle)
