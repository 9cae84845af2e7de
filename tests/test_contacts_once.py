"""One contact per pair of geoms per event, and the same first event named everywhere.

MuJoCo reports several contact points for one pair of touching geoms (a rotor disk against a wall
face); each pair is one event when it starts (swarm_mj/loop/sim.py `_contacts`), and the run's reason
(what the command line prints) names the first event, as the video's status line does.
"""

from __future__ import annotations

import numpy as np
import pytest

import swarm_mj
from swarm_mj.controllers.protocols import Setpoints
from swarm_mj.video.annotate import RunEvents


class _Straight:
    """Flies UAV1 straight along +x at 4 m/s, through whatever is there."""

    def reset(self, pos):
        self.n, self.p0 = len(pos), pos.copy()

    def step(self, t, pos, vel):
        sp = Setpoints.zeros(self.n)
        sp.pos_sp[:] = self.p0 + np.array([min(4.0 * t, 30.0), 0.0, 0.0])
        sp.vel_sp[:, 0] = 4.0
        return sp


WALL = swarm_mj.Scenario.from_dict({
    "name": "wall_hit", "duration_s": 4.0,
    "swarm": {"start": [0.0, 0.0, 2.0], "goal": [20.0, 0.0, 2.0], "formation": [[0.0, 0.0, 0.0]]},
    "obstacles": [{"shape": "box", "center": [8.0, 0.0, 2.0], "size": [0.5, 3.0, 2.0]}]})


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_each_touching_pair_is_one_event_and_the_reason_names_the_first(engine):
    run = swarm_mj.fly(WALL, planner=_Straight(), seed=0, engine=engine)
    events = [(c.t, c.a, c.b) for c in run.contacts]
    # both front rotors meet the wall face in the same step: two pairs, two events
    assert len(events) == 2 and len(set(events)) == 2, events
    assert {a for _, a, _ in events} == {"uav1/rotor_fl", "uav1/rotor_fr"}
    first = run.contacts[0]
    assert run.result.reason.startswith(f"contact {first.a} / {first.b} at t = ")
    video = RunEvents.from_metrics(run.metrics).status_at(run.result.sim_time_s)[0]
    assert f"{first.a} / {first.b}" in video, video  # the video's status line names the same event


def test_a_run_that_goes_on_records_each_touch_once():
    run = swarm_mj.fly(WALL, planner=_Straight(), seed=0, stop_on_contact=False, engine="numpy")
    events = [(c.t, c.a, c.b) for c in run.contacts]
    assert len(events) > 2 and len(events) == len(set(events)), len(events) - len(set(events))
    assert run.metrics["contacts"] == len(events)
