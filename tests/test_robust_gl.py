"""A machine without working GL still flies, exports and plots; imports print nothing.

Each case runs the command in a fresh interpreter, because the GL backend is bound at import.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BROKEN_EGL = {"__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent.json"}


def _env(unset_gl: bool = True, **extra: str) -> dict:
    env = dict(os.environ)
    if unset_gl:
        env.pop("MUJOCO_GL", None)
        env.pop("PYOPENGL_PLATFORM", None)
    env.update(extra)
    return env


def _cli(*args: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swarm_mj.cli", *args], capture_output=True, text=True,
                          env=env, timeout=120)


def test_no_video_run_with_plots_needs_no_egl(tmp_path):
    out = tmp_path / "run"
    r = _cli("run", "open_field", "--no-video", "--quiet", "--duration", "0.5", "--out", str(out),
             env=_env(**BROKEN_EGL))
    assert r.returncode == 1, r.stderr  # 0.5 s is too short to arrive: a clean "timeout"
    assert "Traceback" not in r.stderr and r.stderr.strip() == "", r.stderr
    assert json.loads((out / "metrics.json").read_text())["status"] == "timeout"
    assert (out / "trajectory.png").stat().st_size > 10_000 and (out / "log.npz").exists()


def test_export_needs_no_egl(tmp_path):
    out = tmp_path / "w" / "world.xml"
    r = _cli("export", "sparse_columns", str(out), env=_env(**BROKEN_EGL))
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert out.stat().st_size > 1000


def test_building_a_world_through_the_api_needs_no_egl(tmp_path):
    # the commands that never render run with MUJOCO_GL=disabled; through the API MuJoCo binds EGL
    # (broken here) and only import_mjcf keeps dm_control's renderer from opening it at import
    # (a flight may load its model from the cache: building is what a cache miss or a notebook does)
    code = ("import swarm_mj\nfrom swarm_mj.model.world import build_world\n"
            "from swarm_mj.scenario import load_scenario, resolve\n"
            "root = build_world(resolve(load_scenario('sparse_columns'), 0))\nprint(len(root.to_xml_string()) > 1000)")
    root = str(Path(__file__).resolve().parents[1])  # this checkout's package, not an installed one
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=_env(**BROKEN_EGL, PYTHONPATH=root), timeout=120, cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == "True", r.stderr[-2000:]


def test_a_video_run_without_egl_is_one_clean_line_before_flying(tmp_path):
    out = tmp_path / "run"
    r = _cli("run", "open_field", "--quiet", "--duration", "0.5", "--out", str(out), env=_env(**BROKEN_EGL))
    if r.returncode == 1:  # OSMesa is installed here and the fallback rendered: a good outcome too
        assert (out / "video.mp4").exists()
        return
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "rendering is impossible" in lines[0] and "--no-video" in lines[0], r.stderr
    assert not out.exists()


def _egl_without_symbols(tmp_path) -> dict:
    """LD_LIBRARY_PATH to a libEGL that loads but has no EGL symbols (zlib under that name): PyOpenGL's
    import raises AttributeError, so `import mujoco` itself fails while MUJOCO_GL=egl."""
    import ctypes.util

    zlib = next((p for p in ("/lib/x86_64-linux-gnu/libz.so.1", "/usr/lib/x86_64-linux-gnu/libz.so.1",
                             "/usr/lib64/libz.so.1", "/lib64/libz.so.1") if os.path.exists(p)), None)
    if zlib is None or ctypes.util.find_library("z") is None:
        pytest.skip("no zlib shared library to stand in for a broken libEGL")
    lib = tmp_path / "badegl"
    lib.mkdir()
    for name in ("libEGL.so.1", "libEGL.so"):
        (lib / name).write_bytes(open(zlib, "rb").read())
    return {"LD_LIBRARY_PATH": str(lib)}


@pytest.mark.parametrize("gl", [None, "egl"])
@pytest.mark.parametrize("command", ["export", "sweep", "run"])
def test_a_libegl_that_breaks_mujocos_import_is_no_traceback(tmp_path, command, gl):
    # each was an AttributeError traceback from `import mujoco` (undefined symbol: eglQueryString)
    env = _env(**_egl_without_symbols(tmp_path), **({} if gl is None else {"MUJOCO_GL": gl}))
    out = tmp_path / "out"
    if command == "export":
        r = _cli("export", "sparse_columns", str(out / "world.xml"), env=env)
        assert r.returncode == 0 and r.stderr == "", r.stderr
        assert (out / "world.xml").stat().st_size > 1000
    elif command == "sweep":  # the sweep and its workers never render
        r = _cli("sweep", "open_field", "--seeds", "0", "--planners", "improved", "--duration", "0.3",
                 "--jobs", "1", "--quiet", "--out", str(out), env=env)
        assert r.returncode == 0 and r.stderr == "", r.stderr
        assert json.loads((out / "runs.jsonl").read_text())["status"] == "timeout"
    else:  # with video: the probe finds it before the flight
        r = _cli("run", "open_field", "--quiet", "--duration", "0.3", "--out", str(out), env=env)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, r.stderr
        assert "rendering is impossible" in lines[0] and "eglQueryString" in lines[0], lines
        assert not out.exists()


def test_glfw_without_a_display_prints_only_its_clean_error(tmp_path):
    env = _env(MUJOCO_GL="glfw")
    env.pop("DISPLAY", None)
    r = _cli("run", "open_field", "--quiet", "--duration", "0.5", "--out", str(tmp_path / "run"), env=env)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarm-mj: error: off-screen rendering is impossible"), r.stderr


@pytest.mark.parametrize("gl", [None, "glfw", "egl"])
def test_importing_the_package_and_its_modules_prints_nothing(gl):
    code = ("import importlib, pkgutil, swarm_mj\n"
            "for m in pkgutil.iter_modules(swarm_mj.__path__):\n"
            "    importlib.import_module('swarm_mj.' + m.name)\n")
    env = _env(**BROKEN_EGL) if gl is None else _env(MUJOCO_GL=gl)
    env.pop("DISPLAY", None)
    bare = subprocess.run([sys.executable, "-c", "import swarm_mj"], capture_output=True, text=True, env=env, timeout=60)
    assert bare.returncode == 0 and bare.stdout == "" and bare.stderr == "", bare.stderr
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0 and r.stdout == "" and r.stderr == "", r.stderr
