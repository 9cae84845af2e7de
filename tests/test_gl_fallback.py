"""The OpenGL backend choice: EGL by default, OSMesa when EGL fails and was not forced, one clear error."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# Run in a fresh interpreter: the backend can only be chosen before mujoco is imported.
SCRIPT = """
import os, sys, warnings
from swarm_mj.video import gl
from swarm_mj.errors import InputError
works = set(sys.argv[1].split(",")) - {""}
gl._probe_subprocess = lambda backend, timeout_s=120.0: None if backend in works else f"{backend} is broken"
gl.select_backend(sys.argv[2] or None)
try:
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        gl.check_rendering()
    print("OK", os.environ["MUJOCO_GL"])
except InputError as e:
    print("ERR", e)
"""


def choose(works: str, requested: str = "") -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    r = subprocess.run([sys.executable, "-c", SCRIPT, works, requested], capture_output=True, text=True,
                       env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


@pytest.mark.parametrize(("works", "requested", "expect"), [
    ("egl,osmesa", "", "OK egl"),  # EGL is the default
    ("osmesa", "", "OK osmesa"),  # EGL broken, not forced: fall back
    ("osmesa", "egl", "ERR"),  # EGL forced: no silent fallback
    ("", "", "ERR"),  # nothing works: one message
])
def test_backend_choice_and_fallback(works, requested, expect):
    out = choose(works, requested)
    assert out.startswith(expect), out
    if expect == "ERR":
        assert "apt-get install" in out and "--no-video" in out, out
