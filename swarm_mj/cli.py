"""The `swarm-mj` command: run, list, export, warm (and sweep, view, replay, bench).

Exit status: 0 the run succeeded (goal reached, no contact); 1 the run completed and failed
(timeout, contact, divergence); 2 bad input (scenario or arguments), one message on stderr, no
traceback, nothing written.

The OpenGL backend is chosen before MuJoCo is first imported, so everything heavy is imported
inside the commands, and only by the commands that use it: `run --no-video` never imports the
renderer, and matplotlib only in the plot workers (swarm_mj/plot/plot_workers.py); `list` and `--help`
import neither MuJoCo nor dm_control nor matplotlib (tests/test_startup.py holds this).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from swarm_mj.controllers.planning.planner_config import KINDS, VARIANTS  # names only: no NumPy
from swarm_mj.cli_args import Parser, Version, fps, out_path, topology, positive_int, video_size
from swarm_mj.names import Camera, Dynamics, exit_status, values

EXAMPLES_RUN = """examples:
  swarm-mj run open_field                      fly a shipped scenario: video, plots, metrics in runs/
  swarm-mj run target_behind_obstacle --planner traditional --no-video
  swarm-mj run scenarios/dense_gap.toml --seed 3 --out /tmp/dense3 --camera chase
  swarm-mj run dense_gap --controller se3      the geometric SE(3) flight controller instead of the cascade
  swarm-mj run open_field --controller examples.custom_controller:SmallAnglePD   a plug-in by name
"""

EXAMPLES_MAIN = """examples:
  swarm-mj list
  swarm-mj warm                                compile the numba kernels once after an install
  swarm-mj run open_field --no-video
  swarm-mj export sparse_columns /tmp/sparse/world.xml
