"""provenance.json: what flew a run folder (or a sweep) and on what.

    {"command": [...], "swarm_mj_version": "0.1.0", "git": {"commit": "...", "dirty": false} | null,
     "versions": {"python": ..., "mujoco": ..., "numpy": ..., "numba": ..., "scipy": ..., "dm_control": ...},
     "platform": {...}, "started_utc": "2026-12-21T17:40:02+00:00", "run": {...}}

`git` is the checkout's commit and whether its tracked files differ from it, when the package runs
from a git checkout (null when installed from a wheel). `__version__` comes from the installed
distribution's metadata (pyproject.toml's `version`, the one source); a checkout that was never
installed reads the same field from its pyproject.toml.
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
import sys
from datetime import datetime, timezone
from functools import lru_cache
from importlib import metadata
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[2]
LIBRARIES = ("mujoco", "numpy", "numba", "scipy", "dm-control", "matplotlib", "mediapy")


@lru_cache(maxsize=1)
def package_version() -> str:
    """swarm_mj.__version__: the installed distribution's version, else the checkout's pyproject.toml."""
    pyproject = _ROOT / "pyproject.toml"
    if pyproject.is_file() and (_ROOT / "swarm_mj").is_dir():  # a checkout: its own pyproject is the source
        m = re.search(r'^version\s*=\s*"([^"]+)"', pyproject.read_text(), re.M)
        if m:
            return m.group(1)
    try:
        return metadata.version("swarm-mj")
    except metadata.PackageNotFoundError:
        return "unknown"


def library_versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in LIBRARIES:
        try:
            out[name.replace("-", "_")] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name.replace("-", "_")] = None
    return out


def git_state(root: Path = _ROOT) -> dict | None:
    """{"commit", "dirty"} of the checkout the package runs from, or None (a wheel, no git)."""
    if not (root / ".git").exists():
        return None
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10,
                                  check=True).stdout.strip()

        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty}


def now_utc() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def provenance(command: list[str] | None = None, started_utc: str | None = None, run: dict | None = None) -> dict:
    """The provenance record; `command` defaults to this process's command line."""
    return {
        "command": list(command) if command is not None else [os.path.basename(sys.argv[0]), *sys.argv[1:]],
        "swarm_mj_version": package_version(),
        "git": git_state(),
        "versions": library_versions(),
        "platform": {"system": platform.platform(), "machine": platform.machine(), "cpus": os.cpu_count()},
        "started_utc": started_utc or now_utc(),
        "run": run or {},
    }


def write_sweep_recipe(out: Path, scenarios: list[str], command: list[str] | None, run: dict) -> None:
    """A sweep's folder: provenance.json once, and each scenario as read in scenarios/NAME.toml
    (its [randomize] and random field kept: every seed of the sweep draws its own map from them, so
    `swarm-mj run DIR/scenarios/NAME.toml --seed N --planner P --variant V` re-flies any of its runs)."""
    from swarm_mj.run.resolved import dumps
    from swarm_mj.run.rundir import write_json_atomic, write_text_atomic
    from swarm_mj.scenario import load_scenario

    folder = Path(out) / "scenarios"
    folder.mkdir(parents=True, exist_ok=True)
    for ref in scenarios:
        sc = load_scenario(ref)
        head = f"# {sc.name} as this sweep read it from {sc.path}\n\n"
        write_text_atomic(folder / f"{sc.name}.toml", head + dumps(sc.source if isinstance(sc.source, dict) else {}))
    write_json_atomic(Path(out) / "provenance.json", provenance(command, run=run))
