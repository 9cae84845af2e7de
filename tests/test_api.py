"""The Python API: import hygiene, the README's example, user-defined planners and controllers, errors."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import swarm_mj
from swarm_mj.controllers.protocols import ROTOR_THRUSTS, THRUST_TORQUES, Setpoints
from swarm_mj.testing import assert_flies

ROOT = Path(__file__).resolve().parents[1]
PNGS = ("trajectory.png", "speed.png", "distances.png", "formation_error.png")


def _bare_env() -> dict:
    """The environment of a user with no GL configured and no display."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_import_prints_nothing_and_loads_no_mujoco_or_gl():
    code = ("import sys, swarm_mj\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('mujoco', 'dm_control', 'OpenGL', 'glfw')]\n"
            "assert not bad, bad\n"
            "assert callable(swarm_mj.fly) and swarm_mj.Setpoints and swarm_mj.Scenario.from_dict\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_bare_env(), timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "" and r.stderr == ""


@pytest.mark.slow
def test_readme_python_example_runs_verbatim(tmp_path):
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Python API"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_bare_env(),
                       cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith("reached "), r.stdout
    out = tmp_path / "runs" / "gate"
    assert json.loads((out / "metrics.json").read_text())["contacts"] == 0
    assert all((out / f).stat().st_size > 1000 for f in PNGS + ("video.mp4",))


class LinePlanner:
    """A user's planner: every UAV translates by `d` at a steady 2 m/s after a 1 m/s^2 ramp (no braking)."""

    name = "user_line"

    def __init__(self, d):
        self.d = np.asarray(d, float)
        self.u = self.d / np.linalg.norm(self.d)

    def reset(self, pos):
        self.p0 = pos.copy()
        self.sp = Setpoints.zeros(len(pos), overlays=False)

    def step(self, t, pos, vel):
        v = min(t, 2.0)
        s = 0.5 * t * t if t < 2.0 else 2.0 + 2.0 * (t - 2.0)
        self.sp.pos_sp[:] = self.p0 + s * self.u
        self.sp.vel_sp[:] = v * self.u
        self.sp.acc_sp[:] = (1.0 if t < 2.0 else 0.0) * self.u
        return self.sp


class UserPD:
    """A user's controller at 100 Hz: PD on position -> tilt, PD on the attitude error; thrust + torques,
    or (output=ROTOR_THRUSTS) its own allocation to the four rotors with the airframe's matrix."""

    rate_hz = 100

    def __init__(self, output=THRUST_TORQUES):
        self.output = output
        self.name = f"user_pd_{output}"
        self.calls = 0

    def reset(self, vehicle, state):
        self.v = vehicle
        self.J = np.array(vehicle.inertia)

    def compute(self, t, state, sp):
        self.calls += 1
        acc = 3.0 * (sp.pos_sp - state.pos) + 3.0 * (sp.vel_sp - state.vel) + sp.acc_sp + (0.0, 0.0, 9.81)
        b3 = acc / np.linalg.norm(acc, axis=1, keepdims=True)
        q = state.quat
        w, x, y, z = q.T
        body_z = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
        err_world = np.cross(body_z, b3)  # small-angle tilt error, world frame
        r = np.stack([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]).transpose(2, 0, 1)
        err = np.einsum("nji,nj->ni", r, err_world)  # to the body frame
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        err[:, 2] = np.angle(np.exp(1j * (sp.yaw_sp - yaw)))
        torque = self.J * (np.array([60.0, 60.0, 6.0]) * err - np.array([12.0, 12.0, 4.0]) * state.omega)
        u = np.column_stack([self.v.mass * np.einsum("ij,ij->i", acc, body_z), torque])
        return u if self.output == THRUST_TORQUES else u @ self.v.allocation_inv.T


def _frames(path: Path) -> int:
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    next(reader)
    return sum(1 for _ in reader)


@pytest.mark.parametrize("output", [THRUST_TORQUES, ROTOR_THRUSTS])
def test_user_planner_and_controller_fly_and_get_metrics_plots_video(tmp_path, output):
    builtin = swarm_mj.fly("open_field", seed=0, duration_s=1.0)
    ctl = UserPD(output)
    run = swarm_mj.fly("open_field", planner=LinePlanner([1.0, 0.0, 0.0]), controller=ctl, seed=0, duration_s=2.0)
    m = run.metrics
    assert list(m) == list(builtin.metrics)  # the same metrics.json keys, in the same order
    assert (m["planner"], m["controller"], m["status"], m["contacts"]) == ("user_line", ctl.name, "timeout", 0)
    assert 195 <= ctl.calls <= 205  # called at its declared 100 Hz for 2 s
    # it flew the planner's line: the leader moved about 2 m along x and stayed near the setpoint
    assert 1.4 < run.log.pos[-1, 0, 0] - run.log.pos[0, 0, 0] < 2.6
    assert m["tracking_error_max_m"] < 0.4 and m["max_speed_mps"] > 1.5
    out = run.write(tmp_path / "run", video=True, fps=10, size=(96, 72))
    assert all((out / f).stat().st_size > 1000 for f in PNGS)
    assert json.loads((out / "metrics.json").read_text())["controller"] == ctl.name
    assert abs(_frames(out / "video.mp4") - 20 - 15) <= 1  # 2 s at 10 fps, then 1.5 s holding the outcome


def test_builtin_controllers_by_name_and_bad_controllers_refused():
    m = swarm_mj.fly("open_field", controller="se3", seed=0, duration_s=0.5, variant="paper").metrics
    assert (m["controller"], m["variant"]) == ("se3", "paper")
    with pytest.raises(swarm_mj.InputError, match="--controller 'pid': no built-in or installed name"):
        swarm_mj.fly("open_field", controller="pid", duration_s=0.5)

    class NoCompute:
        rate_hz, output = 500, THRUST_TORQUES

        def reset(self, vehicle, state):
            pass

    with pytest.raises(swarm_mj.InputError, match="NoCompute lacks compute"):
        swarm_mj.fly("open_field", controller=NoCompute(), duration_s=0.5)
    bad_rate = UserPD()
    bad_rate.rate_hz = 300
    with pytest.raises(swarm_mj.InputError, match="rate_hz = 300 must divide the physics rate 500 Hz"):
        swarm_mj.fly("open_field", controller=bad_rate, duration_s=0.5)
    with pytest.raises(swarm_mj.InputError, match="needs reset"):
        swarm_mj.fly("open_field", planner=object(), duration_s=0.5)


def test_scenario_from_dict_is_checked_like_a_file():
    sc = swarm_mj.Scenario.from_dict({"name": "pair", "swarm": {"start": (0, 0, 2), "goal": np.array([10.0, 0, 2]),
                                                                 "formation": [[0, 0, 0], [-1, 1, 0]]}})
    assert sc.swarm.n_uav == 2 and sc.path is None and sc.duration_s == 60.0
    with pytest.raises(swarm_mj.InputError, match=r"^scenario dict: key 'swarm.goal': required key 'goal' is missing"):
        swarm_mj.Scenario.from_dict({"name": "x", "swarm": {"start": [0, 0, 2]}})
    with pytest.raises(swarm_mj.InputError, match=r"my map: key 'duration_s'"):
        swarm_mj.Scenario.from_dict({"name": "x", "duration_s": -1, "swarm": {"start": [0, 0, 2], "goal": [5, 0, 2]}},
                                    origin="my map")
    assert swarm_mj.load_scenario("dense_gap").name == "dense_gap"


def test_assert_flies_fails_with_the_contact_time_and_geoms():
    wall = swarm_mj.Scenario.from_dict({
        "name": "column_ahead", "duration_s": 20.0,
        "swarm": {"start": [0.0, 0.0, 2.0], "goal": [12.0, 0.0, 2.0], "formation": [[0, 0, 0]]},
        "obstacles": [{"shape": "cylinder", "center": [5.0, 0.0], "radius": 0.6, "height": 5.0}],
    })
    with pytest.raises(AssertionError, match=r"column_ahead \(user_line planner, cascade controller, seed 0\): "
                                             r"contact at t = \d+\.\d{3} s between uav1/\S+ and obstacle_00"):
        assert_flies(wall, planner=LinePlanner([12.0, 0.0, 0.0]))
    run = assert_flies(wall, planner="improved")  # the APF planner goes round it
    assert run.ok and run.metrics["min_obstacle_clearance_m"] > 0.5


def test_cli_controller_flag(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "run", "open_field", "--controller", "se3", "--no-video",
                        "--no-plots", "--quiet", "--duration", "1", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 1, r.stderr  # a 1 s flight times out
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["controller"] == "se3"
    r = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "run", "open_field", "--controller", "lqr"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2 and "--controller 'lqr': no built-in or installed name" in r.stderr and "Traceback" not in r.stderr
