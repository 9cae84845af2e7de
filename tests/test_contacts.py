"""Contact checks catch every collision: prop strikes on obstacles, the ground, and UAV-UAV."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.flight.trajectories import LineReference, StepReference
from swarm_mj.loop.arena import arena_simulation
from swarm_mj.scenario import BoxSpec, CylinderSpec


def test_flying_into_a_column_is_a_collision_with_names_and_time():
    col = CylinderSpec(name="obstacle_00", center=(6.0, 0.0), radius=0.5, height=5.0)
    sim = arena_simulation([[0.0, 0.0, 2.0]], obstacles=(col,))
    r = sim.run(LineReference([0.0, 0.0, 2.0], [1.0, 0.0, 0.0], speed=3.0, accel=2.0, t_start=0.2), 10.0)
    assert r.status == "collision", r.reason
    ev = r.contacts[0]
    assert ev.a.startswith("uav1/") and ev.b == "obstacle_00"
    x_hit = r.log.pos[-1, 0, 0]
    # the rotor disks reach 0.36 m ahead of the centre: contact when the centre is ~0.36 m from the surface
    assert 6.0 - 0.5 - 0.45 < x_hit < 6.0 - 0.5 - 0.2, x_hit
    assert 2.0 < ev.t < 5.0


def test_a_rotor_clipping_a_box_edge_is_caught():
    """Fly past a box so that only the rotor disk (not the body) overlaps it."""
    box = BoxSpec(name="obstacle_00", center=(5.0, 1.0, 2.0), size=(0.5, 0.5, 2.0))
    # the box's near face is at y = 0.5; the rotor tips reach y = 0.18 + 0.13 = 0.31 from the centre
    sim = arena_simulation([[0.0, 0.25, 2.0]], obstacles=(box,))
    r = sim.run(LineReference([0.0, 0.25, 2.0], [1.0, 0.0, 0.0], speed=2.0, accel=2.0, t_start=0.2), 8.0)
    assert r.status == "collision", r.reason
    assert r.contacts[0].a.startswith("uav1/rotor_"), r.contacts[0]


def test_descending_into_the_ground_is_a_collision():
    sim = arena_simulation([[0.0, 0.0, 1.0]])
    r = sim.run(StepReference([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], t_step=0.2), 6.0)
    assert r.status == "collision"
    assert r.contacts[0].b == "ground" and r.contacts[0].a.startswith("uav1/")


def test_two_uavs_flying_through_each_other_collide():
    starts = np.array([[0.0, 0.0, 2.0], [4.0, 0.0, 2.0]])
    sim = arena_simulation(starts)
    r = sim.run(StepReference(starts, starts[::-1].copy(), t_step=0.2), 6.0)
    assert r.status == "collision"
    names = {r.contacts[0].a.split("/")[0], r.contacts[0].b.split("/")[0]}
    assert names == {"uav1", "uav2"}


def test_keep_going_records_each_contact_once_per_touch():
    sim = arena_simulation([[0.0, 0.0, 1.0]])
    r = sim.run(StepReference([0.0, 0.0, 1.0], [0.0, 0.0, -1.0], t_step=0.2), 4.0, stop_on_contact=False)
    assert r.status == "collision" and "went on" in r.reason  # a contact is a failed run, stopped or not
    # landing: a few geoms touch down, each recorded when its touch starts, not once per step
    assert 1 <= len(r.contacts) <= 8, r.contacts
    assert all(c.b == "ground" and c.a.startswith("uav1/") for c in r.contacts)


class _Saboteur(StepReference):
    """Hovers, then corrupts the state it is handed at t_bad (the arrays are views of MjData)."""

    def __init__(self, value: float, t_bad: float) -> None:
        super().__init__([0.0, 0.0, 2.0], [0.0, 0.0, 2.0])
        self.value, self.t_bad = value, t_bad

    def step(self, t, pos, vel):
        if t >= self.t_bad:
            vel[0, 0] = self.value
        return super().step(t, pos, vel)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # the controller fed NaN
@pytest.mark.parametrize("bad", ["nan", "inf"])
def test_non_finite_state_mid_run_is_divergence_at_that_time(bad):
    sim = arena_simulation([[0.0, 0.0, 2.0]])
    r = sim.run(_Saboteur(float(bad), 1.0), 3.0)
    assert r.status == "diverged", r.reason
    assert 1.0 <= r.sim_time_s <= 1.05, r.sim_time_s  # no silent reset to t = 0
    assert np.all(np.diff(r.log.t) > 0)
    assert not r.contacts
