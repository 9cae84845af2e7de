"""The command line's argument types and parser: each bad argument is one line and exit status 2.

Import-light (no NumPy): `swarm-mj --help` and `swarm-mj list` load nothing heavy (tests/test_startup.py).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from swarm_mj.limits import VIDEO_FPS_MAX, VIDEO_FPS_MIN, video_size_ok, video_size_text


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: one line, exit 2
        print(f"swarm-mj: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def video_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must look like 640x480, got {text!r}") from None
    if not video_size_ok(w, h):
        raise argparse.ArgumentTypeError(f"--size {text}: {video_size_text()}")
    return w, h


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {v}")
    return v


def out_path(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("--out is empty (expected a folder name; '.' for the current folder)")
    return Path(text)


def fps(text: str) -> int:
    v = positive_int(text)
    if not VIDEO_FPS_MIN <= v <= VIDEO_FPS_MAX:
        raise argparse.ArgumentTypeError(f"--fps must be {VIDEO_FPS_MIN}..{VIDEO_FPS_MAX}, got {v}")
    return v


def topology(text: str) -> tuple[int, ...] | str:
    if text in ("tree", "leader"):
        return text
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--topology: 'tree', 'leader' or a list like 0,1,1,2,3, got {text!r}") from None


class Version(argparse.Action):
    """--version: the version is read only when asked (swarm_mj.run.provenance.package_version)."""

    def __init__(self, option_strings, dest, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from swarm_mj.run.provenance import package_version

        print(f"swarm-mj {package_version()}")
        parser.exit()
