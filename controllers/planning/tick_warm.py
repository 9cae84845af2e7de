"""The fused tick's first compile shared with a second process, and a slice error that compiles no strings.

A first run into an empty numba cache spends most of its compile on the fused tick: `planner_tick` and
the ~35 kernels it calls, which numba compiles one after another as it types the tick, saving each in
its on-disk cache. `start()` (SwarmPlanner, before its stages are built: the route search compiles its
own kernels meanwhile) starts `python -m` this module when the tick is not in the cache: it compiles
the tick's steps (planner_tick.py) on their own from the last one backward, which compiles and saves
the kernels each calls, while this process types the tick from its first step forward and loads from
the cache what the helper has saved by the time it gets there. `stop(helper)`, once the tick is
compiled, ends the helper and counts what it compiled (`helped()`, for swarm_mj.jit_notice). No helper
when the tick is in the cache, when numba's cache or JIT is off, or with SWARM_MJ_JIT_HELPER=0.

`short_slice_error()`: numba's CPU message for a slice assignment of mismatched shapes (``a[:] = b``)
formats both shapes at run time, so the first kernel with such an assignment compiles numba's string
functions too (some 40 of them, 3-7 s); numba's generic-target message (the same ValueError, without
the shapes) compiles nothing. Applied in this process by `start()` and in the helper.
"""

from __future__ import annotations

import atexit
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from numba import types
from numba.extending import overload

from . import planner_tick as tick

_T = types.Array(types.int64, 2, "C")
_REC = types.Array(types.float64, 1, "C")
# the steps the helper compiles, from the tick's end backward, with their signatures
HELPER_STEPS = ((tick.monitors, (_T, _REC, _REC, types.float64)), (tick.reference, (_T, _REC, _REC)),
                (tick.limit_command, (_T, _REC, _REC)), (tick.speed_limits, (_T, _REC, _REC)),
                (tick.forces, (_T, _REC, _REC, types.float64)), (tick.distances, (_T, _REC, _REC)),
                (tick.targets_and_geometry, (_T, _REC, _REC)))

_helped = [0, 0.0]  # functions the helpers of this process compiled, their compile seconds
_running: list = []  # the helper started and not yet stopped (one at a time)


def _mismatch(src_shapes, index_shape):
    raise NotImplementedError


@overload(_mismatch)
def _mismatch_impl(src_shapes, index_shape):
    def impl(src_shapes, index_shape):
        raise ValueError("cannot assign slice from input of different size")
    return impl


def short_slice_error() -> None:
    """Numba's slice-assignment shape error without the shapes in its message (module docstring; idempotent)."""
    from numba.np import arrayobj

    if hasattr(arrayobj, "raise_with_shape_context"):
        arrayobj.raise_with_shape_context = _mismatch


def _tick_cached() -> bool:
    """Whether numba's cache holds a tick compiled from the current planner_tick.py (True when unsure)."""
    if tick.planner_tick.overloads:
        return True
    try:
        return bool(tick.planner_tick._cache._cache_file._load_index())
    except Exception:  # numba's cache off (NullCache) or another numba's layout: no helper
        return True


def start():
    """The helper process compiling the tick's last steps, or None (module docstring)."""
    from numba.core import config

    short_slice_error()
    if _running or os.environ.get("SWARM_MJ_JIT_HELPER", "1") == "0" or config.DISABLE_JIT or _tick_cached():
        return None
    top = sys.modules[__name__.split(".")[0]]  # the top-level package this module is installed under
    root = Path(top.__file__).resolve().parents[1]  # the folder holding it, for a checkout that is not installed
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), *filter(None, [os.environ.get("PYTHONPATH")])]))
    try:
        helper = subprocess.Popen([sys.executable, "-m", __name__], stdout=subprocess.PIPE,
                                  stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, env=env, text=True)
    except OSError:
        return None
    _running.append(helper)
    atexit.register(stop, helper)  # a process that ends before its first tick ends its helper too
    return helper


def stop(helper) -> None:
    """End the helper (what it saved stays in the cache) and add what it compiled to `helped()`."""
    if helper is None or helper not in _running:
        return
    _running.remove(helper)
    if helper.poll() is None:
        helper.terminate()
    try:
        out, _ = helper.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        helper.kill()
        out, _ = helper.communicate()
    lines = [ln for ln in (out or "").splitlines() if ln.startswith("{")]
    if lines:
        last = json.loads(lines[-1])
        _helped[0] += last["compiled"]
        _helped[1] += last["seconds"]


def helped() -> tuple[int, float]:
    """(functions, compile seconds) that this process's helpers compiled, so far."""
    return _helped[0], _helped[1]


def _helper_main() -> None:
    """The helper: compile HELPER_STEPS in order, printing after each compile its running count (JSON).
    It ends with its parent (`swarm_mj.controllers.processes.end_with_parent`): a run ended by a signal
    that runs no `atexit` leaves no helper compiling."""
    from numba.core import event

    from ..processes import end_with_parent

    if not end_with_parent():
        return

    short_slice_error()
    counts = {"compiled": 0, "seconds": 0.0}
    depth = [0, 0.0]

    class _Count(event.Listener):
        def on_start(self, ev) -> None:
            if depth[0] == 0:
                depth[1] = time.perf_counter()
            depth[0] += 1
            counts["compiled"] += 1

        def on_end(self, ev) -> None:
            depth[0] -= 1
            now = time.perf_counter()
            if depth[0] == 0:
                counts["seconds"] += now - depth[1]
            running = now - depth[1] if depth[0] else 0.0
            print(json.dumps({"compiled": counts["compiled"], "seconds": counts["seconds"] + running}), flush=True)

    event.register("numba:compile", _Count())
    for step, sig in HELPER_STEPS:
        step.compile(sig)


if __name__ == "__main__":
    _helper_main()
