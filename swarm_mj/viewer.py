"""The live viewer for desktop users: `swarm-mj view SCENARIO` and `swarm-mj replay RUN_DIR`.

`view` flies the closed loop (planner -> controller -> MuJoCo) in `mujoco.viewer`'s passive window,
paced to real time (`--speed` scales it), with the goal, formation slots, virtual targets, trails
and ground shadows drawn into the viewer's `user_scn` (the same markers as the videos). `replay`
plays a run folder's `log.npz` back at its recorded times (qpos interpolated as the video does).
Both need a display; without one they exit 2 with one line that points to `swarm-mj run` (video).

`replay_states` (the qpos shown at each time of a replay) has no GUI and is what the tests check.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from swarm_mj.errors import InputError
from swarm_mj.names import exit_status
from swarm_mj.loop.log import RunLog

NO_DISPLAY = "{what} needs a display (a desktop session: {why}); without one, {instead}"
TRAIL_S = 4.0  # s of trail kept in the live view
TRAIL_POINTS = 24


class ViewerClosed(Exception):
    """The user closed the window."""


def display_problem() -> str:
    """Why no viewer window can open here ('' if one can)."""
    if sys.platform == "darwin":
        if "mjpython" not in os.path.basename(sys.executable) and not os.environ.get("MJPYTHON_BIN"):
            return "on macOS run it under mjpython"
        return ""
    if sys.platform.startswith("win"):
        return ""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "DISPLAY is not set"
    return _probe_window()


#: Opens a hidden 32 x 32 GLFW window, as mujoco.viewer would, and closes it.
_WINDOW_PROBE = ("import sys, glfw\n"
                 "ok = glfw.init()\n"
                 "if ok:\n"
                 "    glfw.window_hint(glfw.VISIBLE, 0)\n"
                 "    w = glfw.create_window(32, 32, 'probe', None, None)\n"
                 "    ok = bool(w)\n"
                 "    glfw.terminate()\n"
                 "sys.exit(0 if ok else 1)\n")


def _probe_window() -> str:
    """'' if a GLFW window opens here, else why not. In a subprocess run in a scratch folder: GLFW's
    warnings and MuJoCo's MUJOCO_LOG.TXT stay there, and nothing is bound in this process."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory(prefix="swarm-mj-display-") as scratch:
        try:
            r = subprocess.run([sys.executable, "-c", _WINDOW_PROBE], cwd=scratch, capture_output=True, text=True,
                               timeout=60)
        except (OSError, subprocess.SubprocessError) as e:
            return f"the window probe failed ({type(e).__name__})"
    if r.returncode == 0:
        return ""
    glfw = [ln.split("GLFWError: ", 1)[1].strip() for ln in r.stderr.splitlines() if "GLFWError: " in ln]
    where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    return f"no window opens on display {where!r}" + (f": GLFW says {glfw[0][:160]}" if glfw else "")


def require_display(what: str, instead: str) -> None:
    why = display_problem()
    if why:
        raise InputError(NO_DISPLAY.format(what=what, why=why, instead=instead))


def _launch(model, data):
    """mujoco.viewer's passive window, or one InputError if GLFW cannot open one."""
    try:
        import mujoco.viewer

        return mujoco.viewer.launch_passive(model, data, show_left_ui=False, show_right_ui=False)
    except Exception as exc:  # no GLFW library, no usable display, ...
        raise InputError(f"the viewer window cannot open ({type(exc).__name__}: {exc}); "
                         "`swarm-mj run` writes the flight as video.mp4 instead") from None


# ----------------------------------------------------------------------------------------------
# Replay: the states of a run folder, at their times


