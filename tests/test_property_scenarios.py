"""Property: any mutation of a valid scenario file ends cleanly, never with a traceback, within 30 s.

Valid files (the kitchen sink with every key, and shipped scenarios) are mutated one to three times:
a value of another type, an extreme finite number, a value nested deep in arrays or inline tables,
a dropped key, an unknown key. Each mutant goes through the real command in-process
(`main([...])`, far cheaper than a subprocess): a clean run is exit 0/1 with metrics.json holding a
status; a clean refusal is exit 2 with one line on stderr and nothing written. Any exception
escaping `main` is the traceback a user would see, and fails the test.
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
import time
import tomllib
from pathlib import Path

from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import scenario_edit as se
from swarm_mj.cli import main
from swarm_mj.scenario import SCENARIO_DIR

BASES = [se.kitchen_sink()] + [tomllib.loads((SCENARIO_DIR / f"{n}.toml").read_text())
                               for n in ("open_field", "dense_gap", "random_forest")]
STATUSES = {"reached", "timeout", "collision", "diverged"}
EXTREMES = [1.7976931348623157e308, -1.7976931348623157e308, 1e300, -1e300, 5e-324, -5e-324, 1e-300, 0.0, -0.0,
            2**63 - 1, -(2**63), 10**30, 10**12, -1, 3, 1e15, 123456.789]
KEYS = ["speed", "radius", "count", "kind", "swarm", "name", "x", "duration", "Name", "obstacles", "éé", ""]

scalars = st.one_of(st.booleans(), st.integers(-(2**70), 2**70), st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=12), st.sampled_from(EXTREMES))
values = st.recursive(scalars, lambda c: st.one_of(st.lists(c, max_size=4),
                                                   st.dictionaries(st.sampled_from(KEYS), c, max_size=3)),
                      max_leaves=8)


def _nodes(data, path=()):
    """Every (path, value) below the top, containers included."""
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        yield path + (k,), v
        yield from _nodes(v, path + (k,))


def _tables(data, path=()):
    if isinstance(data, dict):
        yield path
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        yield from _tables(v, path + (k,))


@st.composite
def mutants(draw):
    data = json.loads(json.dumps(draw(st.sampled_from(BASES))))  # a deep copy
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["type", "extreme", "extreme", "scale", "scale", "nest", "drop", "drop",
                                     "unknown"]))
        nodes = list(_nodes(data))
        if kind == "unknown" or not nodes:
            table = draw(st.sampled_from(list(_tables(data))))
            se.get_at(data, table)[draw(st.sampled_from(KEYS))] = draw(values)
            continue
        path, value = draw(st.sampled_from(nodes))
        if kind == "type":
            se.set_at(data, path, draw(values))
        elif kind == "extreme":
            numeric = [(p, v) for p, v in nodes if isinstance(v, (int, float)) and not isinstance(v, bool)]
            if numeric:
                path, _ = draw(st.sampled_from(numeric))
            se.set_at(data, path, draw(st.one_of(st.sampled_from(EXTREMES),
                                                 st.floats(allow_nan=False, allow_infinity=False))))
        elif kind == "scale":  # a plausible edit: often still valid, so some mutants fly
            numeric = [(p, v) for p, v in nodes if isinstance(v, float)]
            if numeric:
                path, value = draw(st.sampled_from(numeric))
                se.set_at(data, path, value * draw(st.sampled_from([0.0, 0.5, 0.9, 1.1, 2.0, -1.0])))
        elif kind == "nest":
            depth = draw(st.sampled_from([1, 2, 5, 50, 400, 600]))
            wrap = draw(st.booleans())
            for _ in range(depth):
                value = [value] if wrap else {"a": value}
            se.set_at(data, path, value)
        else:  # drop
            parent = se.get_at(data, path[:-1])
            del parent[path[-1]]
    return data


@settings(max_examples=150, deadline=30_000, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutants())
def test_every_mutant_is_a_clean_run_or_a_clean_refusal(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mutant.toml"
        try:
            path.write_text(se.dumps(data))
        except (TypeError, RecursionError, ValueError):  # not expressible as TOML by our writer: nothing to test
            event("skipped")
            return
        out = Path(tmp) / "run"
        err = io.StringIO()
        t0 = time.perf_counter()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(["run", str(path), "--no-video", "--no-plots", "--quiet", "--duration", "0.3",
                         "--out", str(out)])
        elapsed = time.perf_counter() - t0
        event(f"exit {code}")
        assert elapsed < 30.0, elapsed
        _assert_contract(code, err.getvalue(), out)


# -- [planner] keys and [randomize] draws, under a memory cap ----------------------------------------
from dataclasses import fields as _fields  # noqa: E402

import pytest  # noqa: E402

from swarm_mj.controllers.planning.planner_config import CHOICES, SWITCHES, PlannerConfig  # noqa: E402

PLANNER_BASES = [tomllib.loads((SCENARIO_DIR / f"{n}.toml").read_text())
                 for n in ("u_trap", "target_behind_obstacle", "long_wall")]
NUMERIC_KEYS = sorted(f.name for f in _fields(PlannerConfig)
                      if f.name not in SWITCHES and f.name not in CHOICES and f.name not in ("kind", "variant",
                                                                                             "cruise_speed"))
PLANNER_VALUES = [1e-9, 1e-6, 1e-3, 0.01, 0.1, 0.5, 1.0, 3.0, 10.0, 100.0, 1e3, 1e5, 1e6, -1.0, 0.0]
#: Address space the process may grow by while a mutant runs: a buffer the budget missed is then a
#: MemoryError (a failing test), not the machine's memory.
MEMORY_CAP_BYTES = 3 * 2**30


@contextlib.contextmanager
def _address_space_cap(extra: int):
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as f:
        vsz = int(f.read().split()[0]) * resource.getpagesize()
    cap = vsz + extra if hard == resource.RLIM_INFINITY else min(hard, vsz + extra)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@st.composite
def planner_mutants(draw):
    data = json.loads(json.dumps(draw(st.sampled_from(PLANNER_BASES))))
    table = data.setdefault("planner", {})
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["number", "number", "number", "switch", "choice"]))
        if kind == "number":
            key = draw(st.sampled_from(NUMERIC_KEYS))
            default = getattr(PlannerConfig(), key) if key != "cruise_speed" else 6.0
            table[key] = draw(st.one_of(st.sampled_from(PLANNER_VALUES),
                                        st.sampled_from([0.01, 0.1, 2.0, 10.0, 1000.0]).map(lambda f: default * f)))
        elif kind == "switch":
            table[draw(st.sampled_from(SWITCHES))] = draw(st.booleans())
        else:
            key = draw(st.sampled_from(sorted(CHOICES)))
            table[key] = draw(st.sampled_from(CHOICES[key]))
    if "randomize" in data and draw(st.booleans()):  # wider per-seed draws of the map
        r = data["randomize"]
        for key in ("start_shift_m", "goal_shift_m"):
            r[key] = draw(st.sampled_from([0.0, 0.5, 2.0, 5.0, 10.0]))
        s = draw(st.sampled_from([0.5, 5.0, 30.0]))
        r["obstacles"][0]["shift"] = [[-s, -s], [s, s]]
    return data, draw(st.integers(0, 2000))


@pytest.mark.slow  # 30 closed-loop runs, most of them flown (about a minute on a loaded machine)
@settings(max_examples=30, deadline=30_000, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(planner_mutants())
def test_every_planner_and_randomize_mutant_is_clean_within_a_memory_cap(case):
    data, seed = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mutant.toml"
        path.write_text(se.dumps(data))
        out = Path(tmp) / "run"
        err = io.StringIO()
        t0 = time.perf_counter()
        with _address_space_cap(MEMORY_CAP_BYTES), contextlib.redirect_stderr(err), \
                contextlib.redirect_stdout(io.StringIO()):
            code = main(["run", str(path), "--no-video", "--no-plots", "--quiet", "--duration", "0.3",
                         "--seed", str(seed), "--out", str(out)])
        event(f"exit {code}")
        assert time.perf_counter() - t0 < 30.0
        _assert_contract(code, err.getvalue(), out)


def _assert_contract(code: int, stderr: str, out) -> None:
    """The README's exit contract: 2 with one error line and nothing written, or 0/1 with a run's metrics."""
    lines = stderr.strip().splitlines()
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("swarm-mj: error: "), stderr
        assert not out.exists()
    else:
        assert code in (0, 1), (code, stderr)
        assert json.loads((out / "metrics.json").read_text())["status"] in STATUSES
