"""The Python API: fly a scenario with a built-in or your own planner and controller.

    import swarm_mj
    run = swarm_mj.fly("dense_gap", planner="improved", controller="cascade", seed=0)
    run.status, run.metrics, run.log           # "reached", the metrics.json dict, the RunLog (100 Hz)
    run.write("runs/dense", video=True)        # log.npz, metrics.json, PNG plots, video.mp4

`planner` is "improved", "traditional" (the built-in APF planners), an installed plug-in's name,
"package.module:Name" (`swarm_mj.plugins`) or any object with ``reset(pos)`` and
``step(t, pos, vel) -> Setpoints`` (`swarm_mj.controllers.protocols.Planner`). `controller` is "cascade",
"se3", a plug-in's name or "package.module:Name", or any `swarm_mj.controllers.protocols.Controller`.
docs/api.md documents both protocols. Bad input raises `swarm_mj.InputError` naming the file (or dict), key and problem.
"""

from __future__ import annotations

import inspect
import numbers
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from swarm_mj.video import gl
from swarm_mj.errors import InputError
from swarm_mj.limits import (VIDEO_FPS_MAX, VIDEO_FPS_MIN, VIDEO_MAX_HEIGHT_PX, VIDEO_MAX_WIDTH_PX, VIDEO_MIN_PX,
                             video_size_ok)
from swarm_mj.names import Camera, Engine, run_ok, values

if "mujoco" not in sys.modules:  # MuJoCo binds its GL backend at import: choose it first (EGL by default)
    try:
        gl.select_backend(None)
    except InputError:
        pass  # a MUJOCO_GL value MuJoCo rejects: its own import error will say so

from swarm_mj.controllers.protocols import Controller, Planner  # noqa: E402
from swarm_mj.run import runner  # noqa: E402
from swarm_mj.loop.log import ContactEvent, RunLog  # noqa: E402
from swarm_mj.run.outputs import OutputSpec, write_run  # noqa: E402
from swarm_mj.scenario import Scenario  # noqa: E402
from swarm_mj.loop.sim import RunResult  # noqa: E402