def load_run(run_dir: Path) -> tuple[RunLog, dict]:
    """A run folder's log.npz as a RunLog and its metrics.json. Raises InputError naming the file."""
    run_dir = Path(run_dir)
    log_path, metrics_path = run_dir / "log.npz", run_dir / "metrics.json"
    for p in (log_path, metrics_path):
        if not p.is_file():
            raise InputError(f"{p} is missing: RUN_DIR must be a folder written by `swarm-mj run`")
    try:
        metrics = json.loads(metrics_path.read_text())
    except (OSError, ValueError) as e:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise InputError(f"{metrics_path} cannot be read as a run's metrics ({type(e).__name__}: {e})") from None
    if not (isinstance(metrics, dict) and isinstance(metrics.get("scenario"), str)
            and isinstance(metrics.get("seed", 0), int) and isinstance(metrics.get("planner", ""), str)):
        raise InputError(f"{metrics_path} is not a run's metrics (expected a JSON object with its 'scenario', "
                         "'planner' and 'seed', as `swarm-mj run` writes)")
    try:
        with np.load(log_path) as z:
            t = z["t"]
            log = RunLog(n_uav=int(z["pos"].shape[1]), nq=int(z["qpos"].shape[1]), dt=float(z["dt"]),
                         capacity=len(t))
            for name in z.files:
                if name != "dt" and isinstance(getattr(log, name, None), np.ndarray):
                    getattr(log, name)[:] = z[name]
    except Exception as e:  # noqa: BLE001 - a damaged zip, a missing array, a wrong shape: all one answer
        raise InputError(f"{log_path} cannot be read as a run log ({type(e).__name__}: {e})") from None
    if t.ndim != 1 or len(t) == 0 or not np.isfinite(t).all() or (np.diff(t) < 0).any():
        raise InputError(f"{log_path} cannot be read as a run log (its times 't' are {t.shape[0] if t.ndim else 0} "
                         "samples, expected at least one, finite and in order)")
    log.count = len(t)
    return log, metrics


def replay_model(run_dir: Path, scenario: str | None = None):
    """(model, log, goal) of a run folder: the world rebuilt from the scenario and seed in its
    metrics.json (or `scenario`, a file, when the run flew one that is not shipped)."""
    from swarm_mj.run import runner

    log, m = load_run(run_dir)
    prep = runner.prepare(scenario or m["scenario"], planner=m.get("planner"), seed=m.get("seed"))
    if prep.model.nq != log.nq:
        raise InputError(f"{run_dir}: the log holds qpos of size {log.nq} but scenario {m['scenario']!r} "
                         f"(seed {m.get('seed')}) builds nq = {prep.model.nq}; pass --scenario FILE (the run's scenario)")
    return prep.model, log, np.asarray(prep.scenario.swarm.goal, float)


def replay_states(model, log: RunLog, rate_hz: float = 60.0, speed: float = 1.0) -> Iterator[tuple[float, np.ndarray]]:
    """(t, qpos) at the replay's display ticks: t = t0 + k * speed / rate_hz up to the log's end
    (which is always shown last); qpos interpolated between the two nearest samples as the video does."""
    from swarm_mj.video.samples import interp_qpos, quat_slices

    n = log.count
    if n == 0:
        return
    t = log.t[:n]
    quats = quat_slices(model)
    qpos = np.empty(model.nq)
    step = speed / rate_hz
    times = t[0] + step * np.arange(int(np.floor((t[-1] - t[0]) / step + 1e-9)) + 1)
    if times[-1] < t[-1] - 1e-9:
        times = np.append(times, t[-1])
    for tk in times:
        lo = int(np.clip(np.searchsorted(t, tk, side="right") - 1, 0, max(0, n - 2)))
        w = 0.0 if n == 1 else float(np.clip((tk - t[lo]) / max(t[lo + 1] - t[lo], 1e-12), 0.0, 1.0))
        interp_qpos(log.qpos[:n], lo, w, quats, qpos)
        yield float(tk), qpos


def _overlay(goal):
    from swarm_mj.video.overlays import OverlayData

    return OverlayData(goal=np.asarray(goal, float), trail_seconds=TRAIL_S, trail_segments=TRAIL_POINTS)


def _draw(handle, overlay, draw) -> None:
    scn = handle.user_scn
    if scn is None:
        return
    with handle.lock():
        scn.ngeom = 0
        draw(scn, overlay)


