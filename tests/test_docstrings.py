"""Docstrings that stay true: every file, module attribute and function a docstring names exists, and a
module that calls itself "NumPy only" loads no numba.

Docstrings are where a reader of this code learns where things are; a renamed function or a moved file
leaves them pointing nowhere (a docstring cited a contracts file that was never in the repository, another a
cascade function that a refactor had removed)."""

from __future__ import annotations

import ast
import builtins
import importlib
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted(p for d in ("controllers", "swarm_mj", "scripts", "tests", "examples") for p in (ROOT / d).rglob("*.py"))
REPO_FILES = {p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*")
              if p.is_file() and not {".git", "__pycache__", "runs", "bench"} & set(p.relative_to(ROOT).parts)}

#: what runs and sweeps write (a docstring naming them names an output, not a file of the repository)
OUTPUTS = {"metrics.json", "video.mp4", "scenario.toml", "provenance.json", "log.npz", "runs.jsonl", "sweep.json",
           "summary.csv", "summary.md", "trajectory.png", "speed.png", "distances.png", "clearance.png",
           "formation_error.png", "compare.mp4", "out.mp4", "bench.json", "robustness.md", "robustness.png"}
FILE = re.compile(r"(?<![\w/.-])((?:[\w-]+/)*[\w-]+\.(?:py|md|toml|json|csv|png|mp4|xml|ipynb|cff))\b")
PLACEHOLDER = re.compile(r"\b[A-Z]{2,}\b|^(runs|bench|maps|path/to)/|^file\.py$")
DOTTED = re.compile(r"`((?:controllers|swarm_mj)(?:\.\w+)+)")
CALL = re.compile(r"`(\w+)\(")


def _docstrings():
    """(path, node, docstring) for every module, class and function docstring of the sources."""
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                doc = ast.get_docstring(node, clean=False)
                if doc:
                    yield path.relative_to(ROOT).as_posix(), node, doc


def _defined_anywhere() -> set[str]:
    names = set()
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                names.add(node.name)
    return names


def _resolves(dotted: str) -> bool:
    from swarm_mj import plugins

    if dotted in (plugins.PLANNER_GROUP, plugins.CONTROLLER_GROUP):  # entry-point groups, not modules
        return True
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        try:
            for name in parts[k:]:
                obj = getattr(obj, name)
        except AttributeError:
            return False
        return True
    return False


def test_every_file_a_docstring_names_exists():
    basenames = {Path(f).name for f in REPO_FILES}
    missing = []
    for where, _, doc in _docstrings():
        for m in FILE.finditer(doc):
            f = m.group(1)
            if f in OUTPUTS or PLACEHOLDER.search(f) or f in REPO_FILES:
                continue
            if ("/" not in f and f in basenames) or any(r.endswith("/" + f) for r in REPO_FILES):
                continue
            missing.append(f"{where}: {f}")
    assert not missing, missing


def test_every_module_attribute_a_docstring_names_exists():
    missing = sorted({f"{where}: {m.group(1)}" for where, _, doc in _docstrings()
                      for m in DOTTED.finditer(doc) if not _resolves(m.group(1))})
    assert not missing, missing


def test_every_function_a_docstring_calls_exists():
    """A call in backticks in a docstring: defined in the repository, a builtin, NumPy's or MuJoCo's, or a
    parameter of a function of the same file (a callable passed in) or a name the same file imports."""
    mujoco = pytest.importorskip("mujoco")
    known = _defined_anywhere() | set(dir(builtins)) | set(dir(np)) | set(dir(np.random)) | set(dir(mujoco))
    params = {path.relative_to(ROOT).as_posix(): {a.arg for a in ast.walk(ast.parse(path.read_text())) if isinstance(a, ast.arg)}
              | {a.asname or a.name for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.ImportFrom)
                 for a in n.names}
              for path in SOURCES}
    missing = [f"{where}: {m.group(1)}(" for where, _, doc in _docstrings()
               for m in CALL.finditer(doc) if m.group(1) not in known | params[where]]
    assert not missing, missing


def test_the_docstring_checks_catch_what_they_are_for():
    assert not _resolves("swarm_mj.controllers.flight.cascade.rate_and_mixer")
    assert _resolves("swarm_mj.controllers.flight.cascade.cascade_tick") and _resolves("swarm_mj.fly")
    gone = "contracts" + ".md"
    assert FILE.findall(f"see {gone} section 3 and docs/api.md") == [gone, "docs/api.md"]
    assert gone not in {Path(f).name for f in REPO_FILES}
    assert CALL.findall("call `combine(x)` or ``reset(st)``") == ["combine", "reset"]


def _says_numpy_only(path: Path) -> bool:
    doc = ast.get_docstring(ast.parse(path.read_text(), str(path))) or ""
    return "numpy only" in " ".join(doc.split()).lower()


def test_a_module_that_says_numpy_only_loads_no_numba():
    mods = [".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
            for p in SOURCES if p.parts[len(ROOT.parts)] in ("controllers", "swarm_mj") and _says_numpy_only(p)]
    assert mods, "no module says NumPy only (the check would check nothing)"
    code = ("import importlib, subprocess, sys\nbad = []\n"
            f"for m in {mods!r}:\n"
            "    r = subprocess.run([sys.executable, '-c', f'import sys, {m}; sys.exit(\"numba\" in sys.modules)'])\n"
            "    bad += [m] if r.returncode else []\n"
            "print(bad)\nsys.exit(bool(bad))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, f"say 'NumPy only' only where no numba loads: {r.stdout.strip()} {r.stderr[-500:]}"
