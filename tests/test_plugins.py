"""Planners and controllers by name (swarm_mj/plugins.py): `package.module:Name` on run and sweep, in
fly() and in scenario files, installed entry points that `swarm-mj list` shows, and bad names refused
with one line and exit status 2, nothing written."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarm_mj import plugins

from swarm_mj.run import runner
from swarm_mj.errors import InputError
from swarm_mj.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PLANNER = "examples.custom_planner:straight_line"
CONTROLLER = "examples.custom_controller:SmallAnglePD"


def swarm_mj(*args: str, cwd: Path = ROOT, pythonpath: str = "") -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL="egl",
               PYTHONPATH=os.pathsep.join(p for p in (pythonpath, str(ROOT), os.environ.get("PYTHONPATH", "")) if p))
    return subprocess.run([sys.executable, "-m", "swarm_mj.cli", *args], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=300)


@pytest.fixture
def from_root(monkeypatch):
    monkeypatch.chdir(ROOT)  # `examples.` resolves from the current folder, as on the command line


def test_run_flies_a_plugin_planner_and_controller_by_name(tmp_path):
    out = tmp_path / "run"
    r = swarm_mj("run", "open_field", "--planner", PLANNER, "--controller", CONTROLLER, "--duration", "4",
                 "--no-video", "--no-plots", "--quiet", "--out", str(out))
    assert r.returncode in (0, 1), r.stderr  # 4 s do not reach the goal: exit 1, a finished run
    m = json.loads((out / "metrics.json").read_text())
    assert (m["planner"], m["controller"]) == ("straight_line", "small_angle_pd")
    assert m["contacts"] == 0 and m["status"] == "timeout"
    assert m["max_speed_mps"] > 2.0  # it flew the straight line's profile (4 m/s cruise, 1.5 m/s^2)


def test_sweep_varies_the_controller_and_takes_plugin_planners(tmp_path):
    out = tmp_path / "sweep"
    r = swarm_mj("sweep", "open_field", "--seeds", "0", "--planners", f"{PLANNER},improved",
                 "--controllers", "cascade,se3", "--duration", "2", "--jobs", "1", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    recs = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    got = {(rec["planner"], rec["controller"]) for rec in recs}
    assert got == {(p, c) for p in (PLANNER, "improved") for c in ("cascade", "se3")}
    assert all(rec["status"] == "timeout" and rec["contacts"] == 0 for rec in recs), recs
    csv_lines = (out / "summary.csv").read_text().splitlines()
    assert csv_lines[0].split(",")[:5] == ["scenario", "planner", "variant", "controller", "airframe"]
    assert len(csv_lines) == 5  # one row per planner x controller
    assert "engineered-improved (se3)" in (out / "summary.md").read_text()


def test_fly_and_scenario_files_take_the_same_strings(tmp_path, from_root):
    sc = tmp_path / "line.toml"
    sc.write_text('name = "line"\nduration_s = 2.0\n[swarm]\nstart = [0, 0, 2]\ngoal = [30, 0, 2]\n'
                  f'[planner]\nkind = "{PLANNER}"\nspeed = 2.5\n[controller]\nkind = "se3"\n')
    p = runner.prepare(str(sc))
    assert p.planner.speed == 2.5 and p.sim.controller_name == "se3"  # [planner] keys went to the factory
    from swarm_mj.run.resolved import tables_of

    assert tables_of(p)["planner"] == {"kind": PLANNER, "speed": 2.5}  # the run folder's scenario.toml re-flies it
    p = runner.prepare("open_field", planner=PLANNER, controller=CONTROLLER, duration_s=1.0)
    assert p.planner_name == "straight_line" and p.sim.controller_name == "small_angle_pd"


def _dist(tmp_path: Path) -> Path:
    """A tiny installed distribution: a module and a dist-info declaring both entry-point groups."""
    site = tmp_path / "site"
    (site / "myplug-0.1.dist-info").mkdir(parents=True)
    (site / "myplug-0.1.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: myplug\nVersion: 0.1\n")
    (site / "myplug-0.1.dist-info" / "entry_points.txt").write_text(
        "[swarm_mj.planners]\nhold = myplug_mod:Hold\n[swarm_mj.controllers]\nhover_pd = myplug_mod:make_pd\n")
    (site / "myplug_mod.py").write_text(
        "import numpy as np\nimport swarm_mj\n"
        "class Hold:\n    name = 'hold'\n"
        "    def reset(self, pos):\n        self.sp = swarm_mj.Setpoints.zeros(len(pos), overlays=False)\n"
        "        self.sp.pos_sp[:] = pos\n"
        "    def step(self, t, pos, vel):\n        return self.sp\n"
        "def make_pd():\n    from examples.custom_controller import SmallAnglePD\n    return SmallAnglePD()\n")
    return site


def test_installed_entry_points_are_listed_and_fly(tmp_path, monkeypatch, from_root):
    site = _dist(tmp_path)
    monkeypatch.syspath_prepend(str(site))
    assert plugins.installed(plugins.PLANNER_GROUP) == {"hold": "myplug_mod:Hold"}
    p = runner.prepare("open_field", planner="hold", controller="hover_pd", duration_s=1.0)
    m = runner.metrics_of(p, runner.fly(p))
    assert (m["planner"], m["controller"], m["contacts"]) == ("hold", "small_angle_pd", 0)
    assert m["max_speed_mps"] < 0.2  # held its start: the Hold planner flew, not the APF
    r = swarm_mj("list", pythonpath=str(site))
    lines = dict(line.split(":", 1) for line in r.stdout.splitlines() if line.startswith(("planners:", "controllers:")))
    assert "hold = myplug_mod:Hold" in lines["planners"] and "hover_pd = myplug_mod:make_pd" in lines["controllers"]


@pytest.mark.parametrize(("kwargs", "says"), [
    ({"planner": "nosuch_pkg.mod:Planner"}, "--planner 'nosuch_pkg.mod:Planner': no module named 'nosuch_pkg'"),
    ({"planner": "examples.custom_planner:Nope"}, "has no attribute 'Nope'"),
    ({"planner": CONTROLLER}, "SmallAnglePD is not a planner: it lacks step"),
    ({"planner": "unheard_of"}, "--planner 'unheard_of': no built-in or installed name"),
    ({"controller": "examples.custom_controller:G"}, "float is neither a controller"),
    ({"controller": "examples.custom_planner:StraightLinePlanner"}, "calling StraightLinePlanner failed"),
    ({"controller": "examples.custom_planner:straight_line"}, "--controller 'examples.custom_planner:straight_line'"),
])
def test_bad_names_are_one_clear_error(kwargs, says, from_root):
    with pytest.raises(InputError, match=None) as e:
        runner.prepare("open_field", duration_s=1.0, **kwargs)
    assert says in str(e.value) and "\n" not in str(e.value)


def test_bad_names_in_a_scenario_file_name_the_file_and_key(tmp_path):
    sc = tmp_path / "bad.toml"
    sc.write_text('name = "bad"\n[swarm]\nstart = [0, 0, 2]\ngoal = [30, 0, 2]\n[controller]\nkind = "cascad"\n')
    with pytest.raises(InputError, match=r"key 'controller.kind': unknown value 'cascad'; did you mean 'cascade'"):
        load_scenario(sc)
    sc.write_text('name = "bad"\n[swarm]\nstart = [0, 0, 2]\ngoal = [30, 0, 2]\n[planner]\nkind = "nosuch_pkg:P"\n')
    with pytest.raises(InputError, match=r"bad.toml: key 'planner.kind' 'nosuch_pkg:P': no module named"):
        runner.prepare(sc)


def test_bad_names_on_the_command_line_exit_2_and_write_nothing(tmp_path):
    out = tmp_path / "never"
    r = swarm_mj("run", "open_field", "--controller", "nosuch_pkg:Ctl", "--no-video", "--out", str(out))
    assert r.returncode == 2 and not out.exists()
    assert r.stderr.strip().splitlines() == ["swarm-mj: error: --controller 'nosuch_pkg:Ctl': no module named "
                                             "'nosuch_pkg' (is it installed, or importable from the current folder?)"]
    r = swarm_mj("sweep", "open_field", "--seeds", "0", "--planners", "improved,nosuch_pkg:P", "--out", str(out))
    assert r.returncode == 2 and not out.exists(), r.stderr
    assert r.stderr.startswith("swarm-mj: error: --planners 'nosuch_pkg:P': no module named") and r.stderr.count("\n") == 1
