"""Loading a scenario: a shipped name or a .toml path located, read, parsed and validated once, at the
edge (docs/scenarios.md); or a dict laid out as a file (`Scenario.from_dict`).

Every problem is an `InputError` naming the file and the key; a scenario that loads has a random
field placeable for its default seed (`resolve` is tried once).
"""

from __future__ import annotations

import difflib
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from swarm_mj.errors import InputError
from swarm_mj.resources import data_dir
from swarm_mj.scenario.layout import resolve
from swarm_mj.scenario.parse import parse_scenario
from swarm_mj.scenario.readers import describe
from swarm_mj.scenario.specs import Scenario

SCENARIO_DIR = data_dir("scenarios")  # the shipped scenarios (package data when installed: swarm_mj.resources)


def load_scenario(ref: str | Path) -> Scenario:
    """Load and validate a scenario: a path to a .toml file, or the name of a shipped scenario.

    Raises InputError (file, dotted key, what is wrong) for any bad input, including a random field
    that cannot be placed for the scenario's default seed.
    """
    path = locate(ref)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except RecursionError:
        raise too_deep(path) from None
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text (a scenario file is TOML, UTF-8 encoded)", file=path) from None
    except ValueError as exc:  # TOMLDecodeError, and tomllib's own int() of a number over 4300 digits
        raise InputError(f"TOML syntax error: {exc}", file=path) from None
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", file=path) from None
    try:
        scenario = replace(parse_scenario(path, data), source=data)
    except RecursionError:
        raise too_deep(path) from None
    resolve(scenario)  # the random field for the default seed must be placeable
    return scenario


def too_deep(path: Path) -> InputError:
    return InputError("arrays or inline tables are nested too deeply (a scenario nests at most 3 levels: "
                      "swarm.formation is an array of [x, y, z] rows)", file=path)


def scenario_from_dict(data: dict, origin: str = "scenario dict") -> Scenario:
    """Validate a dict laid out as a scenario file (tuples and NumPy arrays accepted where TOML has
    arrays). Raises InputError naming `origin` and the key, as for a file."""
    def plain(v: Any) -> Any:
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v.item() if isinstance(v, np.generic) else v

    if not isinstance(data, dict):
        raise InputError(f"a scenario is a dict of the scenario file's tables, got {describe(data)}", file=origin)
    try:
        data = plain(data)
        scenario = replace(parse_scenario(Path(origin), data), path=None, source=data)
    except RecursionError:
        raise too_deep(Path(origin)) from None
    resolve(scenario)  # the random field for the default seed must be placeable
    return scenario


def list_scenarios() -> list[Scenario]:
    """The shipped scenarios (scenarios/*.toml), sorted by name."""
    return sorted((load_scenario(p) for p in SCENARIO_DIR.glob("*.toml")), key=lambda s: s.name)


def locate(ref: str | Path) -> Path:
    """The file a scenario reference names: a shipped name (with or without .toml), else a path."""
    text = str(ref)
    looks_like_path = isinstance(ref, Path) or text.endswith(".toml") or "/" in text or "\\" in text
    if not looks_like_path:
        shipped = SCENARIO_DIR / f"{text}.toml"
        if shipped.is_file():
            return shipped
        if Path(text).is_file():
            return Path(text)
        names = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
        close = difflib.get_close_matches(text, names, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise InputError(
            f"no shipped scenario named '{text}' and no such file{hint} "
            f"(shipped: {', '.join(names) or 'none'}; or give a path to a .toml file)",
            key="scenario",
        )
    path = Path(ref)
    if not path.exists() and isinstance(ref, str):  # a shipped file by its place: open_field.toml, families/funnel
        rel = Path(text.removeprefix("scenarios/"))
        shipped = SCENARIO_DIR / (rel if rel.suffix == ".toml" else rel.with_name(rel.name + ".toml"))
        if ".." not in rel.parts and not rel.is_absolute() and shipped.is_file():
            return shipped
    if path.is_dir():
        raise InputError("is a directory; expected a scenario file (.toml)", file=path)
    if not path.is_file():
        raise InputError("no such scenario file (expected a path to a .toml file)", file=path)
    return path

