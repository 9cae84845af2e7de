"""A user's planner or controller object, held to its protocol at every call (controllers/protocols.py).

`fly(..., planner=obj)` and `fly(..., controller=obj)` fly the object through these wrappers: an
exception raised inside the object's call, or a return value the protocol does not allow (None,
another type, wrong shapes, NaN), becomes one `PlannerError` / `ControllerError` naming the object,
the call and the time, instead of an AttributeError or a broadcasting error from deep in the loop.
Both are `InputError`s: the command line's one line, exit status 2. The checks cost a few array
shape and finiteness tests per call.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from swarm_mj.errors import ControllerError, PlannerError

_SETPOINT_SHAPES = (("pos_sp", 3), ("vel_sp", 3), ("acc_sp", 3), ("yaw_sp", 0))
#: The optional overlay fields (None: not shown), each of this shape when given.
_OVERLAY_SHAPES = (("slots", 3), ("virtual_target", 3), ("vt_active", 0), ("formation_error", 0))


def _describe(v: Any) -> str:
    if isinstance(v, np.ndarray):
        return f"an array of shape {v.shape} ({v.dtype})"
    return f"{type(v).__name__} {v!r}"[:120]


def _finite_array(v: Any, shape: tuple[int, ...]) -> str:
    """'' if v is a finite numeric array of `shape`, else what is wrong with it."""
    if np.iscomplexobj(v):
        return f"{_describe(v)}, not real numbers"
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return f"{_describe(v)}, not numbers"
    if a.shape != shape:
        return f"{_describe(v)}, expected shape {shape}"
    if not np.isfinite(a).all():
        return f"{_describe(v)} holding NaN or Inf"
    return ""


class CheckedPlanner:
    """`swarm_mj.controllers.protocols.Planner` around a user's object; other attributes are the object's."""

    def __init__(self, planner: Any, n: int) -> None:
        who = type(planner).__name__
        for name in ("reset", "step"):
            if not callable(getattr(planner, name, None)):
                raise PlannerError(f"the planner {who} has no method {name}() (a planner needs reset(pos) and "
                                   "step(t, pos, vel) -> Setpoints; see swarm_mj.controllers.protocols.Planner)", key="planner")
        self.planner, self.n, self.who = planner, n, who
        self.name = str(getattr(planner, "name", who))

    def __getattr__(self, name: str) -> Any:  # vt_events and the like
        return getattr(self.__dict__["planner"], name)

    def _fail(self, call: str, what: str) -> PlannerError:
        return PlannerError(f"the planner {self.who}: {call} {what} (see swarm_mj.controllers.protocols.Planner)", key="planner")

    def reset(self, pos: np.ndarray) -> None:
        try:
            self.planner.reset(pos)
        except Exception as e:  # noqa: BLE001 - the user's code: any exception is its failure
            raise self._fail("reset(pos)", f"raised {type(e).__name__}: {e}") from e

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray):
        call = f"step(t={t:.3f} s, pos, vel)"
        try:
            sp = self.planner.step(t, pos, vel)
        except Exception as e:  # noqa: BLE001
            raise self._fail(call, f"raised {type(e).__name__}: {e}") from e
        for field, width in _SETPOINT_SHAPES:
            if not hasattr(sp, field):
                raise self._fail(call, f"returned {_describe(sp)}, not Setpoints (no '{field}')")
            bad = _finite_array(getattr(sp, field), (self.n, width) if width else (self.n,))
            if bad:
                raise self._fail(call, f"returned Setpoints whose {field} is {bad}")
        for field, width in _OVERLAY_SHAPES:
            v = getattr(sp, field, None)
            shape = (self.n, width) if width else (self.n,)
            if v is not None and (np.iscomplexobj(v) or np.shape(v) != shape):
                raise self._fail(call, f"returned Setpoints whose {field} is {_describe(v)}, expected None or "
                                       f"real numbers of shape {shape}")
        fix = {f: np.asarray(getattr(sp, f), dtype=np.float64) for f, _ in _SETPOINT_SHAPES
               if not (isinstance(getattr(sp, f), np.ndarray) and getattr(sp, f).dtype == np.float64)}
        return dataclasses.replace(sp, **fix) if fix else sp  # lists and ints as the loops' float64 arrays


class CheckedController:
    """`swarm_mj.controllers.protocols.Controller` around a user's object (its rate and output checked by the
    simulation when it is set)."""

    def __init__(self, controller: Any, n: int) -> None:
        who = type(controller).__name__
        missing = [a for a in ("rate_hz", "output", "reset", "compute") if not hasattr(controller, a)]
        missing += [a for a in ("reset", "compute") if a not in missing and not callable(getattr(controller, a))]
        if missing:
            raise ControllerError(f"the controller {who} lacks {', '.join(missing)} (a controller has rate_hz, output, "
                                  "reset(vehicle, state) and compute(t, state, sp); see swarm_mj.controllers.protocols.Controller)",
                                  key="controller")
        self.controller, self.n, self.who = controller, n, who
        self.rate_hz, self.output = controller.rate_hz, controller.output
        self.name = str(getattr(controller, "name", who))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["controller"], name)

    def _fail(self, call: str, what: str) -> ControllerError:
        return ControllerError(f"the controller {self.who}: {call} {what} (see swarm_mj.controllers.protocols.Controller)",
                               key="controller")

    def reset(self, vehicle, state) -> None:
        try:
            self.controller.reset(vehicle, state)
        except Exception as e:  # noqa: BLE001
            raise self._fail("reset(vehicle, state)", f"raised {type(e).__name__}: {e}") from e

    def compute(self, t: float, state, sp) -> np.ndarray:
        call = f"compute(t={t:.4f} s, state, sp)"
        try:
            u = self.controller.compute(t, state, sp)
        except Exception as e:  # noqa: BLE001
            raise self._fail(call, f"raised {type(e).__name__}: {e}") from e
        bad = _finite_array(u, (self.n, 4))
        if bad:
            raise self._fail(call, f"returned {bad}")
        return np.asarray(u, dtype=np.float64)
