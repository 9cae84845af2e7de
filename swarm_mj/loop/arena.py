"""A ready-to-run simulation of UAVs hovering in an arena, for tests and scripts (model + loop)."""

from __future__ import annotations

import numpy as np

from swarm_mj.controllers.flight.cascade import ControllerGains
from swarm_mj.model.airframe import Airframe, load_airframe
from swarm_mj.model.compile import compile_model
from swarm_mj.loop.sim import Simulation
from swarm_mj.model.world import build_arena


def arena_simulation(start_positions: np.ndarray, heading: float = 0.0, obstacles=(), goal=None,
                     airframe: Airframe | None = None, gains: ControllerGains | None = None,
                     name: str = "arena", controller="cascade", engine: str = "compiled") -> Simulation:
    """A ready-to-run simulation of UAVs hovering at start_positions (n, 3), for tests and scripts.
    gains None: the cascade's gains derived from the airframe; "se3" flies with its derived gains too
    (both derived by `Simulation` from the airframe's vehicle)."""
    airframe = airframe or load_airframe()
    starts = np.atleast_2d(np.asarray(start_positions, float))
    goal = starts[0] + (10.0, 0.0, 0.0) if goal is None else np.asarray(goal, float)
    model = compile_model(build_arena(name, starts, heading, tuple(obstacles), goal, airframe, actuators=False))
    sim = Simulation(model, starts.shape[0], airframe.vehicle, gains, controller=controller, engine=engine)
    sim.reset(starts, heading)
    return sim
