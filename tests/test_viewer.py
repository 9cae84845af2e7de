"""The live viewer without a window: no display -> exit 2 with one line pointing to `run`; the
replay's state sequence (the qpos shown at each time); the live loop with a stand-in window handle
(markers drawn into user_scn, one sync per planner tick, paced to real time x speed)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from swarm_mj import viewer  # noqa: E402


def _cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "swarm_mj.cli", *args], capture_output=True, text=True,
                          timeout=180, env=env)


def _headless() -> dict:
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    return env


@pytest.mark.parametrize("args, points_to", [(("view", "dense_gap"), "swarm-mj run dense_gap"),
                                             (("replay", "RUN_DIR"), "video.mp4")])
def test_without_a_display_exit_2_and_one_line_pointing_to_run(args, points_to, request) -> None:
    if sys.platform != "linux":
        pytest.skip("the display check is DISPLAY/WAYLAND_DISPLAY on Linux")
    if "RUN_DIR" in args:  # the input is checked first (a missing folder is its own one line): a real run folder
        args = tuple(str(request.getfixturevalue("run_dir")) if a == "RUN_DIR" else a for a in args)
    r = _cli(*args, env=_headless())
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "needs a display" in lines[0] and points_to in lines[0] and "`swarm-mj run" in lines[0]
    assert r.stdout == ""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "run"
    r = _cli("run", "open_field", "--duration", "1.5", "--no-video", "--no-plots", "--quiet", "--out", str(out))
    assert r.returncode == 1, r.stderr  # 1.5 s is too short to reach the goal
    return out


def test_replay_states_follow_the_log(run_dir: Path) -> None:
    model, log, goal = viewer.replay_model(run_dir)
    assert model.nq == log.nq and log.count == 151 and goal.shape == (3,)
    states = [(t, q.copy()) for t, q in viewer.replay_states(model, log, rate_hz=20.0, speed=1.0)]
    times = np.array([t for t, _ in states])
    np.testing.assert_allclose(times, np.append(np.arange(0.0, 1.5, 0.05), 1.5), atol=1e-9)  # 20 Hz, the end last
    for t, q in states[::3]:  # every 0.15 s falls on a log sample (100 Hz): the logged qpos exactly
        k = int(round(t * 100))
        np.testing.assert_allclose(q, log.qpos[k], atol=1e-9)
    # between samples: interpolated positions, unit quaternions
    mid = next(q for t, q in viewer.replay_states(model, log, rate_hz=200.0) if abs(t - 0.745) < 1e-9)
    np.testing.assert_allclose(mid[:3], 0.5 * (log.qpos[74, :3] + log.qpos[75, :3]), atol=1e-9)
    assert np.linalg.norm(mid[3:7]) == pytest.approx(1.0)
    fast = list(viewer.replay_states(model, log, rate_hz=20.0, speed=2.0))
    assert len(fast) == 16  # twice the speed: half the ticks


def test_replay_of_a_folder_that_is_not_a_run_is_one_input_error(tmp_path: Path) -> None:
    from swarm_mj.errors import InputError

    with pytest.raises(InputError, match="log.npz is missing"):
        viewer.replay_model(tmp_path)


class _Window:
    """Stands in for mujoco.viewer's handle: counts syncs, closes itself after `ticks` checks."""

    def __init__(self, model: mujoco.MjModel, ticks: int) -> None:
        self.user_scn = mujoco.MjvScene(model, 2000)
        self.syncs, self.checks, self.ticks, self.max_ngeom = 0, 0, ticks, 0

    def is_running(self) -> bool:
        self.checks += 1
        return self.checks <= self.ticks

    def sync(self) -> None:
        self.syncs += 1
        self.max_ngeom = max(self.max_ngeom, self.user_scn.ngeom)

    def lock(self):
        return contextlib.nullcontext()

    def close(self) -> None:
        pass


def test_live_view_flies_paced_with_markers(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    windows = []

    def launch(model, data):
        windows.append(_Window(model, ticks=60))
        return windows[-1]

    monkeypatch.setattr(viewer, "display_problem", lambda: "")
    monkeypatch.setattr(viewer, "_launch", launch)
    t0 = time.perf_counter()
    rc = viewer.view("open_field", duration_s=1.0, speed=4.0)
    wall = time.perf_counter() - t0
    w = windows[0]
    assert rc == 1  # 1 s: timeout, not reached
    assert "timeout" in capsys.readouterr().out
    assert 49 <= w.syncs <= 51  # one per planner tick (50 Hz) over 1 s
    assert w.max_ngeom >= 5 + 1 + 4  # shadows, the goal, formation slots at least
    assert wall >= 1.0 / 4.0  # paced: not faster than 4x real time

