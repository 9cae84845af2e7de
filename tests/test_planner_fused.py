"""The fused planner tick (controllers/planning/planner_tick.py) against the composed one.

Two planners of one config fed the same inputs tick by tick (a kinematic stand-in of the vehicles
flying the composed planner's setpoints, with position noise), one on the fused tick (one compiled
call per tick), one composing its stages in Python (``fused=False``): every output within 1e-12 at
every tick, the same state record, the same virtual-target and formation-break events. Cases: the
default planner through a wall's gap, the traditional one, a concave trap that fires virtual
targets (both virtual-target laws), the governor, binding climb and descent rates, the safety filter's override with the re-form
guard, no obstacles. And a planner with a user's Python stage, a replaced hook or a stage without a
compiled kernel runs the composed path, the user's stage included.
"""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.planner import SwarmPlanner
from swarm_mj.controllers.planning.planner_config import ADAPTED_VARIANT, PlannerConfig
from swarm_mj.controllers.planning.state import FormationSpec
from swarm_mj.controllers.planning.uav_repulsion import KhatibPairRepulsion
from test_planner_compiled import FIELD, GOAL, PARENTS, START, V_OFFSETS

_ANG = np.linspace(-1.2, 1.2, 9)  # an arc of columns across the straight line, open toward the start
TRAP = ObstacleField(np.c_[12.0 + 3.0 * np.cos(_ANG), 3.0 * np.sin(_ANG), np.full(9, 0.5), np.full(9, 6.0)],
                     np.zeros((0, 7)), np.zeros((0, 4)), tuple(f"c{i}" for i in range(9)))
SPEC = FormationSpec(V_OFFSETS, PARENTS, START, GOAL, 0.5)
OUTPUTS = ("pos_sp", "vel_sp", "acc_sp", "slots", "virtual_target", "formation_error", "vt_active")

# name: (config, field, ticks, the events the case must show: breaks, virtual targets)
CASES = {
    "improved": ({}, FIELD, 700, (True, False)),
    "traditional": ({"kind": "traditional"}, FIELD, 500, (True, False)),
    "trap": ({"route": False}, TRAP, 1200, (True, True)),
    "trap-paper-laws": ({"route": False, "vt_mode": "add", "vt_law": "force", "trap_detector": "force"}, TRAP, 1200,
                        (True, True)),
    "trap-v-only": ({"route": False, "single_file": False}, TRAP, 1200, (False, True)),
    "governor": ({**ADAPTED_VARIANT, "uav_repulsion": "khatib"}, FIELD, 500, (False, False)),
    "override-guard": ({"limit_override": True, "reform_guard": True, "brake_first": False}, FIELD, 700,
                       (True, False)),
    "no-obstacles": ({}, ObstacleField.empty(), 300, (False, False)),
    "vertical-rates": ({"climb_rate": 0.02, "descent_rate": 0.02}, FIELD, 500, (True, False)),
}


def _fly(fused: SwarmPlanner, composed: SwarmPlanner, ticks: int, noise: float = 0.004) -> None:
    rng = np.random.default_rng(7)
    pos = START + V_OFFSETS
    vel = np.zeros_like(pos)
    for k in range(ticks):
        meas = pos + rng.normal(0.0, noise, pos.shape)
        a = composed.step(k * 0.02, meas, vel)
        b = fused.step(k * 0.02, meas, vel)
        for name in OUTPUTS:
            d = float(np.abs(getattr(a, name).astype(float) - getattr(b, name).astype(float)).max())
            assert d <= 1e-12, f"tick {k}: {name} differs by {d:.3g}"
        assert np.array_equal(composed.st.rec, fused.st.rec), f"tick {k}: state record differs"
        for _ in range(4):  # the vehicles: first-order lag toward the setpoints (tau = 0.1 s)
            vel = a.vel_sp + (a.pos_sp - pos) / 0.1
            pos = pos + vel * 0.005


@pytest.mark.parametrize("case", list(CASES))
def test_fused_and_composed_ticks_agree(case: str) -> None:
    kw, field, ticks, (breaks, vts) = CASES[case]
    cfg = PlannerConfig(**kw)
    fused, composed = SwarmPlanner(cfg, SPEC, field, 0.02), SwarmPlanner(cfg, SPEC, field, 0.02, fused=False)
    assert fused.fused is not None, fused.unfused_reason
    assert composed.fused is None
    _fly(fused, composed, ticks)
    assert fused.vt_events == composed.vt_events and fused.break_events == composed.break_events
    assert bool(composed.break_events) == breaks and bool(composed.vt_events) == vts  # the case shows what it tests


class CountingStage:
    """A user's stage written in Python: pushes every UAV along +y and counts its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def reset(self, st) -> None:
        self.calls = 0

    def force(self, t, st) -> None:
        self.calls += 1
        st.force[:, 1] += 50.0


def test_a_python_stage_runs_the_composed_path() -> None:
    cfg = PlannerConfig()
    p, plain = SwarmPlanner(cfg, SPEC, FIELD, 0.02), SwarmPlanner(cfg, SPEC, FIELD, 0.02)
    user = CountingStage()
    p.stages.append(user)
    p._bind()
    assert p.fused is None and "CountingStage" in p.unfused_reason
    pos, vel = START + V_OFFSETS, np.zeros((5, 3))
    for k in range(40):
        a, b = p.step(k * 0.02, pos, vel), plain.step(k * 0.02, pos, vel)
    assert user.calls == 40
    assert (a.vel_sp[:, 1] - b.vel_sp[:, 1]).min() > 0.1  # every UAV flies the user's push


def test_replaced_hooks_and_uncompiled_stages_run_the_composed_path() -> None:
    p = SwarmPlanner(PlannerConfig(), SPEC, FIELD, 0.02)
    calls = []
    lf = p.stages[0]
    lf.targets = lambda t, st, f=lf.targets: (calls.append(t), f(t, st))
    p._bind()
    assert p.fused is None and "replaced" in p.unfused_reason
    p.step(0.0, START + V_OFFSETS, np.zeros((5, 3)))
    assert calls == [0.0]
    paper = SwarmPlanner(PlannerConfig(uav_repulsion="paper"), SPEC, FIELD, 0.02)
    assert paper.fused is None and not any(isinstance(s, KhatibPairRepulsion) for s in paper.stages)
    assert SwarmPlanner(PlannerConfig(jerk_limit=True), SPEC, FIELD, 0.02).fused is None
    assert SwarmPlanner(PlannerConfig(), SPEC, FIELD, 0.02, compiled=False).fused is None


def test_a_copied_planner_flies_its_own_arrays() -> None:
    """copy.deepcopy of a fused planner: the copy's tick rebuilds its table (never the original's arrays)."""
    import copy

    cfg = PlannerConfig()
    a = SwarmPlanner(cfg, SPEC, FIELD, 0.02)
    pos, vel = START + V_OFFSETS, np.zeros((5, 3))
    for k in range(20):
        a.step(k * 0.02, pos, vel)
    b = copy.deepcopy(a)
    ref = SwarmPlanner(cfg, SPEC, FIELD, 0.02, fused=False)
    for k in range(20):
        ref.step(k * 0.02, pos, vel)
    before = a.st.p_ref.copy()
    for k in range(20, 60):
        ob, orf = b.step(k * 0.02, pos, vel), ref.step(k * 0.02, pos, vel)
        assert np.array_equal(ob.pos_sp, orf.pos_sp)
    assert np.array_equal(a.st.p_ref, before)  # the original untouched
