"""The flight software (controllers/, installed as swarm_mj.controllers) runs without the simulator: it
never imports MuJoCo, dm_control or any of swarm_mj, and reaches its own modules by relative imports
(an absolute `swarm_mj.controllers` import would read as the simulator's to a reader and to a grep)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

CONTROLLERS = Path(__file__).resolve().parents[1] / "controllers"
FORBIDDEN = ("mujoco", "dm_control", "swarm_mj", "controllers")  # "controllers": no such top-level package
OWN = "swarm_mj.controllers"  # the name the flight software is imported by, from outside


def test_no_forbidden_import_statements():
    for path in sorted(CONTROLLERS.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                assert name.split(".")[0] not in FORBIDDEN, f"{path.name} imports {name}"


def test_importing_every_controller_module_loads_no_simulator():
    mods = [".".join((OWN,) + p.relative_to(CONTROLLERS).with_suffix("").parts)
            for p in sorted(CONTROLLERS.rglob("*.py")) if p.stem != "__init__"]
    code = "import importlib, sys\n" + "".join(f"importlib.import_module({m!r})\n" for m in mods) + (
        "bad = [m for m in sys.modules if m.split('.')[0] in ('mujoco', 'dm_control', 'swarm_mj')\n"
        f"       and m != 'swarm_mj' and not m.startswith({OWN + '.'!r}) and m != {OWN!r}]\n"
        "assert not bad, bad\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_input_and_model_building_know_nothing_of_the_loop():
    """The scenario package (input) and compile.py / world.py (model building) never import the closed loop."""
    loop = {"swarm_mj.loop.sim", "swarm_mj.loop.estimator", "swarm_mj.run.runner"}
    root = CONTROLLERS.parent / "swarm_mj"
    files = sorted((root / "scenario").glob("*.py")) + [root / "model" / "compile.py", root / "model" / "world.py"]
    assert len(files) > 5, files
    for path in files:
        name = path.relative_to(root)
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert node.module not in loop, f"{name} imports {node.module}"
            elif isinstance(node, ast.Import):
                assert not {a.name for a in node.names} & loop, f"{name} imports the loop"


def test_the_loop_has_no_circle():
    """The inner steps (engine.py, inner_steps.py) and the loop's parts (drives.py, health.py) never
    import the simulation that uses them: `Simulation` hands itself over, they read its public fields."""
    root = CONTROLLERS.parent / "swarm_mj" / "loop"
    for name in ("engine.py", "inner_steps.py", "drives.py", "health.py"):
        path = root / name
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            mods = [node.module] if isinstance(node, ast.ImportFrom) and node.module else (
                [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            assert "swarm_mj.loop.sim" not in mods, f"{name} imports swarm_mj.loop.sim"
        assert "sim._" not in path.read_text(), f"{name} reads a private attribute of the simulation"


def _package_imports(package: Path, prefix: str) -> dict[str, set[str]]:
    """module -> the modules of the package it imports (at the top or inside a function)."""
    graph: dict[str, set[str]] = {}
    for path in sorted(package.glob("*.py")):
        mod = prefix if path.stem == "__init__" else f"{prefix}.{path.stem}"
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(prefix):
                deps |= {f"{node.module}.{a.name}" if node.module == prefix else node.module for a in node.names}
                private = [a.name for a in node.names if a.name.startswith("_")]
                assert not private, f"{mod} imports the private {private} of {node.module}"
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith(prefix)}
        graph[mod] = deps - {mod}
    return graph


def test_the_scenario_package_has_no_circle():
    """Its rooms import each other one way (specs <- readers <- table parsers <- geometry <- randomize <-
    parse, placement <- layout <- load <- the package), and none imports another's private name.
    The one call upwards is Scenario.from_dict, the API's constructor, which calls the loader when called."""
    prefix = "swarm_mj.scenario"
    graph = _package_imports(CONTROLLERS.parent / "swarm_mj" / "scenario", prefix)
    graph[f"{prefix}.specs"].discard(f"{prefix}.load")  # Scenario.from_dict
    assert len(graph) >= 8, graph
    done: set[str] = set()

    def visit(mod: str, path: tuple[str, ...]) -> None:
        assert mod not in path, "import circle: " + " -> ".join(path + (mod,))
        if mod in done or mod not in graph:
            return
        for dep in graph[mod]:
            visit(dep, path + (mod,))
        done.add(mod)

    for mod in graph:
        if mod != prefix:  # the package's __init__ re-exports every room
            visit(mod, ())
