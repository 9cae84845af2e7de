"""The docs stand alone and stay complete: every scenario key in docs/scenarios.md, every
metrics.json key in docs/metrics.md, no link out of the repository from the README or docs/."""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

from swarm_mj.controllers.planning.planner_config import PlannerConfig
from swarm_mj.scenario import parse_obstacles, parse_swarm, parse_tables, randomize, readers

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS_MD = (ROOT / "docs" / "scenarios.md").read_text()
METRICS_MD = (ROOT / "docs" / "metrics.md").read_text()


def _documented(text: str, key: str) -> bool:
    return f"`{key}`" in text or f"`{key} =" in text or f"[{key}]" in text or f"[[{key}]]" in text


def test_every_scenario_key_is_in_docs_scenarios() -> None:
    keys = set(readers.TOP_KEYS) | set(parse_swarm.SWARM_KEYS) | set(parse_tables.ENV_KEYS)
    keys |= set(parse_tables.FAULT_KEYS) | set(parse_tables.SENSOR_KEYS) | set(parse_obstacles.RANDOM_KEYS)
    keys |= {k for ks in parse_obstacles.SHAPE_KEYS.values() for k in ks}
    keys |= set(randomize.KEYS) | set(randomize.OBSTACLE_KEYS)
    missing = sorted(k for k in keys if not _documented(SCENARIOS_MD, k))
    assert not missing, f"docs/scenarios.md does not document {missing}"


def test_every_planner_parameter_is_in_docs_scenarios() -> None:
    names = [f.name for f in fields(PlannerConfig) if f.name not in ("variant", "cruise_speed")]
    missing = [n for n in names if f"`{n}`" not in SCENARIOS_MD]
    assert not missing, f"docs/scenarios.md [planner] table lacks {missing}"


def test_every_metrics_key_is_in_docs_metrics() -> None:
    from swarm_mj.run import runner

    p = runner.prepare("sparse_columns", duration_s=0.5)
    m = runner.metrics_of(p, runner.fly(p))
    missing = [k for k in m if f"`{k}`" not in METRICS_MD]
    assert not missing, f"docs/metrics.md does not define {missing}"


def test_readme_and_docs_point_nowhere_outside_the_repository() -> None:
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = path.read_text()
        assert "../shared" not in text and "contracts.md" not in text, path.name
        for target in re.findall(r"\]\(([^)#]+)", text):  # markdown links
            if "://" in target:
                continue
            where = (path.parent / target).resolve()
            assert where.is_relative_to(ROOT), f"{path.name} links to {target}, outside the repository"
            if path.name == "README.md":  # (docs may link to figures that scripts generate)
                assert where.exists(), f"README.md links to {target}, which is not in the repository"