def replay(run_dir: Path, scenario: str | None = None, speed: float = 1.0, loop: bool = False) -> int:
    """Play RUN_DIR's log back in the viewer window; returns the exit status."""
    import mujoco

    from swarm_mj.video.overlays import add_overlays

    model, log, goal = replay_model(run_dir, scenario)  # the input first, then the display
    require_display("swarm-mj replay", f"watch {Path(run_dir) / 'video.mp4'} (`swarm-mj run` writes it)")
    data = mujoco.MjData(model)
    overlay = _overlay(goal)
    handle = _launch(model, data)
    rate = 60.0
    try:
        while True:
            t_wall0, t_sim0 = time.perf_counter(), float(log.t[0])
            for t, q in replay_states(model, log, rate, speed):
                if not handle.is_running():
                    return 0
                data.qpos[:] = q
                mujoco.mj_forward(model, data)
                k = int(np.clip(np.searchsorted(log.t[:log.count], t), 0, log.count - 1))
                _draw(handle, overlay, lambda scn, ov: add_overlays(scn, log, k, ov))
                handle.sync()
                _sleep_until(t_wall0 + (t - t_sim0) / speed)
            if not loop:
                while handle.is_running():  # hold the last state until the window is closed
                    time.sleep(0.05)
                return 0
    finally:
        handle.close()


def _sleep_until(t_wall: float) -> None:
    dt = t_wall - time.perf_counter()
    if dt > 0:
        time.sleep(dt)


# ----------------------------------------------------------------------------------------------
# Live: the closed loop in the window


class LiveSource:
    """Wraps the planner: at each planner tick, after planning, it draws the markers into the
    window, syncs it and waits until the wall clock catches up with the simulated time / speed."""

    def __init__(self, planner, handle, overlay, n_uav: int, speed: float, plan_dt: float) -> None:
        self.planner, self.handle, self.overlay, self.speed = planner, handle, overlay, speed
        keep = max(2, int(round(TRAIL_S / plan_dt / TRAIL_POINTS)))
        self.every = keep  # planner ticks between stored trail points
        self.trail = np.zeros((0, n_uav, 3))
        self.ticks = 0
        self.t0_wall = None

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray):
        from swarm_mj.video.overlays import add_markers

        if not self.handle.is_running():
            raise ViewerClosed
        sp = self.planner.step(t, pos, vel)
        if self.ticks % self.every == 0:
            self.trail = np.concatenate([self.trail[-(TRAIL_POINTS - 1):], pos[None].copy()])
        self.ticks += 1
        trail = np.concatenate([self.trail, pos[None]])
        _draw(self.handle, self.overlay, lambda scn, ov: add_markers(
            scn, ov, pos, getattr(sp, "slots", None), getattr(sp, "vt_active", None),
            getattr(sp, "virtual_target", None), trail))
        self.handle.sync()
        if self.t0_wall is None:
            self.t0_wall = time.perf_counter() - t / self.speed
        _sleep_until(self.t0_wall + t / self.speed)
        return sp

    def __getattr__(self, name: str):  # vt_events, reset, ... of the wrapped planner
        return getattr(self.planner, name)


def view(scenario: str, planner: str | None = None, seed: int | None = None, duration_s: float | None = None,
         speed: float = 1.0) -> int:
    """Fly SCENARIO live in the viewer window; returns the exit status (0 reached or window closed, 1 failed)."""
    from dataclasses import replace

    from swarm_mj.run import runner

    prep = runner.prepare(scenario, planner=planner, seed=seed, duration_s=duration_s)  # the input first
    require_display("swarm-mj view", f"`swarm-mj run {scenario}` writes the same flight as video.mp4")
    handle = _launch(prep.model, prep.sim.data)
    live = LiveSource(prep.planner, handle, _overlay(prep.scenario.swarm.goal), prep.scenario.swarm.n_uav, speed,
                      prep.sim.rates.planner_dt)
    try:
        try:
            result = runner.fly(replace(prep, planner=live))
        except ViewerClosed:
            print("swarm-mj view: window closed")
            return 0
        print(f"swarm-mj view: {result.status} at t = {result.sim_time_s:.2f} s ({result.reason})")
        while handle.is_running():  # keep the final state on screen until the window is closed
            time.sleep(0.05)
        return exit_status(result.status, len(result.contacts))
    finally:
        handle.close()
