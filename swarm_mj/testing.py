"""Regression tests of the kind a user writes: "my planner / controller flies my maps without a contact".

    from swarm_mj.testing import assert_flies

    def test_no_contacts_on_my_map():
        assert_flies("maps/warehouse.toml", planner=MyPlanner(), seed=0)

`assert_flies` flies the scenario through `swarm_mj.fly` and raises AssertionError with a message
that names the run, the first contact's time and geoms (or the status and its reason), and the
numbers that failed. It returns the `Run` for further checks. The `swarm_run` pytest fixture
(import it into a conftest.py or a test module) is `assert_flies` for tests that prefer fixtures.
"""

from __future__ import annotations

from swarm_mj.api import Run, fly
from swarm_mj.names import RunStatus


def describe(run: Run) -> str:
    m = run.metrics
    return f"{m['scenario']} ({m['planner']} planner, {m['controller']} controller, seed {m['seed']})"


def assert_flies(scenario, planner=None, controller=None, *, seed: int | None = 0,
                 duration_s: float | None = None, reach_goal: bool = True, min_clearance_m: float | None = None,
                 min_separation_m: float | None = None, **fly_kwargs) -> Run:
    """Fly and assert: no contact; the goal reached (unless reach_goal=False: then no divergence);
    the least obstacle clearance and inter-UAV distance at least the given values (m), if given."""
    run = fly(scenario, planner, controller, seed=seed, duration_s=duration_s, **fly_kwargs)
    m, who = run.metrics, describe(run)
    if run.contacts:
        c = run.contacts[0]
        raise AssertionError(f"{who}: contact at t = {c.t:.3f} s between {c.a} and {c.b} "
                             f"({m['contacts']} contact(s); status {run.status}: {m['end_reason']})")
    if run.status == RunStatus.DIVERGED or (reach_goal and run.status != RunStatus.REACHED):
        raise AssertionError(f"{who}: status {run.status}: {m['end_reason']} "
                             f"(final goal distance {m['final_goal_distance_m']} m)")
    for key, least, what in (("min_obstacle_clearance_m", min_clearance_m, "obstacle clearance"),
                             ("min_inter_uav_distance_m", min_separation_m, "inter-UAV distance")):
        if least is not None and m[key] is not None and m[key] < least:
            raise AssertionError(f"{who}: least {what} {m[key]:.3f} m < {least:g} m")
    return run


try:
    import pytest
except ImportError:  # pytest is only needed for the fixture
    pytest = None

if pytest is not None:
    @pytest.fixture
    def swarm_run():
        """A fixture returning `assert_flies`: ``def test_map(swarm_run): swarm_run("maps/a.toml")``."""
        return assert_flies

