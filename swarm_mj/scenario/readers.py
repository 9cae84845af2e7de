"""The readers every table's parser uses: each value read is checked for its type and its range
(swarm_mj.limits.RANGES), and every problem is an `InputError` naming the file and the dotted key.

`Reader(path)` is public: the table parsers of this package, `swarm_mj.scenario.randomize` and
`swarm_mj.loop.disturbances` read their tables with it, so every message looks alike.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Any

import numpy as np

from swarm_mj.errors import InputError
from swarm_mj.limits import range_of

MISSING = object()  # `Reader.get`'s default for a required key
# the top-level keys (tables and plain keys) of a scenario file: swarm_mj.scenario.parse reads them
TOP_KEYS = ("name", "description", "duration_s", "seed", "swarm", "obstacles", "random_obstacles", "planner",
            "environment", "sensors", "faults", "randomize", "controller", "airframe", "mismatch", "comms")


def describe(value: Any) -> str:
    """A TOML-flavoured description of a value, for messages."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"the array {value!r}" if len(repr(value)) < 60 else f"an array of {len(value)} items"
    if isinstance(value, (int, float)):
        return f"{value!r}"
    return f"{type(value).__name__} {value!r}"


def join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def fmt(v: tuple[float, ...] | np.ndarray) -> str:
    return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"


class Reader:
    """Validates the parsed TOML of one file; every problem is an InputError naming file and key."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str | None, message: str) -> InputError:
        return InputError(message, file=self.path, key=key)

    # -- generic readers -----------------------------------------------------------------------
    def check_keys(self, table: dict, prefix: str, allowed: tuple[str, ...], what: str) -> None:
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                if prefix and key in TOP_KEYS:
                    hint = f"; '{key}' is a top-level key: put it above the first [table]"
                raise self.fail(
                    join(prefix, key), f"unknown key '{key}' in {what}{hint} (valid keys: {', '.join(allowed)})"
                )

    def table(self, value: Any, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table ([{key}]), got {describe(value)}")
        return value

    def get(self, table: dict, prefix: str, key: str, default: Any) -> Any:
        if key in table:
            return table[key]
        if default is MISSING:
            raise self.fail(join(prefix, key), f"required key '{key}' is missing")
        return default

    def number(self, value: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"expected a number, got {describe(value)}")
        try:
            x = float(value)
        except OverflowError:  # an integer beyond any float (TOML integers are 64-bit; tomllib reads more)
            x = math.inf
        if not math.isfinite(x):
            raise self.fail(key, f"expected a finite number, got {value!r}")
        if positive and x <= 0.0:
            raise self.fail(key, f"must be positive (> 0), got {value!r}")
        if nonneg and x < 0.0:
            raise self.fail(key, f"must not be negative (>= 0), got {value!r}")
        self.in_range(value, key)
        return x

    def integer(self, value: Any, key: str, *, minimum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {describe(value)}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be an integer >= {minimum}, got {value!r}")
        self.in_range(value, key)
        return value

    def in_range(self, value: int | float, key: str) -> None:
        """The key's physical range (swarm_mj.limits.RANGES), checked for every number read."""
        r = range_of(key)
        if r is not None and not r.contains(value):
            raise self.fail(key, f"{value!r} is out of range: expected {r.text()} ({r.why})")

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            raise self.fail(key, f"expected a string, got {describe(value)}")
        return value

    def choice(self, value: Any, key: str, options: tuple[str, ...]) -> str:
        text = self.string(value, key)
        if text not in options:
            close = difflib.get_close_matches(text, options, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise self.fail(key, f"unknown value {text!r}{hint} (expected one of: {', '.join(options)})")
        return text

    def plugin_name(self, value: Any, key: str, built_in: tuple[str, ...], group: str) -> str:
        """A built-in name, an installed entry point's name or a `module:Name` reference (not imported here)."""
        text = self.string(value, key)
        if text in built_in or ":" in text:
            return text
        from swarm_mj.plugins import installed

        names = (*built_in, *installed(group))
        if text not in names:
            close = difflib.get_close_matches(text, names, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise self.fail(key, f"unknown value {text!r}{hint} (expected one of: {', '.join(names)}, "
                            "or package.module:Name)")
        return text

    def airframe_model(self, value: Any) -> str:
        """A shipped airframe's name (models/NAME.toml) or a parameter file's path (relative to this file)."""
        from swarm_mj.model.airframe import MODELS_DIR, shipped_airframes

        text = self.string(value, "airframe.model")
        if text in shipped_airframes():
            return text
        path = Path(text)
        if not path.is_absolute():
            path = self.path.parent / path
        if text.endswith(".toml") and path.is_file():
            return str(path.resolve())
        names = shipped_airframes()
        close = difflib.get_close_matches(text, names, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise self.fail("airframe.model", f"no shipped airframe {text!r} and no such parameter file{hint} "
                        f"(expected one of: {', '.join(names)} ({MODELS_DIR.name}/), or a path to a .toml file)")

    def vector(self, value: Any, key: str, length: int, *, positive: bool = False) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(key, f"expected an array of {length} numbers, got {describe(value)}")
        if len(value) != length:
            raise self.fail(key, f"expected an array of {length} numbers, got {len(value)}: {value!r}")
        return tuple(self.number(v, f"{key}[{i}]", positive=positive) for i, v in enumerate(value))