@dataclass
class Run:
    """One finished flight: its metrics (the metrics.json dict), its log, and everything to write it."""

    prepared: runner.Prepared
    result: RunResult
    metrics: dict
    out_dir: Path | None = None  # where `write` last wrote the run folder
    spec: OutputSpec | None = None  # and with what (the video's fps and size)

    @property
    def status(self) -> str:
        """"reached" | "timeout" | "collision" | "diverged"."""
        return self.result.status

    @property
    def ok(self) -> bool:
        """The goal was reached with no contact (the command line's exit status 0)."""
        return run_ok(self.status, len(self.result.contacts))

    @property
    def log(self) -> RunLog:
        return self.result.log

    @property
    def contacts(self) -> list[ContactEvent]:
        return self.result.contacts

    @property
    def scenario(self) -> Scenario:
        return self.prepared.scenario

    def write(self, out_dir: str | Path, *, video: bool = True, plots: bool = True, fps: int = 30,
              size: tuple[int, int] = (640, 480), camera: str = "overview", overwrite: bool = False) -> Path:
        """Write the run folder as `swarm-mj run` does (log.npz, metrics.json, plots, video.mp4,
        scenario.toml, provenance.json); returns it. A folder holding a run of another configuration
        is refused (InputError) unless `overwrite`."""
        from swarm_mj.run.choices import check_replace
        from swarm_mj.run.rundir import check_output_dir

        _check_output_spec(fps, size, camera)
        _check_flags(video=video, plots=plots, overwrite=overwrite)
        if isinstance(out_dir, bytes) or not isinstance(out_dir, (str, os.PathLike)) or not str(out_dir).strip():
            raise InputError(f"out_dir must be a folder's path (str or Path), got {out_dir!r}", key="out_dir")
        check_output_dir(Path(out_dir), "out_dir")
        check_replace(Path(out_dir), self.prepared, overwrite, option="out_dir", force="overwrite=True")
        if video:  # InputError saying how to fix, before anything is written
            from swarm_mj.video.annotate import check_video_size
            from swarm_mj.video.encode import check_encoder

            check_video_size(size)
            check_encoder()
            gl.check_rendering()
        self.spec = OutputSpec(plots=plots, video=video, fps=fps, size=size, camera=camera)
        self.out_dir = write_run(self.prepared, self.result, self.metrics, Path(out_dir), self.spec)
        return self.out_dir

    def _written(self) -> Path:
        """The run folder, with its video: written now (into a temporary folder) if `write` was not called."""
        if self.out_dir is None or not (self.out_dir / "video.mp4").is_file():
            import tempfile

            self.write(Path(tempfile.mkdtemp(prefix="swarm-mj-run-")), video=True, plots=True)
        return self.out_dir

    def show(self, *, return_html: bool = False) -> str | None:
        """Display the run's video inline (Jupyter, through mediapy); writes the run folder first if needed."""
        from swarm_mj.notebook import show_video
        from swarm_mj.run.outputs import label_of

        return show_video(self._written(), title=f"{label_of(self.prepared)} | seed {self.prepared.seed}",
                          return_html=return_html)

    def show_frames(self, times_s, *, return_html: bool = False, **kwargs) -> str | None:
        """Display the video's frames at `times_s` [s] inline (mediapy.show_images; kwargs such as height go to it)."""
        from swarm_mj.notebook import show_frames

        times = _check_times(times_s, self.result.log.t[self.result.log.count - 1] if self.result.log.count else 0.0)
        out = self._written()
        return show_frames(out, times, self.spec.fps, return_html=return_html, **kwargs)

    def show_plots(self, names=None, *, return_html: bool = False, **kwargs) -> str | None:
        """Display the run's PNG plots inline (all five, or `names` such as ["clearance.png"])."""
        from swarm_mj.notebook import show_plots

        return show_plots(self._written(), names, return_html=return_html, **kwargs)


CAMERAS = values(Camera)


def _check_output_spec(fps, size, camera) -> None:
    """Run.write's arguments, with the command line's ranges (InputError naming the argument)."""
    if isinstance(fps, bool) or not isinstance(fps, int) or not VIDEO_FPS_MIN <= fps <= VIDEO_FPS_MAX:
        raise InputError(f"fps must be a whole number {VIDEO_FPS_MIN}..{VIDEO_FPS_MAX}, got {fps!r}", key="fps")
    if not (isinstance(size, (tuple, list)) and len(size) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in size) and video_size_ok(*size)):
        raise InputError(f"size must be (width, height) in pixels, {VIDEO_MIN_PX}..{VIDEO_MAX_WIDTH_PX} x "
                         f"{VIDEO_MIN_PX}..{VIDEO_MAX_HEIGHT_PX}, got {size!r}", key="size")
    if camera not in CAMERAS:
        raise InputError(f"camera must be one of {', '.join(CAMERAS)}, got {camera!r}", key="camera")


def _check_flags(**flags) -> None:
    for name, v in flags.items():
        if not isinstance(v, bool):
            raise InputError(f"{name} must be True or False, got {v!r}", key=name)


def _check_times(times_s, end_s: float) -> list[float]:
    """show_frames' times: numbers within the flight, 0..end_s (InputError naming times_s)."""
    if isinstance(times_s, numbers.Real) and not isinstance(times_s, bool):
        times_s = [times_s]
    try:
        times = list(times_s) if not isinstance(times_s, (str, bytes)) else None
    except TypeError:
        times = None
    if not times or not all(isinstance(t, numbers.Real) and not isinstance(t, bool) and 0.0 <= t <= end_s + 1e-9
                            for t in times):
        raise InputError(f"times_s must be simulated times in seconds within the flight (0..{end_s:g} s), "
                         f"got {times_s!r}"[:200], key="times_s")
    return [float(t) for t in times]


