"""Every shipped scenario's description is a claim about a run of today: fly it and check the mechanism.

Keywords of the `description` (what `swarm-mj list` and the README show) and what the run must log:
"single file" -> a formation break and re-form; "global route" -> the route stage on, the goal
reached, no virtual target needed; "virtual target" with "--variant adapted" -> the adapted variant's
flight logs one; every default flight of a shipped scenario reaches its goal without contact.
"""

from __future__ import annotations

import pytest

from swarm_mj.run.runner import fly, metrics_of, prepare
from swarm_mj.scenario import list_scenarios

SCENARIOS = [s.name for s in list_scenarios()]


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_the_description_says_what_the_run_does(name: str) -> None:
    sc = next(s for s in list_scenarios() if s.name == name)
    d = sc.description.lower()
    p = prepare(name, seed=0)
    m = metrics_of(p, fly(p))
    assert m["status"] == "reached" and m["contacts"] == 0, (name, m["end_reason"])
    if "single file" in d:
        assert [e for _, e in p.planner.break_events][:2] == ["break", "reform"], name
    if "global route" in d:
        assert m["planner_switches"]["route"] is True
    if "virtual target" in d and "--variant adapted" in d:
        q = prepare(name, variant="adapted", seed=0, duration_s=40.0)
        a = metrics_of(q, fly(q))
        assert a["status"] == "reached" and a["virtual_target_events"] > 0, name
    if "virtual target" in d and "--variant" not in d:  # a default run said to escape by one must log one
        assert m["virtual_target_events"] > 0, name