"""


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="swarm-mj", description="MuJoCo simulation of quadrotor swarms flying APF planners.",
                epilog=EXAMPLES_MAIN, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action=Version)
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for c in COMMANDS:
        c.add(sub)
    return p


def _add_run(sub) -> None:
    r = sub.add_parser("run", help="fly a scenario and write metrics, plots and a video",
                       description="Fly one scenario. Writes metrics.json, log.npz, plots (PNG), video.mp4, "
                                   "scenario.toml (the scenario as flown: `swarm-mj run OUT/scenario.toml` flies it "
                                   "again) and provenance.json into --out.",
                       epilog=EXAMPLES_RUN, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("scenario", help="a scenario file (.toml) or the name of a shipped one (see `swarm-mj list`)")
    r.add_argument("--planner", metavar="NAME", help="override the scenario's [planner] kind: improved, traditional, "
                   "an installed plug-in's name (swarm-mj list) or package.module:Name")
    r.add_argument("--variant", choices=VARIANTS, help="engineered (default: the paper plus every addition) or "
                   "paper (the paper's method as printed; docs/planner.md)")
    r.add_argument("--controller", metavar="NAME", default=None,
                   help="flight controller: cascade (PX4-style; the default unless the scenario's [controller] says), "
                        "se3 (geometric, Lee et al. 2010), an installed plug-in's name or package.module:Name")
    r.add_argument("--airframe", metavar="MODEL", help="the quadrotor: x2 or crazyflie2 (models/), or a parameter "
                   "file (.toml); default: the scenario's [airframe] model, x2")
    r.add_argument("--safety", choices=("none", "cbf"), default="none",
                   help="cbf: the control-barrier-function safety filter around the planner (docs/baselines.md)")
    r.add_argument("--disturbance", choices=("none", "light", "moderate", "severe"), default=None,
                   help="a disturbance level on top of the scenario (Dryden turbulence, model mismatch, comms; "
                   "docs/baselines.md)")
    r.add_argument("--dynamics", choices=values(Dynamics), default=Dynamics.RIGID.value,
                   help="rigid (the MuJoCo X2, default), point (the paper's first-order point masses), or the "
                        "bridge's point-accel / point-lag (docs/RESULTS.md)")
    r.add_argument("--seed", type=positive_int, help="random seed (random obstacles, start jitter); default: the scenario's")
    r.add_argument("--out", type=out_path, help="output folder (default runs/<scenario>-<planner>-<every non-default "
                   "choice>-seed<N>, e.g. runs/dense_gap-improved-paper-se3-seed0)")
    r.add_argument("--overwrite", action="store_true",
                   help="replace the output folder even when it holds a run of another configuration")
    r.add_argument("--duration", type=float, help="simulated-time limit in s (default: the scenario's duration_s)")
    r.add_argument("--topology", type=topology, default=None,
                   help="information topology: 'tree' (the paper's: UAV4<-UAV2, UAV5<-UAV3), 'leader' (all follow UAV1), or parents like 0,1,1,2,3")
    r.add_argument("--no-video", action="store_true", help="skip rendering (no OpenGL needed)")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    r.add_argument("--fps", type=fps, default=30, help="video frame rate (default 30)")
    r.add_argument("--size", type=video_size, default=(640, 480), help="video size WxH (default 640x480)")
    r.add_argument("--camera", choices=values(Camera), default=Camera.OVERVIEW.value, help="video camera (default overview)")
    r.add_argument("--gl", choices=("egl", "osmesa"), default=None, help="OpenGL backend (default: MUJOCO_GL, else egl)")
    r.add_argument("--keep-going", action="store_true", help="do not stop at the first contact")
    r.add_argument("--quiet", action="store_true",
                   help="no progress bar, no summary table and no first-run compile notice")


def _add_list(sub) -> None:
    sub.add_parser("list", help="list the shipped scenarios, planners and controllers",
                   description="The shipped scenarios, one a line, with their descriptions; then the planners and "
                               "controllers by name (built in, and those installed packages add through the entry "
                               "points swarm_mj.planners and swarm_mj.controllers).")


def _add_warm(sub) -> None:
    sub.add_parser("warm", help="compile the numba kernels now, not in the first run",
                   description="Fly every shipped scenario once with each built-in planner, writing nothing, so that "
                               "numba compiles every kernel these flights use into its on-disk cache (or finds it "
                               "there). Once after an install or an update; the first `swarm-mj run` does the same "
                               "for what it flies, and says so.")


def _add_export(sub) -> None:
    e = sub.add_parser("export", help="write the generated MJCF model with its assets",
                       description="Write the generated MJCF (and its assets, beside it) for inspection.",
                       epilog="example:\n  swarm-mj export dense_gap /tmp/dense/world.xml --seed 2",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("scenario", help="a scenario file or the name of a shipped one")
    e.add_argument("out", type=out_path, help="the .xml file to write")
    e.add_argument("--seed", type=positive_int, help="random seed (default: the scenario's)")


@dataclass(frozen=True)
class Command:
    """A sub-command: the names it answers to, what adds its parser(s) and what runs it (exit status)."""

    names: tuple[str, ...]
    add: Callable[[argparse._SubParsersAction], None]
    main: Callable[[argparse.Namespace], int]


def _in(module: str, add: str = "add_parser") -> dict:
    """A command whose options, help and code live in `module` (its add_parser(sub) and main(args))."""
    return {"add": lambda sub: getattr(importlib.import_module(module), add)(sub),
            "main": lambda args: importlib.import_module(module).main(args)}


#: The sub-commands, in the order `swarm-mj --help` lists them.
COMMANDS: list[Command] = [
    Command(("run",), _add_run, lambda args: _run(args)),
    Command(("list",), _add_list, lambda args: _list()),
    Command(("warm",), _add_warm, lambda args: _warm()),
    Command(("export",), _add_export, lambda args: _export(args)),
    Command(("sweep",), **_in("swarm_mj.campaign.sweep")),
    Command(("view", "replay"), **_in("swarm_mj.viewer_cli", "add_parsers")),
    Command(("bench",), **_in("swarm_mj.benchmark.bench")),
]


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP, handled as Ctrl-C: every `finally` runs (the encoder ends, the staging
    folder goes), then one line and exit status 128 + the signal's number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


_received: list[int] = []  # the signals this process was sent, oldest first


def _raise_interrupted(signum: int, frame) -> None:
    _received.append(signum)
    raise Interrupted(signum)


def _handle_signals() -> None:
    """Ctrl-C, SIGTERM and SIGHUP raise `Interrupted` and are remembered.

    Remembered because Python raises a signal's exception wherever the interpreter is: inside a
    ctypes call's argument conversion (EGL's make_current while a frame renders) it reaches us as
    `ctypes.ArgumentError`, a different exception that has lost the first; whatever ends the
    command after a signal arrived is that signal's interrupt."""
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _raise_interrupted)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) in (signal.SIG_DFL, None):
            signal.signal(sig, _raise_interrupted)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = ["swarm-mj", *(sys.argv[1:] if argv is None else argv)]  # provenance.json's command line
    command = __name__ == "__main__" or _is_console_script()
    if command:
        _handle_signals()
    rc = _dispatch(args, command)
    if command and args.command == "run":
        _exit_now(rc)
    return rc


