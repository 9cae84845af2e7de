"""Closed-loop tests of SwarmPlanner with a kinematic stand-in for the vehicle.

The stand-in tracks the setpoints like a well-tuned cascade: x' = vel_sp + (pos_sp - x)/tau with
tau = 0.1 s (a first-order lag toward pos_sp with velocity feed-forward), integrated at 200 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.planner import FormationSpec, SwarmPlanner
from swarm_mj.controllers.protocols import Setpoints
from swarm_mj.controllers.planning.planner_config import PlannerConfig
from swarm_mj.loop.goal import GoalCheck

V_OFFSETS = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]], float)
START = np.array([0.0, 0.0, 2.0])
DT = 0.02
TAU = 0.1
# A wide wall straight across the path, the goal 9.5 m behind it: a true local minimum.
WALL = ObstacleField(np.zeros((0, 4)), np.array([[20.0, 0.0, 3.0, 0.5, 6.0, 3.0, 0.0]]), np.zeros((0, 4)), ("wall",))


@dataclass
class Flight:
    t: np.ndarray  # (T,)
    pos: np.ndarray  # (T, n, 3)
    vel: np.ndarray  # (T, n, 3)
    vt_active: np.ndarray  # (T, n)
    reached_at: float | None
    planner: SwarmPlanner


def fly(kind: str, obstacles: ObstacleField, goal, duration: float, parents=(0, 1, 1, 2, 3),
        position_noise: float = 0.0, seed: int = 0, **params) -> Flight:
    """position_noise: white Gaussian (m, per axis) on the positions the planner is given."""
    cfg = PlannerConfig(kind=kind, **params)
    rng = np.random.default_rng(seed)
    spec = FormationSpec(V_OFFSETS, np.array(parents), START, np.asarray(goal, float), 0.5)
    planner = SwarmPlanner(cfg, spec, obstacles, DT)
    pos = START + V_OFFSETS
    vel = np.zeros_like(pos)
    planner.reset(pos)
    goal_check = GoalCheck(planner.goal_slots, spec.goal_tolerance)  # the simulator's goal test
    ts, ps, vs, vts = [], [], [], []
    reached = None
    t = 0.0
    while t < duration:
        meas = pos + rng.normal(0.0, position_noise, pos.shape) if position_noise > 0.0 else pos
        out = planner.step(t, meas, vel)
        for _ in range(4):
            # the vehicle's own position loop sees the same noisy estimate (fresh each substep)
            fb = pos + rng.normal(0.0, position_noise, pos.shape) if position_noise > 0.0 else pos
            vel = out.vel_sp + (out.pos_sp - fb) / TAU
            pos = pos + vel * (DT / 4)
        t += DT
        ts.append(t)
        ps.append(pos.copy())
        vs.append(vel.copy())
        vts.append(out.vt_active.copy())
        if goal_check(pos):
            reached = t
            break
    return Flight(np.array(ts), np.array(ps), np.array(vs), np.array(vts), reached, planner)


def min_pair_distance(pos: np.ndarray) -> float:
    d = np.linalg.norm(pos[:, :, None] - pos[:, None, :], axis=-1)
    iu = np.triu_indices(pos.shape[1], 1)
    return float(d[:, iu[0], iu[1]].min())


@pytest.mark.parametrize("kind", ["improved", "traditional"])
@pytest.mark.parametrize("parents", [(0, 1, 1, 2, 3), (0, 1, 1, 1, 1)])
def test_open_field_reaches_in_formation(kind: str, parents) -> None:
    f = fly(kind, ObstacleField.empty(), (40.0, 0.0, 2.0), 30.0, parents)
    assert f.reached_at is not None and f.reached_at < 14.0
    assert min_pair_distance(f.pos) >= 1.0
    speed = np.linalg.norm(f.vel, axis=-1)
    assert speed.max() <= 1.1 * 6.0
    assert speed.max() > 5.0  # it does cruise
    # in formation throughout: every follower within 0.5 m of its slot
    err = f.planner.out.formation_error
    assert err.max() < 0.5
    assert not f.vt_active.any()


def test_goal_behind_wide_wall_traditional_stalls() -> None:
    f = fly("traditional", WALL, (30.0, 0.0, 2.0), 40.0)
    assert f.reached_at is None
    leader = f.pos[:, 0]
    assert np.linalg.norm(leader[-1] - [30.0, 0.0, 2.0]) > 10.0  # stuck in front of the wall
    assert leader[-1, 0] < 19.5  # on the near side
    last = f.t > f.t[-1] - 10.0  # the last 10 s: stalled, not creeping
    assert np.ptp(leader[last], axis=0).max() < 0.3
    assert np.linalg.norm(f.vel[last], axis=-1).mean() < 0.2
    assert WALL.min_distance(f.pos.reshape(-1, 3)).min() >= 0.5


def test_outputs_preallocated_and_reused() -> None:
    cfg = PlannerConfig()
    spec = FormationSpec(V_OFFSETS, np.array([0, 1, 1, 2, 3]), START, np.array([40.0, 0, 2]), 0.5)
    planner = SwarmPlanner(cfg, spec, WALL, DT)
    pos = START + V_OFFSETS
    planner.reset(pos)
    out0 = planner.step(0.0, pos, np.zeros_like(pos))
    ids = {k: id(getattr(out0, k)) for k in vars(out0)}
    for i in range(1, 20):
        out = planner.step(i * DT, pos + 0.01 * i, np.zeros_like(pos))
        assert out is out0
        assert {k: id(getattr(out, k)) for k in vars(out)} == ids
    assert isinstance(out0, Setpoints)
    assert out0.pos_sp.shape == (5, 3) and out0.yaw_sp.shape == (5,) and out0.vt_active.dtype == bool


def test_goal_behind_wide_wall_improved_reaches_via_virtual_target() -> None:
    f = fly("improved", WALL, (30.0, 0.0, 2.0), 40.0, route=False)  # the route would avoid the trap
    assert f.reached_at is not None and f.reached_at < 30.0
    assert min_pair_distance(f.pos) >= 1.0
    assert WALL.min_distance(f.pos.reshape(-1, 3)).min() >= 0.5
    assert np.linalg.norm(f.vel, axis=-1).max() <= 1.1 * 6.0
    # the virtual target switched on in the trap (in front of the wall) and off after the escape
    ev = f.planner.vt_events
    on = [e for e in ev if e[1] == 0 and e[2] == "on"]
    off = [e for e in ev if e[1] == 0 and e[2] == "off"]
    assert on and off and off[0][0] > on[0][0]
    k_on = int(np.searchsorted(f.t, on[0][0]))
    assert f.pos[k_on, 0, 0] < 19.5 and abs(f.pos[k_on, 0, 1]) < 0.5  # trapped on the axis
    vt = f.planner.out.virtual_target[0]
    assert abs(vt[1]) > 6.0 + 1.0 and vt[0] < 19.5  # beside the wall, clear of its end
    assert not f.vt_active[-1].any()  # decayed away before the goal
    assert f.vt_active[:, 0].any()


# GNRON: columns 1.0 m (surface) beside the outer goal slots and 1.0 m ahead of the leader's goal.
GNRON = ObstacleField(
    np.array([[41.5, 0.0, 0.5, 6.0], [38.0, 3.5, 0.5, 6.0], [38.0, -3.5, 0.5, 6.0]]),
    np.zeros((0, 7)), np.zeros((0, 4)), ("a", "b", "c"),
)


def test_goal_near_obstacles_traditional_stops_short_improved_reaches() -> None:
    trad = fly("traditional", GNRON, (40.0, 0.0, 2.0), 30.0)
    assert trad.reached_at is None
    err = np.linalg.norm(trad.pos[-1] - trad.planner.goal_slots, axis=1)
    assert err.max() > 0.55  # the outer UAVs are held off their goal slots by the repulsion
    assert np.linalg.norm(trad.vel[-1], axis=1).max() < 0.05  # at rest: an equilibrium, not a crawl
    imp = fly("improved", GNRON, (40.0, 0.0, 2.0), 30.0)
    assert imp.reached_at is not None
    assert GNRON.min_distance(imp.pos.reshape(-1, 3)).min() >= 0.5
    assert min_pair_distance(imp.pos) >= 1.0


def test_config_from_mapping_validates() -> None:
    cfg = PlannerConfig.from_mapping("traditional", {"K": 80, "m": 2.5, "kind": "improved"}, 5.0)
    assert cfg.kind == "traditional" and cfg.K == 80.0 and cfg.m == 2.5 and cfg.cruise_speed == 5.0
    with pytest.raises(KeyError, match="did you mean 'eta'"):
        PlannerConfig.from_mapping("improved", {"etta": 1.0}, 6.0)
    with pytest.raises(TypeError, match="planner.rho0"):
        PlannerConfig.from_mapping("improved", {"rho0": "5"}, 6.0)
    with pytest.raises(ValueError, match="planner.m"):
        PlannerConfig.from_mapping("improved", {"m": 1.0}, 6.0)
    with pytest.raises(ValueError, match="planner.eta"):
        PlannerConfig.from_mapping("improved", {"eta": -1.0}, 6.0)
    with pytest.raises(ValueError, match="planner.kind"):
        PlannerConfig.from_mapping("apf", {}, 6.0)


# Two blocks side by side with a 2.4 m corridor (the dense_gap scenario's geometry).
GAP = ObstacleField(
    np.zeros((0, 4)),
    np.array([[19.0, 4.2, 3.0, 3.0, 3.0, 3.0, 0.0], [19.0, -4.2, 3.0, 3.0, 3.0, 3.0, 0.0]]),
    np.zeros((0, 4)), ("left", "right"),
)


def test_formation_breaks_in_narrow_gap_and_reforms_after() -> None:
    f = fly("improved", GAP, (40.0, 0.0, 2.0), 40.0)
    assert f.reached_at is not None
    assert GAP.min_distance(f.pos.reshape(-1, 3)).min() >= 0.5
    assert min_pair_distance(f.pos) >= 1.0
    ev = f.planner.break_events
    assert ev and ev[0][1] == "break" and ev[-1][1] == "reform"
    t_break, t_reform = ev[0][0], ev[-1][0]
    k_break = int(np.searchsorted(f.t, t_break))
    assert f.pos[k_break, 0, 0] < 16.0  # broken before the leader enters the corridor (x 16..22)
    k_reform = int(np.searchsorted(f.t, t_reform))
    assert f.pos[k_reform, -1, 0] > 22.0  # re-formed once the last UAV is through
    in_gap = (f.pos[:, :, 0] > 16.0) & (f.pos[:, :, 0] < 22.0)
    assert np.abs(f.pos[:, :, 1][in_gap]).max() < 0.7  # single file: every UAV >= 0.5 m from the walls


def test_leader_feedforward_keeps_formation_in_open_field() -> None:
    f = fly("improved", ObstacleField.empty(), (40.0, 0.0, 2.0), 30.0)
    spec_err = []
    p = f.planner
    for k in range(len(f.t)):
        slots = f.pos[k, p.st.parent_idx] + p.st.rel_world
        spec_err.append(np.linalg.norm(f.pos[k, 1:] - slots[1:], axis=1).max())
    assert max(spec_err) < 0.15  # parent velocity feed-forward: no lag chain down the tree


@pytest.mark.parametrize("seed", [0, 1])
def test_robust_to_2cm_position_noise(seed: int) -> None:
    """2 cm white position noise: open field in formation with no VT; the wall trap still escaped."""
    f = fly("improved", ObstacleField.empty(), (40.0, 0.0, 2.0), 30.0, position_noise=0.02, seed=seed)
    assert f.reached_at is not None and f.reached_at < 14.0
    assert not f.planner.vt_events and not f.planner.break_events
    assert min_pair_distance(f.pos) >= 1.0
    p = f.planner
    err = [np.linalg.norm(f.pos[k, 1:] - (f.pos[k, p.st.parent_idx] + p.st.rel_world)[1:], axis=1).max()
           for k in range(len(f.t))]
    assert max(err) < 0.2
    w = fly("improved", WALL, (30.0, 0.0, 2.0), 40.0, position_noise=0.02, seed=seed, route=False)
    assert w.reached_at is not None and w.reached_at < 30.0
    assert WALL.min_distance(w.pos.reshape(-1, 3)).min() >= 0.5
    assert min_pair_distance(w.pos) >= 1.0
    assert any(e[1] == 0 and e[2] == "on" for e in w.planner.vt_events)


def test_position_filter_cuts_noise_without_lag() -> None:
    """The gated filter: 2 cm white noise cut to < 0.4 x without lag; a clean estimate passes untouched."""
    cfg = PlannerConfig()
    spec = FormationSpec(V_OFFSETS, np.array([0, 1, 1, 2, 3]), START, np.array([40.0, 0, 2]), 0.5)
    planner = SwarmPlanner(cfg, spec, ObstacleField.empty(), DT)
    rng = np.random.default_rng(3)
    pos0 = START + V_OFFSETS
    planner.reset(pos0)
    errs, lag = [], []
    for k in range(500):
        t = k * DT
        truth = pos0 + np.array([0.5 * 2.0 * t * t, 0.0, 0.0])  # 2 m/s^2 along x
        vel = np.tile([2.0 * t, 0.0, 0.0], (5, 1))
        planner.position_filter.apply(truth + rng.normal(0.0, 0.02, truth.shape), vel)
        errs.append(planner.position_filter.filtered - truth)
    assert planner.position_filter.engaged  # the noise estimate engaged the filter
    e = np.array(errs[50:])
    assert abs(e.mean()) < 0.003  # no lag
    assert e.std() < 0.4 * 0.02
    planner.reset(pos0)
    for k in range(200):
        t = k * DT
        truth = pos0 + np.array([t * t, 0.0, 0.0])
        planner.position_filter.apply(truth, np.tile([2.0 * t, 0.0, 0.0], (5, 1)))
        lag.append(np.abs(planner.position_filter.filtered - truth).max())
    assert max(lag) == 0.0 and not planner.position_filter.engaged  # a clean estimate is used raw, bit for bit
