"""The names that are types (swarm_mj.names): import-free, equal to the strings they replace, one
home for the success rule, and each limit of the video in one table (swarm_mj.limits)."""

from __future__ import annotations

import argparse
import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from swarm_mj.controllers.planning.planner_config import KINDS
from swarm_mj import limits, names
from swarm_mj.names import Baseline, Camera, Controller, Dynamics, Engine, Planner, RunStatus, exit_status, run_ok

ROOT = Path(__file__).resolve().parents[1]


def test_the_module_imports_only_enum_and_loads_no_numpy():
    tree = ast.parse((ROOT / "swarm_mj" / "names.py").read_text())
    mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | {
        a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert mods == {"__future__", "enum"}, mods
    code = "import sys, swarm_mj.names, swarm_mj.limits, swarm_mj.cli_args\nprint('numpy' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.stdout.strip() == "False", r.stderr


def test_members_are_their_strings_in_json_and_text():
    assert RunStatus.REACHED == "reached" and f"{RunStatus.TIMEOUT}" == "timeout" and str(Engine.NUMPY) == "numpy"
    assert json.dumps({"status": RunStatus.COLLISION}) == '{"status": "collision"}'
    from swarm_mj.run.resolved import toml_value

    assert toml_value(Camera.CHASE) == '"chase"'


def test_the_built_in_names_are_those_the_code_accepts():
    from swarm_mj import plugins
    from swarm_mj.loop import point
    from swarm_mj.campaign.baselines import BASELINES

    assert set(names.values(Planner)) == set(KINDS) == set(plugins.BUILT_IN_PLANNERS)  # the flight software's own
    assert names.values(Controller) == plugins.BUILT_IN_CONTROLLERS == ("cascade", "se3")
    assert names.values(Baseline) == BASELINES
    assert point.DYNAMICS == names.values(Dynamics) == ("rigid", "point", "point-accel", "point-lag")


@pytest.mark.parametrize("status, contacts, ok", [("reached", 0, True), (RunStatus.REACHED, 0, True),
                                                  ("reached", 1, False), ("timeout", 0, False),
                                                  ("collision", 3, False), ("diverged", 0, False)])
def test_the_success_rule(status, contacts, ok):
    assert run_ok(status, contacts) is ok and exit_status(status, contacts) == (0 if ok else 1)


def test_the_success_rule_is_written_once():
    """No module of the simulator spells the rule itself: they call names.run_ok / exit_status."""
    rule = re.compile(r"status\"?\]? == (\"reached\"|RunStatus\.REACHED) and")
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "swarm_mj").rglob("*.py") if rule.search(p.read_text())]
    assert offenders == [str(Path("swarm_mj") / "names.py")], offenders


@pytest.mark.parametrize("size, ok", [((16, 16), True), ((3840, 2160), True), ((3842, 2160), False),
                                      ((3840, 2162), False), ((14, 480), False)])
def test_the_video_size_limit_is_the_same_for_the_command_the_api_and_the_renderer(size, ok):
    from swarm_mj.api import _check_output_spec
    from swarm_mj.cli_args import video_size
    from swarm_mj.errors import InputError
    from swarm_mj.video.render import VideoSpec

    assert limits.video_size_ok(*size) is ok
    outcomes = []
    for check in (lambda: video_size(f"{size[0]}x{size[1]}"), lambda: _check_output_spec(30, size, "overview"),
                  lambda: VideoSpec(width=size[0], height=size[1])):
        try:
            check()
            outcomes.append(True)
        except (argparse.ArgumentTypeError, InputError):
            outcomes.append(False)
    assert outcomes == [ok] * 3, outcomes


def test_every_command_is_registered_once_and_parses():
    from swarm_mj.cli import COMMANDS, build_parser

    listed = [n for c in COMMANDS for n in c.names]
    assert len(listed) == len(set(listed)) and listed[:4] == ["run", "list", "warm", "export"]
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert list(sub.choices) == listed
