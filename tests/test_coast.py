"""The compiled loop flying the planner's fused tick itself (`Simulation._coast`, `engine.run_ticks`).

After a flight's first tick, `Simulation.run` hands whole planner periods, each opened by the fused
planner tick, to one numba call, and returns to the policy only when it has work (a planner event, a
contact, divergence, a fault due, the goal, a progress report, the time limit). These tests fly the
same flights with that path and with the per-tick Python path (`fused_tick` offered or not) and
require the same logs bit for bit, the same events and the same result, on flights that exercise
every return of the compiled loop.
"""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.controllers.planning.planner import SwarmPlanner
from swarm_mj.loop.log import SETPOINT_COLUMNS
from swarm_mj.run.runner import fly, prepare

COLUMNS = ("t", "qpos", "pos", "vel", "quat", "omega", "rotor_cmd", "rotor_thrust", "pos_sp", *SETPOINT_COLUMNS)


def _fly(coast: bool, scenario: str, monkeypatch, faults=(), stop_on_contact=True, progress=True, **kw):
    p = prepare(scenario, **kw)
    calls = {"step": 0, "ticks": 0, "progress": []}
    step = SwarmPlanner.step

    def counted(self, t, pos, vel):
        calls["step"] += 1
        return step(self, t, pos, vel)

    with monkeypatch.context() as m:
        m.setattr(SwarmPlanner, "step", counted)
        if not coast:
            m.setattr(SwarmPlanner, "fused_tick", lambda self: None)
        if faults:
            p.sim.schedule_faults(list(faults))
        r = fly(p, progress=calls["progress"].append if progress else None, stop_on_contact=stop_on_contact)
    return p, r, calls


def _same(a, b) -> None:
    (pa, ra, _), (pb, rb, _) = a, b
    assert (ra.status, ra.steps, ra.time_to_goal_s, ra.reason) == (rb.status, rb.steps, rb.time_to_goal_s, rb.reason)
    assert [(c.a, c.b, c.t) for c in ra.contacts] == [(c.a, c.b, c.t) for c in rb.contacts]
    for name in COLUMNS:
        assert np.array_equal(getattr(ra.log, name), getattr(rb.log, name)), name
    assert pa.planner.vt_events == pb.planner.vt_events
    assert pa.planner.break_events == pb.planner.break_events
    assert a[2]["progress"] == b[2]["progress"]


@pytest.mark.parametrize("scenario", ["random_forest", "local_minimum"])
def test_the_compiled_ticks_fly_the_per_tick_flight_bit_for_bit(scenario, monkeypatch):
    fast, slow = _fly(True, scenario, monkeypatch), _fly(False, scenario, monkeypatch)
    _same(fast, slow)
    ticks = slow[2]["step"]
    assert fast[1].status == "reached" and ticks > 500
    # Python ran the planner only at the first tick and after events: a small share of the ticks
    assert fast[2]["step"] < 0.1 * ticks
    assert len(fast[2]["progress"]) >= int(fast[1].sim_time_s) - 1  # one report per simulated second


def test_virtual_targets_engaged_inside_the_compiled_ticks_are_python_s_events(monkeypatch):
    """local_minimum without the route: the trap detector (inside the fused tick) fires, Python places
    the virtual targets and releases them (`FusedTick.after`), the single file breaks and re-forms."""
    kw = dict(planner_params={"route": False})
    fast, slow = _fly(True, "local_minimum", monkeypatch, **kw), _fly(False, "local_minimum", monkeypatch, **kw)
    _same(fast, slow)
    p, r, calls = fast
    assert r.status == "reached"
    assert len(p.planner.vt_events) >= 2 and len(p.planner.break_events) >= 2
    assert calls["step"] < 0.05 * slow[2]["step"]


