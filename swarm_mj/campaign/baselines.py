"""The baselines and disturbances of issue 21, assembled for a run: ORCA by name, the CBF wrapper.

`runner.prepare` calls these; each piece is flight software in controllers/planning (ORCA:
orca.py, the CBF safety filter: cbf_filter.py) or a disturbance of the simulator (swarm_mj.loop.disturbances).
"""

from __future__ import annotations

from swarm_mj.names import Baseline, values

BASELINES = values(Baseline)  # --planner names that are not SwarmPlanner kinds


def baseline_planner(name: str, layout, dt: float, compiled: bool):
    """The planner object of a baseline name (see BASELINES)."""
    if name == "orca":
        from swarm_mj.controllers.planning.orca import orca_for

        return orca_for(layout, dt, compiled=compiled)
    raise ValueError(f"unknown baseline planner {name!r} (one of {', '.join(BASELINES)})")


def check_safety(safety: str | None) -> str:
    """--safety's value, checked (None: "none")."""
    from swarm_mj.controllers.planning.cbf_filter import SAFETY_FILTERS
    from swarm_mj.errors import InputError

    safety = safety or "none"
    if safety not in SAFETY_FILTERS:
        raise InputError(f"--safety must be one of {', '.join(SAFETY_FILTERS)}, got {safety!r}")
    return safety


def wrap_safety(planner, prep):
    """`planner` inside the run's safety filter (prep.safety) and behind its [comms] board, or unchanged."""
    from swarm_mj.controllers.planning.cbf_filter import CbfSafety
    from swarm_mj.loop.comms import CommsBoard, CommsLink

    sim = prep.sim
    if getattr(prep, "safety", "none") == "cbf" and not isinstance(planner, (CbfSafety, CommsLink)):
        planner = CbfSafety(planner, prep.layout.field, sim.n, sim.rates.planner_dt, prep.airframe.radius,
                            compiled=getattr(sim, "engine", "compiled") == "compiled")
    comms = getattr(prep.scenario, "comms", None)
    if comms is not None and not isinstance(planner, CommsLink):
        board = CommsBoard(comms, sim.n, sim.rates.planner_dt, prep.seed)
        planner = CommsLink(planner, board, prep.parents)
    return planner


def extra_metrics(prep) -> dict:
    """metrics.json keys of the baselines: the safety filter's diagnostics (docs/metrics.md)."""
    planner = prep.planner
    out = {"safety": getattr(prep, "safety", "none"), "disturbance_level": getattr(prep, "disturbance", None),
           "disturbances": dict(getattr(prep, "disturbance_record", {}))}
    if callable(getattr(type(planner), "extra_metrics", None)):
        extra = planner.extra_metrics()
        if "comms" in extra:
            out["disturbances"]["comms"] = extra.pop("comms")
        out |= extra
    return out
