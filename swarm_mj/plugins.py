"""Planners and controllers by name: built-in, installed (entry points) or `package.module:Name`.

A planner or controller name, on the command line (`--planner`, `--controller`, `sweep --planners`,
`sweep --controllers`), in `swarm_mj.fly(planner=..., controller=...)` or in a scenario file
(`[planner] kind`, `[controller] kind`), is one of:

- a built-in name: planners `improved`, `traditional`; controllers `cascade`, `se3`;
- the name of an entry point an installed package declares in the group `swarm_mj.planners` or
  `swarm_mj.controllers` (``[project.entry-points."swarm_mj.planners"] mine = "mypkg.plan:Mine"``);
- a reference `package.module:Name` (the module is imported with the current folder on the path, as
  `python -m` would) or `path/to/file.py:Name`; `Name` may be dotted (`module:Class.factory`).

The object named is a planner or controller itself, or a class or function that returns one.
A planner factory is called with the keyword arguments it declares among `scenario` (this seed's
`swarm_mj.Scenario`) and the other keys of the scenario's `[planner]` table; a controller factory
is called with no arguments (its `reset(vehicle, state)` gives it the airframe). What comes back must
satisfy the protocol (`swarm_mj.controllers.protocols`): every failure is one `InputError` naming the
argument, the name and what is wrong.

This module imports neither NumPy nor MuJoCo: `swarm-mj list` and `--help` stay light.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import sys
from pathlib import Path
from typing import Any

from swarm_mj.errors import InputError
from swarm_mj.names import Controller, Planner, values

PLANNER_GROUP = "swarm_mj.planners"
CONTROLLER_GROUP = "swarm_mj.controllers"
BUILT_IN_PLANNERS = (Planner.TRADITIONAL.value, Planner.IMPROVED.value)  # in the order `swarm-mj list` names them
BUILT_IN_CONTROLLERS = values(Controller)
PLANNER_NEEDS = ("reset", "step")
CONTROLLER_NEEDS = ("rate_hz", "output", "reset", "compute")


def installed(group: str) -> dict[str, str]:
    """name -> "module:attr" of the entry points installed in `group` (first of each name wins)."""
    from importlib.metadata import entry_points

    found: dict[str, str] = {}
    for ep in entry_points(group=group):
        found.setdefault(ep.name, ep.value)
    return found


def is_reference(name: str) -> bool:
    """A `module:Name` or `file.py:Name` reference (not a built-in or entry-point name)."""
    return ":" in name


def known(group: str) -> str:
    """The names one may give, for messages."""
    builtin = BUILT_IN_PLANNERS if group == PLANNER_GROUP else BUILT_IN_CONTROLLERS
    return ", ".join((*builtin, *installed(group))) + ", or package.module:Name"


def load(name: str, group: str, what: str) -> Any:
    """The object an entry-point name or a `module:Name` reference names (InputError if none)."""
    ref = name
    if not is_reference(name):
        ref = installed(group).get(name)
        if ref is None:
            raise InputError(f"{what} {name!r}: no built-in or installed name (expected {known(group)})")
    module_name, _, attr = ref.partition(":")
    if not module_name or not attr:
        raise InputError(f"{what} {name!r}: expected package.module:Name (a module, a colon, an attribute)")
    module = _import(module_name, name, what)
    obj: Any = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise InputError(f"{what} {name!r}: {module_name} has no attribute {attr!r}") from None
    return obj


def _import(module_name: str, name: str, what: str):
    if module_name.endswith(".py"):
        path = Path(module_name)
        if not path.is_file():
            raise InputError(f"{what} {name!r}: no such file {module_name}")
        spec = importlib.util.spec_from_file_location(f"swarm_mj_plugin_{path.stem}", path)
        module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
        try:
            spec.loader.exec_module(module)  # type: ignore[union-attr]
        except Exception as e:  # noqa: BLE001 - the user's module failed to load: say so in one line
            raise InputError(f"{what} {name!r}: importing {module_name} failed: {type(e).__name__}: {e}") from None
        return module
    cwd = os.getcwd()
    added = cwd not in sys.path
    if added:
        sys.path.insert(0, cwd)
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        missing = e.name or module_name
        raise InputError(f"{what} {name!r}: no module named {missing!r} (is it installed, or importable from "
                         "the current folder?)") from None
    except Exception as e:  # noqa: BLE001 - the user's module raised while importing
        raise InputError(f"{what} {name!r}: importing {module_name} failed: {type(e).__name__}: {e}") from None
    finally:
        if added and sys.path and sys.path[0] == cwd:
            sys.path.pop(0)


def _lacks(obj: Any, needs: tuple[str, ...]) -> list[str]:
    return [a for a in needs if not hasattr(obj, a) or (a in ("reset", "step", "compute") and not callable(getattr(obj, a)))]


def _is_instance(obj: Any, needs: tuple[str, ...]) -> bool:
    return not inspect.isclass(obj) and not _lacks(obj, needs)


def _call(factory: Any, kwargs: dict, name: str, what: str) -> Any:
    try:
        return factory(**kwargs)
    except InputError:
        raise
    except Exception as e:  # noqa: BLE001 - the user's factory failed: one line naming it
        raise InputError(f"{what} {name!r}: calling {getattr(factory, '__name__', name)} failed: "
                         f"{type(e).__name__}: {e}") from None


def make_planner(name: str, what: str = "--planner", scenario: Any = None, params: dict | None = None) -> Any:
    """The planner object `name` (not a built-in kind) gives, checked against the protocol.

    scenario and params (the [planner] table's other keys) go to a factory that declares them."""
    obj = load(name, PLANNER_GROUP, what)
    params = dict(params or {})
    if not _is_instance(obj, PLANNER_NEEDS):
        if not callable(obj):
            raise InputError(f"{what} {name!r}: {type(obj).__name__} is neither a planner (reset(pos), "
                             "step(t, pos, vel)) nor a class or function returning one")
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            sig = None
        accepts = set() if sig is None else set(sig.parameters)
        var_kw = sig is not None and any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
        unknown = [k for k in params if k not in accepts and not var_kw]
        if unknown:
            raise InputError(f"{what} {name!r}: takes no argument {unknown[0]!r} (from the scenario's [planner] "
                             f"table; it takes: {', '.join(sorted(accepts - {'scenario'})) or 'none'})")
        kwargs = dict(params)
        if "scenario" in accepts or var_kw:
            kwargs["scenario"] = scenario
        obj = _call(obj, kwargs, name, what)
    elif params:
        raise InputError(f"{what} {name!r} is a planner object, not a factory: it takes no [planner] keys "
                         f"(got {', '.join(params)})")
    missing = _lacks(obj, PLANNER_NEEDS)
    if missing:
        raise InputError(f"{what} {name!r}: {type(obj).__name__} is not a planner: it lacks {', '.join(missing)} "
                         "(a planner has reset(pos) and step(t, pos, vel) -> Setpoints; docs/api.md)")
    return obj


def make_controller(name: str, what: str = "--controller") -> Any:
    """The controller object `name` (not a built-in) gives, checked against the protocol."""
    obj = load(name, CONTROLLER_GROUP, what)
    if not _is_instance(obj, CONTROLLER_NEEDS):
        if not callable(obj):
            raise InputError(f"{what} {name!r}: {type(obj).__name__} is neither a controller nor a class or "
                             "function returning one")
        obj = _call(obj, {}, name, what)
    check_controller(obj, f"{what} {name!r}")
    return obj


def check_controller(obj: Any, where: str) -> None:
    """InputError unless `obj` has the controller protocol's attributes, a valid rate and output."""
    missing = _lacks(obj, CONTROLLER_NEEDS)
    if missing:
        raise InputError(f"{where}: {type(obj).__name__} is not a controller: it lacks {', '.join(missing)} "
                         "(a controller has rate_hz, output, reset(vehicle, state), compute(t, state, sp); docs/api.md)")
    if obj.output not in ("rotor_thrusts", "thrust_torques"):
        raise InputError(f"{where}: output = {obj.output!r} (expected 'rotor_thrusts' or 'thrust_torques')")


def listing() -> list[tuple[str, str]]:
    """(kind, one line) for `swarm-mj list`: the built-in and installed planners and controllers."""
    rows = []
    for kind, group, builtin in (("planners", PLANNER_GROUP, BUILT_IN_PLANNERS),
                                 ("controllers", CONTROLLER_GROUP, BUILT_IN_CONTROLLERS)):
        extra = installed(group)
        text = ", ".join(builtin) + " (built in)"
        if extra:
            text += "; installed: " + ", ".join(f"{k} = {v}" for k, v in sorted(extra.items()))
        rows.append((kind, text + "; or package.module:Name"))
    return rows