def _checked_progress(progress: Callable[[float], None] | None) -> Callable[[float], None] | None:
    """The progress callback, held to its protocol: one argument (the simulated time); an exception it
    raises becomes an InputError naming it (as a planner's does, swarm_mj/loop/checked.py)."""
    if progress is None:
        return None
    if not callable(progress):
        raise InputError(f"progress must be a function of the simulated time, got {progress!r}", key="progress")
    try:
        inspect.signature(progress).bind(0.0)
    except TypeError:
        raise InputError(f"progress must take one argument (the simulated time, s), got {progress!r}",
                         key="progress") from None
    except ValueError:  # a builtin without a signature: called as it is
        pass

    def call(t: float) -> None:
        try:
            progress(t)
        except Exception as e:  # noqa: BLE001 - the user's code: any exception is its failure
            raise InputError(f"progress(t={t:.3f} s) raised {type(e).__name__}: {e}", key="progress") from e

    return call


def fly(scenario: str | Path | Scenario, planner: str | Planner | None = None,
        controller: str | Controller | None = None, *, seed: int | None = None, duration_s: float | None = None,
        variant: str | None = None, stop_on_contact: bool = True,
        progress: Callable[[float], None] | None = None, engine: str = Engine.COMPILED, dynamics: str = "rigid",
        safety: str = "none", disturbance: str | None = None) -> Run:
    """Fly one scenario (a shipped name, a .toml path or a `Scenario`) and return the `Run`.

    planner: None (the scenario's [planner] kind), "improved", "traditional", a plug-in's name
    ("package.module:Name" or an installed entry point's), or a Planner object.
    controller: None (the scenario's [controller] kind, default "cascade"), "cascade", "se3", a plug-in's
    name, or a Controller object.
    seed: the scenario's seed when None. duration_s: the scenario's duration_s when None.
    variant: passed to the runner where it supports variants.
    stop_on_contact: False flies on after a contact (the status is then "collision" with all contacts).
    progress: called with the simulated time about once per simulated second.
    engine: "compiled" (default: numba inner loop and planner kernels) or "numpy" (the NumPy reference
    of both; same flight to rounding).
    dynamics: "rigid" (default: the MuJoCo X2) or "point" (the paper's first-order point masses at the
    planner's step; "point-accel" and "point-lag" are the bridge's second-order points, `swarm_mj.loop.point`).
    safety: "none" or "cbf" (the CBF safety filter around the planner, a user's included).
    disturbance: None, "none", "light", "moderate" or "severe" (docs/baselines.md).
    """
    kwargs: dict = {}
    if not isinstance(scenario, (str, Path, Scenario)):
        raise InputError(f"scenario must be a shipped scenario's name, a .toml path or a Scenario "
                         f"(swarm_mj.Scenario.from_dict builds one from a dict), got {type(scenario).__name__}",
                         key="scenario")
    progress = _checked_progress(progress)
    if not isinstance(stop_on_contact, bool):
        raise InputError(f"stop_on_contact must be True or False, got {stop_on_contact!r}", key="stop_on_contact")
    if variant is not None:
        if "variant" not in inspect.signature(runner.prepare).parameters:
            raise InputError(f"variant={variant!r}: this version has no planner variants")
        kwargs["variant"] = variant
    own_planner = planner is not None and not isinstance(planner, str)
    if safety != "none":
        kwargs["safety"] = safety
    if disturbance is not None:
        kwargs["disturbance"] = disturbance
    prep = runner.prepare(scenario, planner=None if own_planner else planner, seed=seed, duration_s=duration_s,
                          controller=controller, engine=engine, dynamics=dynamics, **kwargs)
    if own_planner:
        prep.use_planner(planner)
    result = runner.fly(prep, progress, stop_on_contact=stop_on_contact)
    return Run(prep, result, runner.metrics_of(prep, result))