def _exit_now(rc: int) -> None:
    """End the `swarm-mj run` process without the interpreter's teardown.

    Freeing numba's compiled code, LLVM, MuJoCo and SciPy module by module took 0.2-0.4 s here
    after everything was done: the run folder is written and closed, the plot workers are reaped,
    the progress bar is closed. Only the standard streams are left to flush."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`| head`): nothing more can be said
            pass
    os._exit(rc)


#: The commands that never render (a sweep's workers neither: they record metrics only).
NO_GL = ("export", "sweep", "list", "warm")


def _dispatch(args: argparse.Namespace, own_process: bool = False) -> int:
    from swarm_mj.video import gl

    from swarm_mj.errors import InputError

    renders = args.command == "run" and not args.no_video
    try:
        gl.select_backend(args.gl if renders else None)
    except InputError as e:
        if renders:
            return _fail(e)
        gl.select_backend("egl")  # nothing renders: any valid value lets mujoco import
    if own_process and (args.command in NO_GL or args.command == "run" and args.no_video) \
            and "mujoco" not in sys.modules:
        # nothing renders in this process (a sweep's workers inherit it): MuJoCo then loads no GL
        # backend, so a libEGL that cannot even be imported (symbols missing) does not matter
        os.environ["MUJOCO_GL"] = "disabled"

    try:
        return next(c for c in COMMANDS if args.command in c.names).main(args)
    except InputError as e:
        return _fail(e)
    except BaseException as e:
        if isinstance(e, Interrupted):
            signum = e.signum
        elif isinstance(e, KeyboardInterrupt):
            signum = signal.SIGINT
        elif _received and not isinstance(e, SystemExit):
            signum = _received[0]  # the signal's exception, changed on its way (see _handle_signals)
        else:
            raise
        print(f"swarm-mj: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum


def _is_console_script() -> bool:
    """True when this process is the `swarm-mj` command (not a test or a script calling main())."""
    return sys.argv[0].endswith(("swarm-mj", "swarm_mj/cli.py"))


def _fail(e: Exception) -> int:
    print(f"swarm-mj: error: {e}", file=sys.stderr)
    return 2


def _list() -> int:
    from swarm_mj.scenario import list_scenarios

    scs = list_scenarios()
    width = max((len(s.name) for s in scs), default=0)
    for s in scs:
        print(f"{s.name:<{width}}  {s.description}")
    from swarm_mj.plugins import listing

    for kind, text in listing():
        print(f"{kind + ':':<{width}}  {text}")
    return 0


def _warm() -> int:
    import time

    from swarm_mj import jit_notice

    from swarm_mj.run import runner
    from swarm_mj.scenario import list_scenarios

    t0 = time.perf_counter()
    for sc in list_scenarios():
        for kind in KINDS:
            n0, s0 = jit_notice.compiled()
            t = time.perf_counter()
            with jit_notice.silenced():
                r = runner.fly(runner.prepare(sc, planner=kind))
            n, s = jit_notice.compiled()
            print(f"  {sc.name:<24}{kind:<13}{r.status:<10}{time.perf_counter() - t:6.1f} s"
                  + (f"  (compiled {n - n0} in {s - s0:.1f} s)" if n > n0 else ""), flush=True)
    n, s = jit_notice.compiled()
    wall = time.perf_counter() - t0
    print(f"compiled {n} numba functions in {s:.1f} s ({wall:.0f} s in all); later runs load them from numba's cache"
          if n else f"nothing to compile: every kernel these flights use was in numba's cache ({wall:.0f} s in all)")
    return 0


def _export(args: argparse.Namespace) -> int:
    from swarm_mj.errors import InputError
    from swarm_mj.video.gl import import_mjcf
    from swarm_mj.run.rundir import check_output_dir
    from swarm_mj.scenario import load_scenario, resolve
    from swarm_mj.model.world import build_world

    if args.out.suffix != ".xml":
        raise InputError(f"OUT must be a .xml file name, got {str(args.out)!r}")
    layout = resolve(load_scenario(args.scenario), args.seed)
    root = build_world(layout)
    check_output_dir(args.out.parent, "OUT", staged=False)
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        import_mjcf().export_with_assets(root, str(args.out.parent), out_file_name=args.out.name)
    except OSError as e:
        raise InputError(f"cannot write {args.out}: {e.strerror or e}") from None
    print(f"wrote {args.out} ({layout.scenario.name}, seed {layout.seed})")
    return 0


def _run(args: argparse.Namespace) -> int:
    workers = None
    if not args.no_plots:  # first: they import matplotlib while this process loads, builds and flies
        from swarm_mj.plot.plot_workers import PlotWorkers

        workers = PlotWorkers()
    from swarm_mj import jit_notice

    try:
        with jit_notice.silenced(args.quiet):
            return _fly_and_write(args, workers)
    finally:
        if workers is not None:
            workers.close()


def _fly_and_write(args: argparse.Namespace, workers) -> int:
    from swarm_mj.errors import InputError
    from swarm_mj.run.rundir import check_output_dir
    from swarm_mj.scenario import load_scenario

    sc = load_scenario(args.scenario)
    parents = None
    if args.topology == "tree":
        if sc.swarm.n_uav != 5:
            raise InputError("--topology tree is the paper's five-UAV tree; this scenario has "
                             f"{sc.swarm.n_uav} UAVs (give parents like 0,1,1,...)")
        from swarm_mj.controllers.planning.formation import PAPER_TREE

        parents = PAPER_TREE
    elif args.topology == "leader":
        parents = (0,) + (1,) * (sc.swarm.n_uav - 1)
    elif args.topology is not None:
        parents = args.topology
        if len(parents) != sc.swarm.n_uav:
            raise InputError(f"--topology needs {sc.swarm.n_uav} parents, got {len(parents)}")
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration must be > 0 s, got {args.duration}")
    if args.out is not None:
        check_output_dir(args.out, "--out")
    if not args.no_video:  # fail now (exit 2), not after the flight
        from swarm_mj.video import gl
        from swarm_mj.video.annotate import check_video_size
        from swarm_mj.video.encode import check_encoder

        check_video_size(args.size)
        check_encoder()
        gl.check_rendering()  # before MuJoCo is imported: a libEGL that breaks its import is probed apart
    from swarm_mj.run import outputs, runner
    prep = runner.prepare(sc, planner=args.planner, seed=args.seed, duration_s=args.duration, parents=parents,
                          controller=args.controller, variant=args.variant, airframe=args.airframe,
                          dynamics=args.dynamics,
                          safety=args.safety, disturbance=args.disturbance)
    from swarm_mj.run.choices import check_replace, default_out_dir

    out = args.out or default_out_dir(prep)  # names every choice that is not the default
    if args.out is None:
        runner.check_output_dir(out, "--out")
    check_replace(out, prep, args.overwrite)  # before the flight: exit 2, nothing written

    bar = None
    if not args.quiet and prep.duration_s >= 3.0:
        from swarm_mj.run.progress import FlightBar

        bar = FlightBar(prep.duration_s, f"{sc.name} {prep.planner_config.kind}")
    result = runner.fly(prep, bar, stop_on_contact=not args.keep_going)
    if bar is not None:
        bar.close()
    metrics = runner.metrics_of(prep, result)
    try:  # a full disk, a folder removed under us: the run flew, but nothing is kept (outputs stages it)
        outputs.write_run(prep, result, metrics, out, outputs.OutputSpec(
            plots=not args.no_plots, video=not args.no_video, fps=args.fps, size=args.size, camera=args.camera,
            progress=not args.quiet), workers=workers, command=getattr(args, "argv", None))
    except OSError as e:
        where = f" ({e.filename})" if e.filename and ".partial-" not in str(e.filename) else ""
        raise InputError(f"cannot write the run folder {out}: {e.strerror or e}{where}; the flight ended "
                         f"'{metrics['status']}' but nothing was written ({out} is as it was before)") from None
    if not args.quiet:
        _summary(metrics, out)
    return exit_status(metrics["status"], metrics["contacts"])


def _summary(m: dict, out: Path) -> None:
    from swarm_mj.run.runner import L_SAFE_M, OBSTACLE_SAFE_M

    def f(v, unit="", nd=2):
        return "-" if v is None else (f"{v:.{nd}f}{unit}" if isinstance(v, float) else f"{v}{unit}")

    rows = [
        ("scenario", f"{m['scenario']} ({m['planner']}, seed {m['seed']})"),
        ("status", f"{m['status']}: {m.get('end_reason', '')}"),
        ("time to goal", f(m["time_to_goal_s"], " s")),
        ("contacts", f(m["contacts"])),
        ("min obstacle clearance", f(m["min_obstacle_clearance_m"], " m") + f"  (safe >= {OBSTACLE_SAFE_M:g} m)"),
        ("min inter-UAV distance", f(m["min_inter_uav_distance_m"], " m") + f"  (safe >= {L_SAFE_M:g} m)"),
        ("max speed", f(m["max_speed_mps"], " m/s")),
        ("tracking error rms/max", f"{f(m['tracking_error_rms_m'], ' m', 3)} / {f(m['tracking_error_max_m'], ' m', 3)}"),
        ("formation error rms", f(m["formation_error_rms_m"], " m", 3)),
        ("path length ratio", f(m["path_length_ratio"], "", 3)),
        ("sim / wall time", f"{f(m['sim_time_s'], ' s')} / {f(m['wall_time_s'], ' s')}  ({f(m['realtime_factor'], 'x', 1)} real time)"),
        ("output", str(out)),
    ]
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{width}}  {v}")


if __name__ == "__main__":
    sys.exit(main())
