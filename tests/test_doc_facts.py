"""Docs that state facts about the tree are tested against it: the README's layout names every
package, and no doc names a file that does not exist (a renamed or removed module, script or doc)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PREFIXES = ("swarm_mj", "controllers", "scripts", "tests", "examples", "docs", "models", "scenarios")
PATH_RE = re.compile(r"(?<![\w./-])((?:%s)/[\w./-]*\w\.(?:py|md|toml|ipynb|png|cff))\b" % "|".join(PREFIXES))


def _layout() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Layout", 1)[1]
    return section.split("```", 2)[1]


def test_readme_layout_names_every_package_and_top_level_folder():
    layout = _layout()
    top = sorted(p.name for p in ROOT.iterdir() if p.is_dir() and not p.name.startswith(".")
                 and p.name not in ("runs", "build", "bench", "__pycache__") and not p.name.endswith(".egg-info"))
    missing = [f"{name}/" for name in top if not re.search(rf"^{re.escape(name)}/", layout, re.M)]
    for top_pkg in ("swarm_mj", "controllers"):
        for init in sorted((ROOT / top_pkg).rglob("__init__.py")):
            sub = init.parent.relative_to(ROOT / top_pkg)
            if sub.parts and not re.search(rf"^\s+{re.escape(sub.parts[-1])}/", layout, re.M):
                missing.append(f"{top_pkg}/{sub.as_posix()}/")
    assert not missing, f"README.md's layout does not name {missing}"


def test_readme_layout_names_only_modules_that_exist():
    names = {p.name for top in ("swarm_mj", "controllers") for p in (ROOT / top).rglob("*.py")}
    named = set(re.findall(r"(?<![\w/])(\w+\.py)\b", _layout()))
    assert named - names == set(), f"README.md's layout names modules that do not exist: {sorted(named - names)}"
    assert len(named) >= 30  # the test reads the layout (it names most modules)


def test_readme_layout_names_every_simulator_module():
    """The layout is where the simulator's architecture is visible: each of its modules is named there."""
    named = set(re.findall(r"(?<![\w/])(\w+\.py)\b", _layout()))
    modules = {p.name for p in (ROOT / "swarm_mj").rglob("*.py") if p.stem != "__init__" and "__pycache__" not in p.parts}
    assert len(modules) > 50, modules
    assert modules - named == set(), f"README.md's layout does not name {sorted(modules - named)}"


def test_docs_name_only_files_that_exist():
    missing = []
    for doc in DOCS:
        for m in PATH_RE.finditer(doc.read_text()):
            path = m.group(1)
            if not (ROOT / path).exists():
                missing.append(f"{doc.name}: {path}")
    assert not missing, f"docs name files that do not exist: {missing}"


def test_the_path_pattern_finds_paths():
    text = "see `swarm_mj/plot/plots.py`, scripts/reproduce_paper.py and docs/img/scaling.png; not runs/x.py or a/swarm_mj/y.py"
    assert PATH_RE.findall(text) == ["swarm_mj/plot/plots.py", "scripts/reproduce_paper.py", "docs/img/scaling.png"]


def test_every_commit_a_doc_names_is_in_this_history():
    """A table or number labelled "at commit X" names a commit this checkout has (not a typo, not a
    branch that never reached main); docs/planner.md's generated table is also re-flown against the
    code (tests/test_doc_tables.py)."""
    import subprocess

    if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--is-shallow-repository"], capture_output=True,
                      text=True).stdout.strip() != "false":
        import pytest

        pytest.skip("not a full git checkout")
    label = re.compile(r"\b(?:commit|at|as)\s+([0-9a-f]{7,40})\b")
    unknown = []
    for doc in DOCS:
        for sha in sorted(set(label.findall(doc.read_text()))):
            r = subprocess.run(["git", "-C", str(ROOT), "merge-base", "--is-ancestor", sha, "HEAD"], capture_output=True)
            if r.returncode != 0:
                unknown.append(f"{doc.name}: {sha}")
    assert not unknown, f"docs name commits that are not in this history: {unknown}"
