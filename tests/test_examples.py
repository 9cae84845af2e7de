"""Every script in examples/ runs (short flights), and CI collects the examples' own pytest file."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(p for p in (ROOT / "examples").glob("*.py") if not p.name.startswith("test_"))


def _run(script: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=600)


def test_the_examples_are_there():
    assert {p.name for p in SCRIPTS} >= {"custom_planner.py", "custom_controller.py"}
    assert (ROOT / "examples" / "test_my_maps.py").is_file()


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_example_script_flies_without_contact(script, tmp_path):
    r = _run(script, "--duration", "2", "--out", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "contacts 0" in r.stdout, r.stdout
    assert (tmp_path / "run" / "video.mp4").stat().st_size > 1000
    assert (tmp_path / "run" / "trajectory.png").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_example_script_reaches_the_goal(script):
    r = _run(script)
    assert r.returncode == 0, r.stderr[-2000:]
    assert ": reached (goal reached), contacts 0" in r.stdout, r.stdout


def test_ci_collects_the_examples_tests():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "examples" in cfg["tool"]["pytest"]["ini_options"]["testpaths"]
