"""The fused tick's first compile shared with a helper process (controllers/planning/tick_warm.py).

A slice assignment of mismatched shapes still raises numba's ValueError with the short message; the
helper is not started when the tick is in the cache or when switched off; a helper run into an empty
numba cache saves the kernels of the tick's last step, so that a second process compiling that step
loads them and compiles only the step itself; and the compile notice counts the helper's functions.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from swarm_mj.controllers.planning import tick_warm

ROOT = Path(__file__).resolve().parents[1]


def test_a_mismatched_slice_assignment_still_raises():
    tick_warm.short_slice_error()

    @njit(cache=False)
    def assign(a, b):
        a[:] = b

    a = np.zeros(3)
    assign(a, np.ones(3))
    assert a.tolist() == [1.0, 1.0, 1.0]
    with pytest.raises(ValueError, match="cannot assign slice from input of different size"):
        assign(a, np.ones(4))


def test_a_helper_only_when_the_tick_is_not_compiled_and_not_switched_off(monkeypatch):
    started = []

    class Helper:  # stands for the process: what `stop` reads of it
        def poll(self):
            return 0

        def communicate(self, timeout=None):
            return '{"compiled": 3, "seconds": 1.5}\n', None

    def popen(args, **kw):
        started.append(args)
        return Helper()

    monkeypatch.setattr(tick_warm.subprocess, "Popen", popen)
    monkeypatch.setattr(tick_warm, "_tick_cached", lambda: False)  # as on a first run
    monkeypatch.setenv("SWARM_MJ_JIT_HELPER", "0")
    assert tick_warm.start() is None and not started
    monkeypatch.delenv("SWARM_MJ_JIT_HELPER")
    helper = tick_warm.start()
    assert started and started[0][1:] == ["-m", "swarm_mj.controllers.planning.tick_warm"], started
    assert tick_warm.start() is None and len(started) == 1  # one helper at a time
    before = tick_warm.helped()[0]
    tick_warm.stop(helper)
    assert tick_warm.helped()[0] == before + 3  # what it compiled, counted in the run's notice
    monkeypatch.setattr(tick_warm, "_tick_cached", lambda: True)  # the tick in numba's cache: no helper
    assert tick_warm.start() is None and len(started) == 1
    tick_warm.stop(None)  # nothing to stop


_COUNT = """
import json, sys
from numba.core import event
from swarm_mj.controllers.planning import tick_warm
names = []
class L(event.Listener):
    def on_start(self, ev):
        names.append(ev.data["dispatcher"].py_func.__name__)
    def on_end(self, ev):
        pass
event.register("numba:compile", L())
tick_warm.short_slice_error()
step, sig = tick_warm.HELPER_STEPS[0]
step.compile(sig)
print(json.dumps(names))
"""


@pytest.mark.slow
def test_the_helper_saves_the_kernels_of_the_last_step(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=str(ROOT))
    first = subprocess.run([sys.executable, "-c", _COUNT], env=env, capture_output=True, text=True, cwd=ROOT)
    assert first.returncode == 0, first.stderr[-2000:]
    compiled = json.loads(first.stdout.splitlines()[-1])
    assert "monitors" in compiled and "window_step" in compiled and "record_crumb" in compiled, compiled
    again = subprocess.run([sys.executable, "-c", _COUNT], env=env, capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.loads(again.stdout.splitlines()[-1]) == [], "everything was in the cache"


def test_the_notice_counts_the_helpers_functions(capsys, monkeypatch):
    from swarm_mj import jit_notice

    monkeypatch.setattr(jit_notice, "quiet", False)
    jit_notice.watch()
    jit_notice.report()
    capsys.readouterr()
    monkeypatch.setattr(tick_warm, "_helped", [tick_warm._helped[0] + 58, 0.0])
    jit_notice.report()
    err = capsys.readouterr().err
    assert err.startswith("swarm-mj: compiled 58 numba functions in ") and "58 of them in a second process" in err, err
    jit_notice.report()
    assert capsys.readouterr().err == ""


@pytest.mark.slow
def test_the_helper_ends_when_its_parent_is_killed(tmp_path):
    """A run killed by a signal that runs no `atexit` (here SIGKILL) leaves no helper compiling: the
    helper of a first run (an empty numba cache) is gone at once, by the kernel's parent-death signal
    (0.0-0.1 s measured), not at its next print into the dead parent's pipe (0.7-2.6 s without it)."""
    import signal
    import time

    if os.environ.get("NUMBA_DISABLE_JIT", "0") != "0":
        pytest.skip("numba's JIT is off: no helper is started")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=str(ROOT))
    env.pop("SWARM_MJ_JIT_HELPER", None)
    pid = -1
    parent = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\n"
         "from swarm_mj.controllers.planning import tick_warm\n"
         "h = tick_warm.start()\n"
         "print(h.pid if h else -1, flush=True)\n"
         "time.sleep(60)\n"], stdout=subprocess.PIPE, text=True, env=env)
    try:
        pid = int(parent.stdout.readline())
        assert pid > 0, "no helper was started on an empty cache"
        time.sleep(3.0)  # the helper is compiling by now
        assert _alive(pid), "the helper ended on its own before the test"
        parent.send_signal(signal.SIGKILL)
        t0 = time.monotonic()
        while _alive(pid) and time.monotonic() - t0 < 10.0:
            time.sleep(0.02)
        gone = time.monotonic() - t0
        assert gone < 0.5, f"the helper went on for {gone:.2f} s after its parent was killed"
    finally:
        if parent.poll() is None:
            parent.kill()
        if pid > 0 and _alive(pid):  # a failed run of the test leaves no helper compiling either
            os.kill(pid, signal.SIGKILL)


def _alive(pid: int) -> bool:
    """Whether process pid runs (a zombie, dead but not yet reaped by init, counts as ended)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False
