"""swarm-mj: a MuJoCo simulator for quadrotor swarms (the simulator side; flight software lives in `controllers`).

The Python API (README "Python API", docs/api.md) is loaded on first use, so ``import swarm_mj``
imports neither MuJoCo nor any GL library and prints nothing:

    fly, Run                       swarm_mj.api: fly a scenario, the finished run
    load_scenario, list_scenarios  shipped name or .toml path -> Scenario; the shipped ones
    Scenario                       Scenario.from_dict({...}): a scenario built in Python
    Setpoints, Planner, StateEstimate, Controller, ROTOR_THRUSTS, THRUST_TORQUES
                                   the planner and controller protocols (swarm_mj.controllers.protocols)
    InputError                     bad input: the message names the file, key and problem
    __version__                    the installed distribution's version (pyproject.toml's, one source)
"""

from __future__ import annotations

import importlib
import os

# The flight software is the repository's top-level controllers/ folder, installed as swarm_mj.controllers
# (pyproject.toml's package-dir mapping). Run from a checkout, this package's path also holds the
# repository root so that swarm_mj.controllers is that folder; an installed wheel has it in place.
_here = os.path.dirname(__file__)
if not os.path.isdir(os.path.join(_here, "controllers")) and os.path.isfile(
        os.path.join(_here, os.pardir, "controllers", "__init__.py")):
    __path__.append(os.path.dirname(_here))  # noqa: F821 - a package's own __path__

_LAZY = {
    "fly": "swarm_mj.api", "Run": "swarm_mj.api",
    "load_scenario": "swarm_mj.scenario", "list_scenarios": "swarm_mj.scenario", "Scenario": "swarm_mj.scenario",
    "Setpoints": "swarm_mj.controllers.protocols", "Planner": "swarm_mj.controllers.protocols",
    "StateEstimate": "swarm_mj.controllers.protocols", "Controller": "swarm_mj.controllers.protocols",
    "ROTOR_THRUSTS": "swarm_mj.controllers.protocols", "THRUST_TORQUES": "swarm_mj.controllers.protocols",
    "InputError": "swarm_mj.errors",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name == "__version__":  # importlib.metadata costs tens of ms: read on first use only
        from swarm_mj.run.provenance import package_version

        globals()[name] = value = package_version()
        return value
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'swarm_mj' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | {"__version__"})
