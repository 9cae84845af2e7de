"""The shipped data files (scenarios/*.toml, models/*.toml), found through `importlib.resources`.

Installed from a wheel they are package data: `swarm_mj/scenarios/` and `swarm_mj/models/` inside the
installed package (pyproject.toml maps the repository's top-level `scenarios/` and `models/` folders
there when the wheel is built; the repository holds one copy of each file). In a source checkout
(PYTHONPATH, an editable install) the package has no such folders and the repository's own are used.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from importlib import resources
from pathlib import Path

KINDS = ("scenarios", "models")
_CHECKOUT = Path(__file__).resolve().parents[1]


def data_dir(kind: str) -> Path:
    """The folder of the shipped `kind` ("scenarios" or "models") as a file-system path."""
    if kind not in KINDS:
        raise ValueError(f"unknown data kind {kind!r} (expected one of {', '.join(KINDS)})")
    res = resources.files("swarm_mj").joinpath(kind)
    if res.is_dir():
        return res if isinstance(res, Path) else _extracted(res, kind)
    return _CHECKOUT / kind


def _extracted(res, kind: str) -> Path:
    """A package imported from a zip file: its data copied once into a temporary folder."""
    tmp = Path(tempfile.mkdtemp(prefix=f"swarm-mj-{kind}-"))
    atexit.register(shutil.rmtree, tmp, ignore_errors=True)
    for item in res.iterdir():
        if item.is_file():
            (tmp / item.name).write_bytes(item.read_bytes())
    return tmp