def test_a_fault_a_contact_and_the_time_limit_return_to_the_policy(monkeypatch):
    """A rotor lost at 2.37 s (the compiled ticks return for it; no progress reports) takes a UAV down
    into the ground or a neighbour; with stop_on_contact off the flight goes on to its time limit."""
    kw = dict(duration_s=6.0, faults=[(2.37, 0, 0, 0.0)], stop_on_contact=False, progress=False)
    fast, slow = _fly(True, "random_forest", monkeypatch, **kw), _fly(False, "random_forest", monkeypatch, **kw)
    _same(fast, slow)
    r = fast[1]
    assert r.contacts and r.contacts[0].t > 2.37
    assert r.status == "collision" and "the run went on" in r.reason
    assert r.steps == 3000  # 6 s at 500 Hz: the time limit ended it


@pytest.mark.parametrize("wrapper", ["cbf", "comms"])
def test_a_wrapped_planner_is_called_every_tick(wrapper, monkeypatch):
    """The CBF safety filter and the comms link wrap the built-in planner (and pass its attributes on):
    their own step must run at every tick, so the compiled loop never flies the inner fused tick."""
    from swarm_mj.controllers.planning.cbf_filter import CbfSafety
    from swarm_mj.loop.comms import CommsLink

    cls = CbfSafety if wrapper == "cbf" else CommsLink
    calls = []
    step = cls.step
    monkeypatch.setattr(cls, "step", lambda self, t, pos, vel: calls.append(t) or step(self, t, pos, vel))
    p = prepare("random_forest", duration_s=2.0, **({"safety": "cbf"} if wrapper == "cbf" else {"disturbance": "light"}))
    assert isinstance(p.planner, cls)
    r = fly(p)
    assert len(calls) == r.steps // p.sim.plan_every  # every tick went through the wrapper


def test_periods_flown_inside_the_compiled_ticks_end_every_touch(monkeypatch):
    """Per tick, every period without a contact clears the contact tracker (a touch has ended), so a
    new touch of the same pair is a new event. The periods the compiled loop flies in one call had no
    contact either: at its next return the tracker must be as clear as the per-tick path leaves it. A
    pair left in the tracker at the start of the coasting (as a touch lasting to a period's last step
    leaves it) is gone at every return after whole periods were flown."""
    from swarm_mj.loop.sim import Simulation

    seen = []
    coast, period = Simulation._coast, Simulation._period

    def coast_with_a_touch(self, ep, tick):
        self.contact_tracker.active.add((-1, -2))
        return coast(self, ep, tick)

    def period_seen(self, ep, command, first=None, c0=None):
        seen.append(set(self.contact_tracker.active))
        return period(self, ep, command, first, c0)

    monkeypatch.setattr(Simulation, "_coast", coast_with_a_touch)
    monkeypatch.setattr(Simulation, "_period", period_seen)
    r = fly(prepare("random_forest", duration_s=4.0))
    assert r.status == "timeout" and len(seen) >= 2, (r.status, len(seen))
    assert seen[0] == set()  # the first tick (per tick, before the coasting) saw no touch
    assert all((-1, -2) not in s for s in seen[1:]), seen


def test_a_planner_subclass_with_its_own_step_is_called_every_tick(monkeypatch):
    """A user's SwarmPlanner subclass that overrides `step` (logging, clamping) inherits `fused_tick`;
    the compiled loop must not fly the built-in tick in its place."""
    calls = []

    class Logged(SwarmPlanner):
        def step(self, t, pos, vel):
            calls.append(t)
            return super().step(t, pos, vel)

    p = prepare("random_forest", duration_s=2.0)
    p.planner.__class__ = Logged
    assert p.planner.fused_tick() is None
    r = fly(p)
    assert len(calls) == r.steps // p.sim.plan_every


def test_a_nan_position_is_never_within_the_goal():
    """`within_goal` is the one body of the goal test for both loop paths: a NaN state (a point-mass
    flight has no divergence check) must not read as reached, nor a position array of another shape."""
    from swarm_mj.loop.goal import GoalCheck, within_goal

    slots = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 2.0]])
    check = GoalCheck(slots, 0.5)
    assert check(slots + 0.1) and not check(slots + 1.0)
    nan = slots.copy()
    nan[1, 2] = np.nan
    assert not check(nan) and not within_goal.py_func(nan, slots, 0.25)
    with pytest.raises(ValueError, match="goal slots"):
        check(slots[:1])
