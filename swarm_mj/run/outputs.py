"""A run folder: log.npz, the PNG plots, video.mp4, metrics.json, scenario.toml and provenance.json, all-or-nothing.

Shared by the command line (`swarm-mj run`) and the Python API (`Run.write`). Everything is written
into a staging folder first and moved into place at the end (`runner.staged_output`), so a failure
half-way (a full disk, a renderer crash) leaves neither half a run nor stale files.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from swarm_mj.run import runner
from swarm_mj.run.choices import identity, label, run_choices
from swarm_mj.plot.plot_workers import PlotWorkers
from swarm_mj.run.provenance import provenance
from swarm_mj.run.resolved import scenario_text
from swarm_mj.loop.sim import RunResult


@dataclass(frozen=True)
class OutputSpec:
    plots: bool = True
    video: bool = True
    fps: int = 30
    size: tuple[int, int] = (640, 480)  # pixels, width x height
    camera: str = "overview"  # "overview" | "chase" | "top"
    progress: bool = False  # a progress bar while rendering


def write_run(prep: runner.Prepared, result: RunResult, metrics: dict, out: Path,
              spec: OutputSpec = OutputSpec(), workers: PlotWorkers | None = None,
              command: list[str] | None = None) -> Path:
    """Write the run folder `out` (replacing an earlier run's artefacts there); returns `out`.

    `workers`: started before the flight, they draw the plots in their own processes while this one
    writes the log, the video and the metrics (the caller closes them). `command`: the command line
    provenance.json records (default: this process's)."""
    out = Path(out)
    with runner.staged_output(out) as stage:
        if spec.plots and workers is not None:
            workers.submit(stage, plot_kwargs(prep, result))
        runner.save_log(stage / "log.npz", result.log)
        if spec.plots and workers is None:
            write_run_plots(prep, result, stage)
        if spec.video:
            write_run_video(prep, result, stage, spec)
        write_recipe(prep, stage, command, result)
        runner.write_json_atomic(stage / "metrics.json", metrics)
        if spec.plots and workers is not None:
            workers.finish()
    return out


def flew_on_after_contact(result: RunResult | None) -> bool:
    """The flight went on after its first contact (`--keep-going`, `stop_on_contact=False`): a flight
    that stops at a contact ends at the contact's own step."""
    return bool(result is not None and result.contacts and result.sim_time_s > result.contacts[0].t)


def refly_command(prep: runner.Prepared, scenario_file: str = "scenario.toml",
                  result: RunResult | None = None) -> list[str] | None:
    """The command that flies the run again from its folder's scenario.toml, or None when no command
    line can (`not_reflown` says why).

    The topology and the airframe are the file's own ([swarm] parents, [airframe] model: a shipped
    name or the parameter file's path), so they are not repeated; a baseline planner (ORCA, no
    [planner] kind), a plug-in controller (by the reference it was given), the safety filter and
    flying on after a contact are no scenario key, so they are named."""
    if not_reflown(prep):
        return None
    cmd = ["swarm-mj", "run", scenario_file, "--seed", str(prep.seed)]
    if prep.plugin_name is None and _flown_planner(prep) != prep.planner_config.kind:
        cmd += ["--planner", _flown_planner(prep)]
    for name, value, default in run_choices(prep):
        if value != default and name not in ("topology", "airframe"):
            cmd += [f"--{name}", _controller_ref(prep) if name == "controller" else value]
    if prep.safety != "none":
        cmd += ["--safety", prep.safety]
    if flew_on_after_contact(result):
        cmd.append("--keep-going")
    return cmd


def _flown_planner(prep: runner.Prepared) -> str:
    """The planner's name as flown, less the safety filter's '+cbf'."""
    name = prep.planner_name
    return name[: -len(f"+{prep.safety}")] if prep.safety != "none" and name.endswith(f"+{prep.safety}") else name


def _controller_ref(prep: runner.Prepared) -> str | None:
    """What `--controller` flies this controller again with: a built-in's name, or the reference a
    plug-in was made from (`Prepared.controller_ref`); None for a Python object."""
    from swarm_mj.plugins import BUILT_IN_CONTROLLERS

    name = str(prep.sim.controller_name)
    if name in BUILT_IN_CONTROLLERS or name == "none":
        return name
    return getattr(prep, "controller_ref", None)


def not_reflown(prep: runner.Prepared) -> str:
    """Why no command line flies this run again ('' when one does): a planner or a controller that was
    a Python object given to swarm_mj.fly, not a name."""
    from swarm_mj.campaign.baselines import BASELINES

    why = []
    flown = _flown_planner(prep)
    if prep.plugin_name is None and flown != prep.planner_config.kind and flown not in BASELINES:
        why.append(f"the planner {flown} was a Python object")
    if _controller_ref(prep) is None:
        why.append(f"the controller {prep.sim.controller_name} has no name --controller takes (a Python object, "
                   "or a plug-in whose reference was not recorded)")
    return " and ".join(why)


def write_recipe(prep: runner.Prepared, out: Path, command: list[str] | None = None,
                 result: RunResult | None = None) -> None:
    """scenario.toml (the scenario as flown) and provenance.json (what flew it, on what) in `out`."""
    refly = refly_command(prep, result=result)
    runner.write_text_atomic(out / "scenario.toml", scenario_text(prep, refly or not_reflown(prep)))
    runner.write_json_atomic(out / "provenance.json", provenance(command, prep.started_utc, {
        "identity": identity(prep), "scenario_file": str(prep.scenario.path) if prep.scenario.path else None,
        "duration_s": prep.duration_s, "refly": refly} | ({} if refly else {"not_reflown": not_reflown(prep)})))


def label_of(prep: runner.Prepared) -> str:
    """Scenario, planner and variant, and every other choice that is not the default (swarm_mj.run.choices)."""
    return label(prep)


def title_of(prep: runner.Prepared, result: RunResult) -> str:
    return f"{label_of(prep)} | seed {prep.seed} | {result.status}"


def plot_kwargs(prep: runner.Prepared, result: RunResult) -> dict:
    """`swarm_mj.plot.plots.write_plots`' arguments for this run, but the folder. The clearance series
    comes from the compiled obstacle grid here (~1 ms; `ObstacleField.min_distance` bit for bit): the
    plot worker, which has no numba, took ~40 ms to compute it with NumPy."""
    from swarm_mj.run.metrics import nearest_surface

    sc, log, field = prep.scenario, result.log, prep.layout.field
    clearance = nearest_surface(field, log.pos[:log.samples]).reshape(log.samples, log.n_uav) if field.count else None
    return {"log": log, "obstacles": field, "start": sc.swarm.start, "goal": sc.swarm.goal,
            "l_safe": runner.L_SAFE_M, "d_collision": 2 * prep.airframe.radius, "title": title_of(prep, result),
            "contacts": [(float(c.t), str(c.a), str(c.b)) for c in result.contacts], "clearance": clearance}


def write_run_plots(prep: runner.Prepared, result: RunResult, out: Path) -> list[Path]:
    from swarm_mj.plot.plots import write_plots

    return list(write_plots(out_dir=out, **plot_kwargs(prep, result)))


def write_run_video(prep: runner.Prepared, result: RunResult, out: Path, spec: OutputSpec, times=None) -> Path:
    """`out`/video.mp4; `times` (a `render.FrameTimes`) gets where the time went (the bench's row)."""
    from swarm_mj.video.annotate import RunEvents
    from swarm_mj.video.overlays import OverlayData, halo_for
    from swarm_mj.video.render import Footage, VideoSpec, render_video

    w, h = spec.size
    path = out / "video.mp4"
    overlay = OverlayData(goal=np.asarray(prep.scenario.swarm.goal, float), uav_halo_radius=halo_for(prep.airframe.radius))
    film = Footage(prep.model, result.log, VideoSpec(fps=spec.fps, width=w, height=h, camera=spec.camera), overlay,
                   label_of(prep), RunEvents.from_result(result))
    render_video(film, path, progress=spec.progress, times=times)
    return path
