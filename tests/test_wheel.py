"""A wheel that works: built from the repository, installed into a fresh virtual environment outside
it, it lists the shipped scenarios, flies one, and flies a scenario file of the user's own.

The scenarios and airframe files are package data (pyproject.toml maps the top-level scenarios/ and
models/ folders into the package; swarm_mj.resources finds them through importlib.resources).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("pyproject.toml", "README.md", "LICENSE", "swarm_mj", "controllers", "scenarios", "models")


def test_every_package_and_data_folder_is_in_the_wheel_configuration():
    """A new subpackage (a folder with an __init__.py) that pyproject.toml does not list would be
    missing from the wheel: this test names it."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    # the top-level controllers/ folder is the package swarm_mj.controllers (the distribution's one import name)
    on_disk = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "swarm_mj").rglob("__init__.py")}
    on_disk |= {".".join(("swarm_mj",) + p.parent.relative_to(ROOT).parts) for p in (ROOT / "controllers").rglob("__init__.py")}
    assert on_disk - set(cfg["packages"]) == set()
    assert cfg["package-dir"] == {"swarm_mj.controllers": "controllers", "swarm_mj.scenarios": "scenarios",
                                  "swarm_mj.models": "models"}
    assert not {p.split(".")[0] for p in cfg["packages"]} - {"swarm_mj"}  # one top-level import name
    assert {"swarm_mj.scenarios", "swarm_mj.models"} <= set(cfg["packages"])
    from swarm_mj.resources import data_dir

    assert data_dir("scenarios") == ROOT / "scenarios" and data_dir("models") == ROOT / "models"


@pytest.mark.slow
def test_the_wheel_installs_and_flies_outside_the_repository(tmp_path):
    src = tmp_path / "src"  # a copy: the in-tree build would leave build/ and *.egg-info in the checkout
    src.mkdir()
    for name in SHIPPED:
        (shutil.copytree if (ROOT / name).is_dir() else shutil.copy2)(
            ROOT / name, src / name, **({"ignore": shutil.ignore_patterns("__pycache__")} if (ROOT / name).is_dir() else {}))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"MUJOCO_GL": "egl",
                                                                         "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    pip = [sys.executable, "-m", "pip"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path / "dist"), str(src)],
                   check=True, env=env, capture_output=True, cwd=tmp_path)
    (wheel,) = (tmp_path / "dist").glob("swarm_mj-*.whl")
    import zipfile

    held = set(zipfile.ZipFile(wheel).namelist())
    data = {f"swarm_mj/{p.relative_to(ROOT).as_posix()}" for d in ("scenarios", "models")
            for p in (ROOT / d).rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    assert data and data <= held, f"the wheel lacks {sorted(data - held)}"
    venv = tmp_path / "venv"  # the test machine's libraries (offline), this wheel's swarm_mj before any other
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run([*pip, "--python", str(py), "install", "-q", "--no-deps", "--ignore-installed", str(wheel)],
                   check=True, env=env, capture_output=True)
    site = Path(subprocess.run([str(py), "-c", "import swarm_mj, pathlib; print(pathlib.Path(swarm_mj.__file__).parents[1])"],
                               capture_output=True, text=True, env=env, cwd=tmp_path, check=True).stdout.strip())
    _reuse_numba_cache(site)
    user = tmp_path / "user"
    (user / "maps").mkdir(parents=True)
    (user / "maps" / "gate.toml").write_text(
        'name = "gate"\nduration_s = 1.0\n[swarm]\nstart = [0.0, 0.0, 2.0]\ngoal = [24.0, 0.0, 2.0]\n'
        '[[obstacles]]\nshape = "cylinder"\ncenter = [12.0, 3.5]\nradius = 1.0\nheight = 5.0\n')
    cli = venv / "bin" / "swarm-mj"

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([str(cli), *args], capture_output=True, text=True, env=env, cwd=user, timeout=400)

    where = subprocess.run([str(py), "-c", "import swarm_mj; print(swarm_mj.__file__, swarm_mj.__version__)"],
                           capture_output=True, text=True, env=env, cwd=user, check=True).stdout
    assert where.startswith(str(venv)), where
    r = run("list")
    assert r.returncode == 0, r.stderr
    names = [line.split()[0] for line in r.stdout.splitlines() if line.strip()]
    assert names[-2:] == ["planners:", "controllers:"], r.stdout  # the plug-in names close the list
    assert names[:-2] == sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    for scenario, out in (("open_field", "of"), ("maps/gate.toml", "gate")):
        r = run("run", scenario, "--duration", "1", "--no-video", "--no-plots", "--quiet", "--out", out)
        assert r.returncode in (0, 1) and r.stderr == "", r.stderr  # 1: the goal is not reached in 1 s
        m = json.loads((user / out / "metrics.json").read_text())
        assert m["scenario"] == Path(scenario).stem and m["contacts"] == 0 and m["sim_time_s"] > 0.9
        prov = json.loads((user / out / "provenance.json").read_text())
        assert prov["git"] is None and prov["swarm_mj_version"] == where.split()[1]
    r = run("--version")
    assert r.stdout.strip() == f"swarm-mj {where.split()[1]}"


def _reuse_numba_cache(site: Path) -> None:
    """Speed only: the checkout's numba cache (if warm) beside the installed copies of the same files.

    numba accepts a cached kernel when its source file has the same size and mtime; the installed
    files are the checkout's bytes, so giving them the checkout's mtimes saves the 30-100 s first
    compile (a cold checkout cache: the installed package compiles, as a user's first run does)."""
    for top, installed in (("swarm_mj", Path()), ("controllers", Path("swarm_mj"))):  # controllers/: swarm_mj.controllers
        for cache in (ROOT / top).rglob("__pycache__"):
            rel = installed / cache.parent.relative_to(ROOT)
            for f in cache.glob("*.nb[ic]"):
                (site / rel / "__pycache__").mkdir(exist_ok=True)
                shutil.copy2(f, site / rel / "__pycache__" / f.name)
            for src in cache.parent.glob("*.py"):
                if (site / rel / src.name).is_file():
                    st = src.stat()
                    os.utime(site / rel / src.name, ns=(st.st_atime_ns, st.st_mtime_ns))
