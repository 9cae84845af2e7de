"""The generated per-scenario table of docs/planner.md section 8 (scripts/doc_tables.py) is no older
than the code it measures by more than the tolerances it states: seed 0 of two of its rows, flown
now, gives the table's numbers."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from doc_tables import BLOCK, DOC, TOLERANCE  # noqa: E402


def _block() -> str:
    text = DOC.read_text()
    m = re.search(rf"<!-- BEGIN generated:{BLOCK} -->\n(.*?)\n<!-- END generated:{BLOCK} -->", text, re.S)
    assert m, f"{DOC.name} has no generated {BLOCK} block (python scripts/doc_tables.py writes it)"
    return m.group(1)


def _rows() -> dict[str, list[str]]:
    return {cells[0]: cells for line in _block().splitlines() if line.startswith("| ") and "---" not in line
            for cells in [[c.strip() for c in line.strip("|").split("|")]] if cells[0] != "scenario"}


def test_the_table_names_its_command_commit_and_tolerance_and_every_shipped_scenario():
    head = _block().split("\n\n", 1)[0]
    m = re.search(r"at commit ([0-9a-f]{7})", head)
    assert m and "python scripts/doc_tables.py" in head and "differs from the code by more than" in head
    r = subprocess.run(["git", "-C", str(ROOT), "merge-base", "--is-ancestor", m.group(1), "HEAD"])
    assert r.returncode == 0, f"the table's commit {m.group(1)} is not in this history"
    shipped = {p.stem for p in (ROOT / "scenarios").glob("*.toml")}
    assert set(_rows()) <= shipped, f"the table has rows for scenarios no longer shipped: {set(_rows()) - shipped}"


@pytest.mark.slow
def test_the_table_holds_every_shipped_scenario():
    missing = sorted({p.stem for p in (ROOT / "scenarios").glob("*.toml")} - set(_rows()))
    assert not missing, f"docs/planner.md's table lacks {missing}: python scripts/doc_tables.py regenerates it"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["open_field", "target_behind_obstacle"])
def test_seed_0_flown_now_gives_the_tables_numbers(name):
    from swarm_mj.run import runner

    p = runner.prepare(name, planner="improved", seed=0)
    m = runner.metrics_of(p, runner.fly(p))
    row = _rows()[name]
    assert row[1] == m["status"]
    for col, key in ((2, "min_obstacle_clearance_m"), (3, "min_inter_uav_distance_m"), (5, "time_to_goal_s")):
        if row[col] == "-":
            assert m[key] is None, (name, key)
        else:
            assert abs(float(row[col]) - m[key]) <= TOLERANCE[key], (
                f"docs/planner.md's {name} {key} is {row[col]}, the code flies {m[key]}: "
                "python scripts/doc_tables.py regenerates the table")
