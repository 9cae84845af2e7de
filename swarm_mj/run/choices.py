"""What flew, beside the scenario, the planner and the seed: one list that names run folders and titles.

`run_choices(prep)` gives (name, value flown, default) for every choice of a run. The default run
folder (`runs/<scenario>-<planner>[-<choice>...]-seed<N>`) names each non-default one, plot titles
and the video's status line show them, and provenance.json records them all, so adding a choice is
one line here. A run folder holding a run of another configuration is never replaced silently
(`check_replace`): another choice, or another scenario under the same name (two files that both say
`name = "gate"`: the digest of the scenario's tables as written, `scenario_tables_sha256`, differs).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

from swarm_mj.errors import InputError


def topology_name(parents: tuple[int, ...], scenario_parents: tuple[int, ...]) -> str:
    """'file' (the scenario's own parents), 'leader' (all follow UAV1), else the parents joined by '.'."""
    parents = tuple(parents)
    if not parents or parents == tuple(scenario_parents):
        return "file"
    if parents == (0,) + (1,) * (len(parents) - 1):
        return "leader"
    return ".".join(map(str, parents))


def run_choices(prep) -> list[tuple[str, str, str]]:
    """(name, value, default) of each choice of `prep` (a `runner.Prepared`), in folder-name order."""
    dynamics = str(getattr(prep, "dynamics", "rigid"))
    return [
        ("variant", str(prep.planner_config.variant), "engineered"),
        # point-mass dynamics fly no flight controller ("none"): that is their default, not a choice
        ("controller", str(prep.sim.controller_name), "cascade" if dynamics == "rigid" else "none"),
        ("topology", topology_name(prep.parents, prep.scenario.swarm.parents), "file"),
        ("dynamics", dynamics, "rigid"),
        ("airframe", str(getattr(prep.airframe, "name", "x2")), "x2"),
        ("disturbance", str(getattr(prep, "disturbance", None) or "scenario"), "scenario"),
    ]


def tables_digest(scenario) -> str | None:
    """12 hex digits of the SHA-256 of the scenario's tables as written (`Scenario.source`; comments and
    layout do not count), or None for a scenario built without them."""
    if not isinstance(scenario.source, dict):
        return None
    text = json.dumps(scenario.source, sort_keys=True, default=str, ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def identity(prep) -> dict:
    """What flew: the configuration (scenario, planner, every choice, the scenario's tables digest) and
    the seed (provenance.json's "run")."""
    return {"scenario": prep.scenario.name, "planner": prep.planner_name, "seed": prep.seed} | {
        name: value for name, value, _ in run_choices(prep)} | {"scenario_tables_sha256": tables_digest(prep.scenario)}


def _tag(name: str, value: str) -> str:
    word = re.sub(r"[^A-Za-z0-9_]+", "_", value).strip("_")
    return word if name in ("variant", "controller", "dynamics", "airframe", "disturbance") or word == value \
        else f"{name}_{word}"


def default_out_dir(prep) -> Path:
    """runs/<scenario>-<planner>-<each non-default choice>-seed<N>, e.g. runs/dense_gap-improved-paper-se3-seed0."""
    tags = [_tag(name, value) for name, value, default in run_choices(prep) if value != default]
    return Path("runs") / "-".join([prep.scenario.name, prep.planner_name, *tags, f"seed{prep.seed}"])


def label(prep) -> str:
    """Titles and the video's status line: scenario | planner variant, then every other non-default choice."""
    rest = [f"{name} {value}" if name == "topology" else value
            for name, value, default in run_choices(prep)[1:] if value != default]
    return " | ".join([prep.scenario.name, f"{prep.planner_name} {prep.planner_config.variant}", *rest])


def recorded_identity(out: Path) -> dict | None:
    """The configuration of the run in folder `out` (provenance.json, else metrics.json), or None."""
    for name in ("provenance.json", "metrics.json"):
        try:
            data = json.loads((Path(out) / name).read_text())
        except (OSError, ValueError):
            continue
        rec = data.get("run", {}).get("identity") if name == "provenance.json" else data
        if isinstance(rec, dict):
            return rec
    return None


def check_replace(out: Path, prep, overwrite: bool = False, option: str = "--out", force: str = "--overwrite") -> None:
    """InputError when `out` holds a run of another configuration (unless `overwrite`)."""
    if overwrite:
        return
    old = recorded_identity(out)
    if old is None:
        return
    new = identity(prep)  # another seed of the same configuration is the same configuration
    same = {"seed"}
    if prep.scenario.path and _same_file(prep.scenario.path, Path(out) / "scenario.toml"):
        same.add("scenario_tables_sha256")  # the folder's own scenario.toml re-flown: its tables are the map drawn
    differ = [f"{k} {old[k]} (this run: {new[k]})" for k in new
              if k not in same and k in old and str(old[k]) != str(new[k])]
    if differ:
        raise InputError(f"{out} holds a run of another configuration ({', '.join(differ)}); give another "
                         f"{option} or pass {force} to replace it")


def _same_file(a, b) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False
