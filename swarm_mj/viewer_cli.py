"""The `swarm-mj view` and `swarm-mj replay` sub-commands: their options and help (`swarm_mj/viewer.py` flies
and plays back; it is imported when one of them runs, so `swarm-mj --help` loads no NumPy)."""

from __future__ import annotations

import argparse
from pathlib import Path


def _speed(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--speed must be a number, got {text!r}") from None
    if not 0.05 <= v <= 20.0:
        raise argparse.ArgumentTypeError(f"--speed must be in 0.05..20 (1 = real time), got {v:g}")
    return v


def add_parsers(sub) -> None:
    """`swarm-mj view` and `swarm-mj replay` (their options and help live here)."""
    v = sub.add_parser("view", help="fly a scenario live in a MuJoCo viewer window (needs a display)",
                       description="Fly SCENARIO in real time in mujoco.viewer, with the goal, formation slots, "
                                   "virtual targets and trails drawn. Without a display: exit 2 (use `run`).",
                       epilog="example:\n  swarm-mj view dense_gap --speed 0.5",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    v.add_argument("scenario", help="a scenario file (.toml) or the name of a shipped one")
    v.add_argument("--planner", help="override the scenario's [planner] kind")
    v.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    v.add_argument("--duration", type=float, help="simulated-time limit in s (default: the scenario's)")
    v.add_argument("--speed", type=_speed, default=1.0, help="playback speed, 1 = real time (default)")
    r = sub.add_parser("replay", help="play a run folder's log.npz back in a MuJoCo viewer window (needs a display)",
                       description="Play RUN_DIR/log.npz (written by `swarm-mj run`) back at its recorded times.",
                       epilog="example:\n  swarm-mj replay runs/dense_gap-improved-seed0 --speed 2",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("run_dir", type=Path, help="a folder written by `swarm-mj run`")
    r.add_argument("--scenario", help="the scenario file the run flew (default: the name in metrics.json)")
    r.add_argument("--speed", type=_speed, default=1.0, help="playback speed, 1 = real time (default)")
    r.add_argument("--loop", action="store_true", help="start over at the end")


def main(args) -> int:
    from swarm_mj import viewer

    if args.command == "view":
        return viewer.view(args.scenario, args.planner, args.seed, args.duration, args.speed)
    return viewer.replay(args.run_dir, args.scenario, args.speed, args.loop)
