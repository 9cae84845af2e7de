"""scenario.toml in a run folder: the scenario as flown, so that the folder re-flies itself.

    swarm-mj run RUN/scenario.toml --seed N      # the identical flight (its header names any other option)

Written from the scenario's own tables and keys (`Scenario.source`) with everything a seed or an
option decided put in place: the `[randomize]` draw applied (obstacles, start, goal, wind as drawn),
the random field written out as explicit `[[obstacles]]` (in their order, so they keep their names),
the seed, the duration, the planner kind, its parameters with any overrides, and the topology. The
start jitter stays a key: it is drawn from the seed's own stream, the same again. Choices that are no
scenario key (the variant, the controller, ...) are named in the header's command line.
"""

from __future__ import annotations

import copy
import json
import math
import re

from swarm_mj.shapes import ObstacleSpec, shape_of


def obstacle_table(o: ObstacleSpec) -> dict:
    """The [[obstacles]] table of one spec (its shape's, swarm_mj.shapes)."""
    return shape_of(o).table(o)


def resolved_tables(layout, *, duration_s: float, planner_kind: str, planner_params: dict,
                    parents: tuple[int, ...] = (), airframe: str = "x2") -> dict:
    """The scenario tables of `layout` (a `scenario.Layout`: one seed's map) flown with these options."""
    sc = layout.scenario  # this seed's map
    data = copy.deepcopy(sc.source) if isinstance(sc.source, dict) else {"name": sc.name}
    data.pop("randomize", None)
    data.pop("random_obstacles", None)
    data["seed"] = layout.seed
    data["duration_s"] = float(duration_s)
    explicit = {o.name for o in sc.obstacles}
    drawn = list(sc.obstacles) + [o for o in layout.obstacles if o.name not in explicit]
    data["obstacles"] = [obstacle_table(o) for o in drawn]
    swarm = data.setdefault("swarm", {})
    swarm["start"], swarm["goal"] = list(sc.swarm.start), list(sc.swarm.goal)
    if parents:
        swarm["parents"] = list(parents)
    if any(sc.wind_mps) or "environment" in data:
        data.setdefault("environment", {})["wind_mps"] = list(sc.wind_mps)
    data["planner"] = {"kind": planner_kind} | {k: v for k, v in planner_params.items() if k != "kind"}
    if airframe != "x2" or "airframe" in data:  # [airframe] model as flown (--airframe included)
        data["airframe"] = {"model": airframe}
    return data


def tables_of(prep) -> dict:
    """`resolved_tables` of a prepared run (`runner.Prepared`)."""
    return resolved_tables(prep.layout, duration_s=prep.duration_s, planner_kind=prep.planner_kind,
                           planner_params=prep.planner_params, parents=prep.parents, airframe=prep.airframe_model)


def scenario_text(prep, refly: list[str] | str) -> str:
    """The TOML text of `tables_of(prep)` under a header naming how it flew: the command that flies
    it again, or (a str) why no command line does."""
    head = ["# The scenario as flown (swarm_mj.run.resolved): the seed's map drawn, every option applied."]
    if isinstance(refly, str):
        head += [f"# No command line re-flies this run: {refly}.", ""]
    else:
        head += ["# Re-fly the identical run with:", "#   " + " ".join(refly), ""]
    return "\n".join(head) + dumps(tables_of(prep))


# -- a small TOML writer (the standard library reads TOML but does not write it) ---------------------
def toml_value(v, ascii_only: bool = False) -> str:
    """One TOML value (arrays and tables inline); floats as the shortest text that reads back the same."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=ascii_only)  # JSON's escapes are TOML basic-string escapes
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x, ascii_only) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {toml_value(x, ascii_only)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps(data: dict, prefix: str = "") -> str:
    """`data` as TOML: plain keys first, then [tables] and [[arrays of tables]], nested as given."""
    lines = [f"{_key(k)} = {toml_value(v)}" for k, v in data.items()
             if not isinstance(v, dict) and not _is_table_array(v)]
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in data.items():
        name = f"{prefix}{_key(k)}"
        if isinstance(v, dict):
            out += f"\n[{name}]\n" + dumps(v, name + ".")
        elif _is_table_array(v):
            for item in v:
                out += f"\n[[{name}]]\n" + dumps(item, name + ".")
    return out
