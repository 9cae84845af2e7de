"""A helper process's tie to the process that started it.

`end_with_parent()`, called first thing in a helper (the plot workers, `swarm_mj.plot.plot_workers`;
the tick's compile helper, `swarm_mj.controllers.planning.tick_warm`): the kernel kills the helper
when its parent ends, even by kill -9 or by a SIGTERM that runs no `atexit` (Linux's
PR_SET_PDEATHSIG; elsewhere nothing changes). A fork does not inherit it: a forked copy calls it
again. Linux ties it to the thread that started the helper: a helper started from a thread that
ends before the process is killed then too (this project starts its helpers from the main thread).
The standard library only.
"""

from __future__ import annotations

import os


def end_with_parent() -> bool:
    """Be killed (SIGKILL) when the parent process ends. False if the parent has already gone (then
    the helper should just end)."""
    import signal

    parent = os.getppid()
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    return os.getppid() == parent
