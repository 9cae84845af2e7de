"""The run folder: checked before anything flies, written through a staging folder, never half-written.

`check_output_dir` runs before the flight (a bad `--out` is exit 2 at once, not after minutes of
flying): the folder must be creatable and writable, and its name short enough for the staging folder
beside it. `staged_output` writes everything into `.NAME.partial-PID-XXXXXXXX/` beside the run
folder and moves the files into place only when all are written; on any failure (a full disk, an
interrupt) the staging folder is removed and the run folder is left as it was. A staging folder
whose process died (`kill -9`, a power cut) is removed by the next run that stages beside it.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np

from swarm_mj.errors import InputError

RUN_ARTEFACTS = ("metrics.json", "log.npz", "video.mp4", "trajectory.png", "speed.png", "distances.png",
                 "clearance.png", "formation_error.png", "scenario.toml", "provenance.json")
_STAGE = re.compile(r"^\..+\.partial-(\d+)-[A-Za-z0-9_]{8}$")
_STAGE_EXTRA_CHARS = len(".") + len(".partial-") + 10 + len("-") + 8  # around NAME in the staging folder's name
_PATH_MAX_MARGIN = 64  # the longest file written inside (".formation_error.png.tmp" and the like) and then some


def _stage_prefix(out: Path) -> str:
    return f".{out.name}.partial-{os.getpid()}-"


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _path_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_PATH_MAX")
    except (OSError, ValueError):
        return 4096


def _probe(folder: Path, what: str, out: Path) -> None:
    """Create and remove an empty folder in `folder`: the only sure test of writability (root ignores
    permission bits, /proc and read-only mounts refuse whatever os.access says)."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".swarm-mj-probe-", dir=folder))
    except OSError as e:
        raise InputError(f"{what} {out}: cannot write in {folder}: {e.strerror or e}") from None


def _check_names(parts: tuple[str, ...], name_max: int, what: str) -> None:
    for part in parts:
        if len(os.fsencode(part)) > name_max:
            raise InputError(f"{what}: the name {part[:40]!r}... has {len(os.fsencode(part))} bytes (expected "
                             f"at most {name_max}, the file system's limit)")


def check_output_dir(out: Path, what: str = "--out", *, staged: bool = True) -> None:
    """The folder `out` (existing, or to be created) must be creatable and writable; else InputError.

    staged: files go through a staging folder beside `out` (the run folder); its name must fit too.
    Writes nothing (a probe folder is created and removed at once).
    """
    if not str(out).strip():
        raise InputError(f"{what} is empty (expected a folder name)")
    shown = Path(os.path.abspath(out))  # what the messages name: the path as given
    _check_names(shown.parts, 255, what)  # before any stat: a name too long fails every system call
    loop = _symlink_loop(shown)
    if loop is not None:  # realpath stops at a loop and mkdir says "File exists" (after the flight)
        raise InputError(f"{what} {shown}: {loop} is a symlink that loops (it leads back to itself)")
    out = real_path(out)  # a symlink: the folder it names (maybe on another file system) is what gets written
    try:
        if out.exists() and not out.is_dir():
            raise InputError(f"{what} {shown} exists and is not a folder")
        anchor = out
        while not anchor.exists():
            anchor = anchor.parent
    except OSError as e:
        raise InputError(f"{what} {shown}: {e.strerror or e}") from None
    if not anchor.is_dir():
        raise InputError(f"{what} {shown}: {anchor} is a file, not a folder")
    name_max = _name_max(anchor)
    _check_names(out.relative_to(anchor).parts, name_max, what)
    if staged and len(os.fsencode(out.name)) + _STAGE_EXTRA_CHARS > name_max:
        raise InputError(f"{what}: the folder name {out.name[:40]!r}... has {len(os.fsencode(out.name))} bytes "
                         f"(expected at most {name_max - _STAGE_EXTRA_CHARS}: its staging folder "
                         f"'.NAME.partial-PID-XXXXXXXX' must fit the file system's {name_max})")
    if len(os.fsencode(str(out))) + _PATH_MAX_MARGIN > _path_max(anchor):
        raise InputError(f"{what}: the path has {len(os.fsencode(str(out)))} bytes (expected at most "
                         f"{_path_max(anchor) - _PATH_MAX_MARGIN})")
    _probe(anchor, what, shown)
    if out.is_dir() and anchor != out:
        _probe(out, what, shown)


def _symlink_loop(path: Path) -> Path | None:
    """The first of `path` and its parents that is a symlink loop (stat says ELOOP), or None."""
    for p in (path, *path.parents):
        try:
            os.stat(p)
            return None  # it resolves, and so do its parents
        except OSError as e:
            if e.errno == errno.ELOOP and os.path.islink(p):
                return p
    return None


def real_path(out: Path) -> Path:
    """The absolute path of `out` with its symlinks resolved (a run folder given as a symlink to a folder
    on another file system is staged beside its target, where the final renames stay on one device)."""
    try:
        return Path(os.path.realpath(out))
    except (OSError, RuntimeError, ValueError):  # a symlink loop: the checks that follow say what is wrong
        return Path(os.path.abspath(out))


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def remove_stale_stages(folder: Path) -> list[Path]:
    """Remove the staging folders in `folder` whose process is gone; return what was removed."""
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for p in entries:
        m = _STAGE.match(p.name)
        if m and p.is_dir() and not p.is_symlink() and not _alive(int(m.group(1))):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


@contextlib.contextmanager
def staged_output(out: Path) -> Iterator[Path]:
    """A staging folder beside `out`; on success its files replace the run artefacts in `out`.

    On any exception (KeyboardInterrupt included) the staging folder is removed and `out` is left as
    it was. Stale staging folders of dead processes beside `out` are removed first.
    """
    out = real_path(out)  # staged beside the real folder: a symlink to another file system renames fine
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_stages(out.parent)
    stage = Path(tempfile.mkdtemp(prefix=_stage_prefix(out), dir=out.parent))
    try:
        yield stage
        out.mkdir(exist_ok=True)
        for name in RUN_ARTEFACTS:  # no stale video or plots from an earlier run in the same folder
            (out / name).unlink(missing_ok=True)
        for f in stage.iterdir():
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def write_json_atomic(path: Path, obj: object) -> None:
    """Write JSON to a temporary file in the same folder, then rename: never a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(obj, indent=2) + "\n")


def write_text_atomic(path: Path, text: str) -> None:
    """Write text through a temporary file in the same folder and a rename (readable by all, as the umask allows)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_log(path: Path, log) -> None:
    """The run's time series (a RunLog) as an .npz (arrays named as RunLog's fields), not compressed:
    zlib cost 77 ms of CPU after a random_forest flight against 3 ms, for 1.6 against 2.2 MB."""
    arrays = {k: v for k, v in log.__dict__.items() if isinstance(v, np.ndarray)}
    tmp = path.with_name(f".{path.name}.tmp.npz")
    try:
        np.savez(tmp, **arrays, dt=log.dt)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
