"""A world's generated MJCF, kept on disk so that a run of a world built before skips dm_control.

`swarm_mj.model.world.build_world` (dm_control.mjcf) generates every model; importing dm_control and
building the tree costs ~0.14 s of a run's start. `world_model` keys the generated XML by the hash
of everything that can change it: the arguments `build_world` passes on (scenario name, start
positions, heading, obstacles, goal, airframe, wind), the source of every module of `swarm_mj` and
`controllers` and the files in `models/`, and dm_control's installed version. A hit compiles the
stored XML with MuJoCo exactly as `compile_model` compiles the generated one; anything else
(no entry, an unreadable one, inputs that do not pickle) generates it with dm_control, and a folder
that cannot be written only means no entry is kept.

The folder is `$XDG_CACHE_HOME/swarm-mj/models` (default `~/.cache/swarm-mj/models`), at most
`MAX_ENTRIES` files (~35 kB each), the oldest removed first. Deleting it is always safe.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np

MAX_ENTRIES = 128
_ROOT = Path(__file__).resolve().parents[2]
_FORMAT = 1  # bump when what an entry holds changes


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "swarm-mj" / "models"


@lru_cache(maxsize=1)
def _code_digest() -> bytes:
    """The generator's own version: the bytes of every source file that could change the XML."""
    h = hashlib.sha256()
    from swarm_mj.resources import data_dir

    models = data_dir("models")
    import swarm_mj.controllers

    # the flight software: the checkout's controllers/ folder, or inside the installed package (then the
    # swarm_mj glob has it already)
    ctl = Path(swarm_mj.controllers.__file__).resolve().parent
    inside = ctl.is_relative_to(_ROOT / "swarm_mj")
    files = [*((f, f.relative_to(_ROOT)) for f in sorted((_ROOT / "swarm_mj").rglob("*.py"))),
             *((f, Path("controllers") / f.relative_to(ctl)) for f in ([] if inside else sorted(ctl.rglob("*.py")))),
             *((f, Path("models") / f.relative_to(models)) for f in sorted(models.rglob("*")) if f.is_file())]
    for f, name in files:
        h.update(str(name).encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(_dm_control_version().encode())
    return h.digest()


def _dm_control_version() -> str:
    """dm_control's installed version from its dist-info folder's name (importlib.metadata costs 30 ms)."""
    import importlib.util

    spec = importlib.util.find_spec("dm_control")
    if spec is None or not spec.submodule_search_locations:
        return "dm_control?"
    pkg = Path(next(iter(spec.submodule_search_locations)))
    infos = sorted(p.name for p in pkg.parent.glob("dm_control-*.dist-info"))
    return ",".join(infos) or f"dm_control at {pkg}"


def key(layout, airframe, actuators: bool = True) -> str:
    """The entry's name for this layout and airframe (the arguments `build_world` uses)."""
    sc = layout.scenario
    inputs = (_FORMAT, sc.name, np.asarray(layout.start_positions, float), float(layout.heading),
              tuple(layout.obstacles), np.asarray(sc.swarm.goal, float), airframe, tuple(sc.wind_mps), bool(actuators))
    h = hashlib.sha256(_code_digest())
    h.update(pickle.dumps(inputs, protocol=4))
    return h.hexdigest()[:32]


def world_xml(layout, airframe, actuators: bool = True) -> tuple[str, dict[str, bytes]]:
    """(MJCF text, assets) of `build_world(layout, airframe, actuators)`: from the cache, or generated and stored."""
    try:
        path = cache_dir() / f"{key(layout, airframe, actuators)}.pickle"
    except Exception:  # noqa: BLE001 - inputs that do not pickle (a user's object): no cache
        path = None
    try:
        with open(path, "rb") as f:
            xml, assets = pickle.load(f)
        if isinstance(xml, str) and isinstance(assets, dict):
            os.utime(path)  # recently used: pruned last
            return xml, assets
    except Exception:  # noqa: BLE001 - no entry, or one we cannot read: generate it
        pass
    from swarm_mj.model.world import build_world

    root = build_world(layout, airframe, actuators)
    xml, assets = root.to_xml_string(), root.get_assets()
    if path is not None:
        _store(path, (xml, assets))
    return xml, assets


def world_model(layout, airframe, actuators: bool = True) -> mujoco.MjModel:
    """The compiled model of `build_world(layout, airframe, actuators)` (raises ValueError with MuJoCo's message)."""
    from swarm_mj.model.compile import compile_xml

    return compile_xml(*world_xml(layout, airframe, actuators))


def _store(path: Path, entry: tuple[str, dict[str, bytes]]) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                pickle.dump(entry, f, protocol=4)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _prune(path.parent)
    except OSError:  # a read-only home, a full disk: the run goes on without the cache
        pass


def _prune(folder: Path) -> None:
    entries = []
    for p in folder.glob("*.pickle"):
        try:
            entries.append((p.stat().st_mtime, p))
        except OSError:  # another process pruned it
            pass
    for _t, p in sorted(entries)[:max(0, len(entries) - MAX_ENTRIES)]:
        p.unlink(missing_ok=True)
