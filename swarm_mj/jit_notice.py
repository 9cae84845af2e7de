"""One line on stderr when a run had to compile numba functions instead of loading them from the cache.

Every numba kernel of the project (the compiled flight loop in `swarm_mj.loop.engine`, the controller's
and the planner's kernels in `controllers/`) is compiled on its first call and kept in numba's
on-disk cache (`__pycache__` beside its source), so only the first run after an install or a change
of the code compiles. `watch()` listens to numba's own "numba:compile" events, which fire on a
cache miss only (a cache load fires none), for any kernel of any module: the first compile of the
process says at once, in one line, that the one-time compile is running (a first run's progress bar
would otherwise show an ETA of an hour), and `report()` says once how many functions the run compiled
and how long that took, counting those a helper process compiled alongside for the fused planner tick
(controllers/planning/tick_warm.py). `swarm-mj warm` compiles them ahead.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from contextlib import contextmanager

_watch = None


def watch() -> None:
    """Start counting numba compilations in this process (idempotent; imports numba)."""
    global _watch
    if _watch is None:
        from numba.core import event

        class _Watch(event.Listener):
            def __init__(self) -> None:
                self.depth, self.count, self.seconds, self.told, self.told_helped = 0, 0, 0.0, 0, 0
                self._t0 = 0.0
                self.announced = False

            def on_start(self, ev) -> None:  # nested: compiling a kernel compiles the kernels it calls
                if self.depth == 0:
                    self._t0 = time.perf_counter()
                    if not self.announced and not quiet:
                        self.announced = True
                        _say(START_LINE)
                self.depth += 1
                self.count += 1

            def on_end(self, ev) -> None:
                self.depth -= 1
                if self.depth == 0:
                    self.seconds += time.perf_counter() - self._t0
                    for fn in list(_listeners):
                        fn(self.count - self.told, self.seconds)

        _watch = _Watch()
        event.register("numba:compile", _watch)


_listeners: list = []


def on_compiled(fn) -> Callable[[], None]:
    """Call fn(functions, seconds) after each compile this process finishes (counted since the last
    `report`), e.g. for a progress bar to show how far the one-time compile is; returns the remover."""
    _listeners.append(fn)
    return lambda: _listeners.remove(fn) if fn in _listeners else None


def compiled() -> tuple[int, float]:
    """(functions compiled, seconds spent compiling) in this process since `watch()`."""
    return (_watch.count, _watch.seconds) if _watch is not None else (0, 0.0)


def _helped() -> int:
    """Functions the fused tick's helper processes compiled (0 when none ran)."""
    warm = sys.modules.get("swarm_mj.controllers.planning.tick_warm")
    return warm.helped()[0] if warm is not None else 0


START_LINE = ("swarm-mj: compiling the numba kernels this run uses (once after an install or a change of the code; "
              "it takes a while; the flight follows)")


def _say(line: str) -> None:
    """One line on stderr, above a progress bar if one is drawn there (tqdm clears and redraws it)."""
    from tqdm import tqdm

    tqdm.write(line, file=sys.stderr)


quiet = False  # set through `silenced()`: `swarm-mj warm` reports its own totals, `run --quiet` none


@contextmanager
def silenced(on: bool = True):
    """No compile notice while inside (when `on`); the previous setting afterwards."""
    global quiet
    before = quiet
    quiet = quiet or on
    try:
        yield
    finally:
        quiet = before


def report(file=None) -> None:
    """If functions were compiled since the last report, say so in one line (stderr by default)."""
    if quiet or _watch is None:
        return
    helped = _helped()
    if _watch.count == _watch.told and helped == _watch.told_helped:
        return
    n, s, h = _watch.count - _watch.told, _watch.seconds, max(helped - _watch.told_helped, 0)
    _watch.told, _watch.seconds, _watch.told_helped = _watch.count, 0.0, helped
    alongside = f"{h} of them in a second process alongside; " if h else ""
    print(f"swarm-mj: compiled {n + h} numba function{'s' if n + h != 1 else ''} in {s:.1f} s ({alongside}the first run "
          "after an install or a change of the code); later runs load them from numba's cache",
          file=file or sys.stderr)
