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


ENV_SCRIPTS = sorted((ROOT / "examples" / "envs").glob("*.py"))


def test_the_environment_examples_are_there():
    assert {p.name for p in ENV_SCRIPTS} >= {"random_rollout.py", "apf_policy.py"}


def test_random_policy_rollouts_run_in_every_environment():
    pytest.importorskip("gymnasium")
    r = _run(ROOT / "examples" / "envs" / "random_rollout.py", "--steps", "20")
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    for name in ("Swarm-v0 open_field:", "parallel_env open_field:", "RotorControl-v0:"):
        assert any(line.startswith(name) and "steps 20," in line for line in lines), r.stdout


@pytest.mark.slow
def test_the_apf_planner_as_a_policy_reaches_the_goal_through_the_environment():
    pytest.importorskip("gymnasium")
    r = _run(ROOT / "examples" / "envs" / "apf_policy.py", "--scenario", "target_behind_obstacle", "--seed", "0")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "target_behind_obstacle seed 0: reached" in r.stdout and "contacts 0" in r.stdout, r.stdout


def test_ci_collects_the_examples_tests():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "examples" in cfg["tool"]["pytest"]["ini_options"]["testpaths"]
