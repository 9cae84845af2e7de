"""The two mechanisms behind the harder maps' deadlocks (docs/RESULTS.md, "Harder maps"), each by hand.

1. The obstacle limit of the safety filter keeps the way between surfaces: a cruise-speed command
   with a surface at its stopping distance behind it and two ahead, either side of a gap, leaves
   the filter with the speed both allow, not stopped (the two simultaneous passes it replaced
   summed both corrections, sent the command back into the surface behind, and then cut it to 0:
   forest followers and leaders stalled 0.80 m from a column for the rest of the run).
2. A follower's trap window holds samples of the V only: at the re-form its target jumps metres,
   and a window that began in the column read that jump as no progress (slalom_channel seed 8's
   34 column <-> V flips, a follower's virtual target fired at each).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_mj.controllers.planning.formation import PAPER_TREE
from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.planner import SwarmPlanner
from swarm_mj.controllers.planning.planner_config import PlannerConfig
from swarm_mj.controllers.planning.safety_filter import limit_obstacles
from swarm_mj.controllers.planning.state import FormationSpec
from swarm_mj.controllers.planning.virtual_targets import VirtualTargets

A, T_R, STOP = 2.0, 0.25, 0.8  # brake_accel, reaction_time, obstacle_safe + stop_margin (the defaults)


def _stoppable(d: float) -> float:
    return math.sqrt(max(d - STOP, 0.0) * 2.0 * A + (A * T_R) ** 2) - A * T_R


@pytest.mark.parametrize("compiled", [True, False])
def test_a_fast_command_between_two_surfaces_keeps_their_common_speed(compiled: bool) -> None:
    half = math.radians(25.0)  # the two surfaces ahead lie 25 deg either side of the command
    d_ahead = 1.5
    # outward normals (from each surface toward the UAV): behind, ahead-left, ahead-right
    normal = np.array([[[1.0, 0.0, 0.0], [-math.cos(half), -math.sin(half), 0.0],
                        [-math.cos(half), math.sin(half), 0.0]]])
    dist = np.array([[STOP, d_ahead, d_ahead]])  # the one behind at the stopping distance: no approach at all
    V = np.array([[6.0, 0.0, 0.0]])
    kernel = limit_obstacles if compiled else limit_obstacles.py_func
    kernel(V, dist, normal, STOP, 2.0 * A, A * T_R, (A * T_R) ** 2, np.zeros((1, 3)))
    vmax = np.array([_stoppable(d) for d in dist[0]])
    approach = -(normal[0] @ V[0])
    assert (approach <= vmax + 1e-9).all(), (approach, vmax)  # every limit holds
    # the largest forward speed both surfaces ahead allow: v cos(25 deg) = their stoppable speed
    v_both = _stoppable(d_ahead) / math.cos(half)
    assert V[0, 0] >= 0.95 * v_both and abs(V[0, 1]) < 1e-4, (V, v_both)  # 1.38 m/s on, not 0


def _planner(compiled: bool) -> SwarmPlanner:
    offsets = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]], float)
    field = ObstacleField(np.array([[10.0, 8.0, 0.5, 6.0]]), np.zeros((0, 7)), np.zeros((0, 4)), ("c0",))
    start, goal = np.array([0.0, 0.0, 2.0]), np.array([30.0, 0.0, 2.0])
    cfg = PlannerConfig(kind="improved", trap_detector="window")
    return SwarmPlanner(cfg, FormationSpec(offsets, np.array(PAPER_TREE), start, goal, 0.5), field, 0.02,
                        compiled=compiled)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_follower_window_starts_at_the_re_form(compiled: bool) -> None:
    p = _planner(compiled)
    st = p.st
    det = p.stage(VirtualTargets).detector
    det.reset(st)
    window = det.window
    still = np.zeros((st.n, 3))
    st.column_blend = 1.0  # single file: every follower on its column slot (0.2 m off)
    for _ in range(window + 5):
        st.d_target[:] = 0.2
        flagged = det.candidates(st, still)
    st.column_blend = 0.0  # the V re-forms: every follower's target jumps 3 m, the UAVs still at rest
    first_flag = None
    for k in range(2 * window):
        st.d_target[:] = 3.0
        flagged = det.candidates(st, still)
        if flagged[1:].any() and first_flag is None:
            first_flag = k
    # not at the jump (a window begun in the column read it as no progress), but a full window of V later
    assert first_flag == window, (first_flag, window)
