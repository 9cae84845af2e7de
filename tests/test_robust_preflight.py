"""Everything that can be checked before the flight is checked before it, and the API speaks the
command line's language.

Pre-flight: the video size (even sides, room for the status line and the legend), the encoder, an
--out symlink to another file system (staged beside its target, so the final renames never cross
devices), the display of `view` / `replay` only after their input, MUJOCO_LOG.TXT never left in the
working folder. The flight is replaced by an assertion where a late check would otherwise pass.

API: every misuse through `swarm_mj.fly()` and the protocols is an InputError (PlannerError /
ControllerError naming the object and the call), never an AttributeError from inside the loop.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import swarm_mj
from swarm_mj.controllers.protocols import Setpoints
from swarm_mj import cli
from swarm_mj.run import runner
from swarm_mj.errors import ControllerError, InputError, PlannerError
from swarm_mj.campaign.summary import index_interval, mean_interval, summarise

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def no_flight(monkeypatch):
    def fly(*a, **k):
        raise AssertionError("flew before the pre-flight checks")

    monkeypatch.setattr(runner, "fly", fly)


def _one_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarm-mj: error: "), lines
    return lines[0]


@pytest.mark.parametrize("size,what", [("17x17", "even width and height"), ("640x48", "status line and the legend"),
                                       ("641x480", "even width"), ("16x16", "at least")])
def test_a_video_size_the_encoder_or_the_strips_cannot_take_is_refused_before_flying(tmp_path, capsys, no_flight,
                                                                                      size, what):
    out = tmp_path / "run"
    assert cli.main(["run", "open_field", "--quiet", "--size", size, "--out", str(out)]) == 2
    assert what in _one_line(capsys) and not out.exists()


def test_a_missing_encoder_is_refused_before_flying(tmp_path, capsys, no_flight, monkeypatch):
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(tmp_path / "no-ffmpeg"))
    out = tmp_path / "run"
    assert cli.main(["run", "open_field", "--quiet", "--out", str(out)]) == 2
    line = _one_line(capsys)
    assert "MP4 encoder cannot run" in line and "--no-video" in line and not out.exists()


def test_an_out_symlink_to_another_file_system_is_written_through(tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(other)],
                                           capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        (other / "target").mkdir()
        link = tmp_path / "link"
        link.symlink_to(other / "target")
        assert os.stat(tmp_path).st_dev != os.stat(other).st_dev
        code = cli.main(["run", "open_field", "--no-video", "--no-plots", "--quiet", "--duration", "0.5",
                         "--out", str(link)])
        assert code == 1, capsys.readouterr().err  # a clean timeout: written, not 'cannot write' after flying
        assert json.loads((other / "target" / "metrics.json").read_text())["status"] == "timeout"
        assert link.is_symlink() and not [p for p in tmp_path.iterdir() if ".partial-" in p.name]
    finally:
        subprocess.run(["umount", "-l", str(other)], capture_output=True)


def test_replay_checks_its_input_before_the_display(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":77")  # a display that is not there
    assert cli.main(["replay", str(tmp_path / "nonexistent")]) == 2
    line = _one_line(capsys)
    assert "log.npz is missing" in line and "display" not in line, line


@pytest.mark.slow  # a subprocess that prepares a flight, then probes the display
def test_view_without_a_working_display_is_one_line_and_leaves_no_mujoco_log(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), DISPLAY=":77")  # set, but no X server answers
    r = subprocess.run([sys.executable, "-m", "swarm_mj.cli", "view", "open_field"], capture_output=True, text=True,
                       cwd=tmp_path, env=env, timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "needs a display" in lines[0] and ":77" in lines[0] and "Failed to open display" in lines[0], lines
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content,what", [(b"PK\x03\x04garbage", "cannot be read as a run log"),
                                          (None, "cannot be read as a run's metrics")])
def test_replay_of_a_damaged_run_folder_is_one_line(tmp_path, capsys, content, what):
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.npz").write_bytes(content or b"")
    (run / "metrics.json").write_text('{"scenario": "open_field", "seed": 0}' if content else "{not json")
    if content is None:
        np.savez(run / "log.npz", t=np.zeros(2))
    assert cli.main(["replay", str(run)]) == 2
    assert what in _one_line(capsys)


@pytest.mark.parametrize("t", [np.zeros(0), np.array([0.0, np.nan]), np.array([0.1, 0.0])])
def test_replay_of_a_log_without_usable_times_is_one_line(tmp_path, capsys, t):
    # a log of no samples passed the checks, opened the window and ended in IndexError (log.t[0])
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").write_text('{"scenario": "open_field", "seed": 0}')
    n = len(t)
    np.savez(run / "log.npz", t=t, dt=0.01, pos=np.zeros((n, 5, 3)), qpos=np.zeros((n, 35)))
    from swarm_mj import viewer

    with pytest.raises(InputError) as info:
        viewer.load_run(run)
    assert "log.npz cannot be read as a run log" in str(info.value) and "at least one" in str(info.value)
    assert cli.main(["replay", str(run)]) == 2
    assert "at least one, finite and in order" in _one_line(capsys)


# -- the API -----------------------------------------------------------------------------------------
class _Planner:
    def reset(self, pos):
        self.n = len(pos)

    def step(self, t, pos, vel):
        return Setpoints.zeros(self.n)


class _ReturnsNone(_Planner):
    def step(self, t, pos, vel):
        return None


class _WrongShape(_Planner):
    def step(self, t, pos, vel):
        return Setpoints.zeros(self.n + 1)


class _Raises(_Planner):
    def step(self, t, pos, vel):
        raise ZeroDivisionError("inside the user's planner")


class _Controller:
    rate_hz, output = 500, "thrust_torques"

    def reset(self, vehicle, state):
        pass

    def compute(self, t, state, sp):
        return None


@pytest.mark.parametrize("kwargs,error,words", [
    ({"planner": _ReturnsNone()}, PlannerError, ["_ReturnsNone", "step(t=0.000 s", "not Setpoints"]),
    ({"planner": _WrongShape()}, PlannerError, ["_WrongShape", "pos_sp", "expected shape (5, 3)"]),
    ({"planner": _Raises()}, PlannerError, ["_Raises", "raised ZeroDivisionError: inside the user's planner"]),
    ({"planner": object()}, PlannerError, ["has no method reset()"]),
    ({"controller": _Controller()}, ControllerError, ["_Controller", "compute(t=", "expected shape (5, 4)"]),
    ({"controller": 5}, ControllerError, ["lacks rate_hz"]),
    ({"planner": "improvd"}, InputError, ["--planner 'improvd'", "no built-in or installed name"]),
    ({"duration_s": "5"}, InputError, ["--duration must be a number"]),
    ({"engine": "gpu"}, InputError, ["engine must be"]),
    ({"progress": 3}, InputError, ["progress must be a function"]),
    ({"progress": lambda: None}, InputError, ["progress must take one argument"]),  # was TypeError in sim.py
    ({"progress": lambda t: 1 / 0, "duration_s": 1.5}, InputError,  # was the raw ZeroDivisionError
     ["progress(t=1.000 s) raised ZeroDivisionError"]),
])
def test_every_api_misuse_is_an_input_error_naming_the_argument(kwargs, error, words):
    kwargs.setdefault("duration_s", 0.3)
    with pytest.raises(error) as info:
        swarm_mj.fly("open_field", **kwargs)
    text = str(info.value)
    assert all(w in text for w in words), text
    assert info.value.file is None  # the argument is to blame, not the scenario file


def test_run_write_checks_its_arguments_before_writing(tmp_path):
    run = swarm_mj.fly("open_field", duration_s=0.3)
    for kwargs, words in (({"fps": 0}, "fps must be"), ({"size": (17, 17)}, "even width"),
                          ({"camera": "side"}, "camera must be"), ({"size": "640x480"}, "size must be")):
        with pytest.raises(InputError, match=words):
            run.write(tmp_path / "w", **kwargs)
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        run.write(tmp_path / "file", video=False)
    for out_dir in (None, 3, "", b"w"):  # None and 3 were TypeErrors from pathlib
        with pytest.raises(InputError, match="out_dir must be a folder's path"):
            run.write(out_dir, video=False)
    for flag in ("video", "plots", "overwrite"):  # video="no" was taken as True
        with pytest.raises(InputError, match=f"{flag} must be True or False"):
            run.write(tmp_path / "w", **{flag: "no"})
    for times in ("abc", [0.1, "x"], [-1.0], [99.0], None):  # "abc" was a ValueError from notebook.py
        with pytest.raises(InputError, match="times_s must be simulated times"):
            run.show_frames(times, return_html=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_intervals_of_quantities_that_cannot_be_negative_stop_at_zero():
    spread = [0.0, 0.0, 0.0, 0.0, 5.0]  # mean 1, sd 2.24: the t interval reaches -1.8
    assert mean_interval(spread)["ci_lo"] < -1.0 and mean_interval(spread, 0.0)["ci_lo"] == 0.0
    recs = [{"key": f"s|improved|engineered|{i}", "scenario": "s", "planner": "improved", "variant": "engineered",
             "seed": i, "status": "reached", "contacts": c, "time_below_uav_safe_s": c,
             "min_obstacle_clearance_m": -c} for i, c in enumerate(spread)]
    row = summarise(recs)[0]
    assert row["contacts_ci_lo"] == 0.0 and row["time_below_uav_safe_s_ci_lo"] == 0.0
    assert row["min_obstacle_clearance_m_ci_lo"] < -1.0  # a clearance can be negative: not cut
    # the helper robustness.md's table can share (it called mean_interval uncut: -16 s on the barrier)
    assert index_interval("cbf_time_on_barrier_s", spread)["ci_lo"] == 0.0
    assert index_interval("min_obstacle_clearance_m", spread)["ci_lo"] < -1.0
