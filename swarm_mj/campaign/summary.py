"""Sweep statistics: the paper's Table 2 indices per scenario x planner x variant, with intervals.

`summarise(records)` turns the records of `runs.jsonl` (one per run; see `swarm_mj.campaign.sweep`) into
one row per (scenario, planner, variant). Every index is defined per run in `metrics.json`
(docs/RESULTS.md, "Definitions"); here each becomes a mean, a standard deviation (n - 1) and a 95 %
Student-t interval of the mean over the runs that have it, cut at 0 for the quantities that cannot be
negative (all but the obstacle clearance). Target attainment is a proportion with
its 95 % Clopper-Pearson (exact binomial) interval (`scipy.stats.binomtest`). Runs that raised
(`"error"` records) are counted apart and enter no index.

The paper's path normalisation: a run's leader path length divided by that of the improved
planner's run on the same scenario, variant and seed (improved = 1.0 by construction).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
from scipy import stats

from swarm_mj.names import RunStatus

# (record key, label, unit, reached-only): the continuous indices, in table order
INDICES: tuple[tuple[str, str, str, bool], ...] = (
    ("min_obstacle_clearance_m", "mean of min UAV-obstacle distance", "m", False),
    ("min_inter_uav_distance_flight_m", "mean of min inter-UAV distance, in flight", "m", False),
    ("min_inter_uav_distance_start_m", "min inter-UAV distance of the start layout", "m", False),
    ("path_rel_improved", "effective path length (relative to improved)", "", False),
    ("path_length_ratio", "path length / straight line", "", False),
    ("time_to_goal_s", "average task completion time (reached runs)", "s", True),
    ("contacts", "contacts per run", "", False),
    ("time_below_uav_safe_s", "time below the 1.0 m UAV-UAV safe distance", "s", False),
    ("time_below_obstacle_safe_s", "time below the 0.5 m UAV-obstacle safe distance", "s", False),
    ("tracking_error_rms_m", "controller tracking error RMS", "m", False),
    ("time_to_reform_s", "formation re-form time (runs that broke and re-formed)", "s", False),
    ("reference_jerk_sq_integral_m2ps5", "jerk integral of the reference", "m^2/s^5", False),
    ("rotor_induced_energy_J", "rotor energy (ideal induced)", "J", False),
    ("wall_time_s", "wall time per run", "s", False),
)
STAT_FIELDS = ("mean", "sd", "ci_lo", "ci_hi", "n")
#: The indices that can be negative (a clearance inside an obstacle); every other one is >= 0, and its
#: interval is cut at 0 (the t interval of a mean near 0 with a large spread reaches below it).
SIGNED = {"min_obstacle_clearance_m"}


def variant_label(r: dict) -> str:
    """The record's variant, with its dynamics when they are not the rigid X2 ("paper@point")."""
    v, dyn = r.get("variant") or "default", r.get("dynamics") or "rigid"
    return v if dyn == "rigid" else f"{v}@{dyn}"


def group_key(r: dict) -> tuple[str, str, str, str, str, str]:
    """(scenario, planner, variant, controller, airframe, disturbance level; "scenario": its own tables)."""
    return (r["scenario"], r["planner"], variant_label(r), r.get("controller") or "cascade", r.get("airframe") or "x2",
            r.get("disturbance") or "scenario")


def _leader_path(r: dict) -> float | None:
    p = r.get("path_length_m")
    return float(p[0]) if p else None


def with_relative_paths(records: list[dict]) -> list[dict]:
    """Copies of the successful records with `path_rel_improved` (None where no improved run)."""
    ok = [r for r in records if r.get("status") != "error"]
    def same(r: dict) -> tuple:  # the improved run this one is compared with: same controller and airframe too
        return r["scenario"], variant_label(r), r["seed"], r.get("controller") or "cascade", r.get("airframe") or "x2", \
            r.get("disturbance")

    improved = {same(r): _leader_path(r) for r in ok if r["planner"] == "improved"}
    out = []
    for r in ok:
        base = improved.get(same(r))
        own = _leader_path(r)
        rel = own / base if own is not None and base else None
        out.append(r | {"path_rel_improved": rel})
    return out


def mean_interval(values: list[float], lower: float | None = None) -> dict:
    """mean, sd (n - 1), 95 % Student-t interval of the mean, n; None where undefined. `lower`: the
    quantity's least possible value (0 for a time or a count): the interval is cut there."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    n = len(v)
    if n == 0:
        return {"mean": None, "sd": None, "ci_lo": None, "ci_hi": None, "n": 0}
    mean = float(v.mean())
    if n == 1:
        return {"mean": mean, "sd": None, "ci_lo": None, "ci_hi": None, "n": 1}
    sd = float(v.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    lo = mean - half if lower is None else max(mean - half, lower)
    return {"mean": mean, "sd": sd, "ci_lo": lo, "ci_hi": mean + half, "n": n}


def index_interval(name: str, values: list[float]) -> dict:
    """`mean_interval` of the index `name`: cut at 0 unless it can be negative (SIGNED)."""
    return mean_interval(values, None if name in SIGNED else 0.0)


def proportion_interval(k: int, n: int, method: str = "exact") -> dict:
    """k of n with its 95 % interval: Clopper-Pearson ("exact", the default) or Wilson's score ("wilson")."""
    if n == 0:
        return {"k": 0, "n": 0, "rate": None, "ci_lo": None, "ci_hi": None}
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method=method)
    return {"k": k, "n": n, "rate": k / n, "ci_lo": float(ci.low), "ci_hi": float(ci.high)}


def summarise(records: list[dict]) -> list[dict]:
    """One row per (scenario, planner, variant), sorted; see the module docstring."""
    runs = with_relative_paths(records)
    keys = sorted({group_key(r) for r in records})
    rows = []
    for key in keys:
        mine = [r for r in runs if group_key(r) == key]
        errors = sum(1 for r in records if group_key(r) == key and r.get("status") == "error")
        reached = [r for r in mine if r["status"] == RunStatus.REACHED]
        row: dict = {"scenario": key[0], "planner": key[1], "variant": key[2], "controller": key[3],
                     "airframe": key[4], "disturbance": key[5], "runs": len(mine), "errors": errors}
        att = proportion_interval(len(reached), len(mine))
        row |= {f"attainment_{k}": v for k, v in att.items() if k not in ("n",)}
        row["runs_with_contacts"] = sum(1 for r in mine if r.get("contacts"))
        statuses = sorted({r["status"] for r in mine})
        row["statuses"] = " ".join(f"{s}:{sum(1 for r in mine if r['status'] == s)}" for s in statuses)
        for name, _, _, reached_only in INDICES:
            src = reached if reached_only else mine
            st = index_interval(name, [r.get(name) for r in src])
            row |= {f"{name}_{f}": st[f] for f in STAT_FIELDS}
        rows.append(row)
    return rows


def columns(rows: list[dict]) -> list[str]:
    return list(rows[0]) if rows else []


def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def to_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = columns(rows)
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r[c]) for c in cols])
    return buf.getvalue()


def _fmt(x: float | None, nd: int = 3) -> str:
    if x is None:
        return "-"
    if abs(x) >= 1000:
        return f"{x:.0f}"
    return f"{x:.{nd}g}"


def stat_cell(row: dict, name: str, unit: str = "") -> str:
    """'mean ± sd [lo, hi]' (n if not every run has the index)."""
    m = row[f"{name}_mean"]
    if m is None:
        return "-"
    u = f" {unit}" if unit and unit != "m^2/s^5" else ""
    text = f"{_fmt(m)}{u}"
    if row[f"{name}_sd"] is not None:
        text += f" ± {_fmt(row[f'{name}_sd'], 2)} [{_fmt(row[f'{name}_ci_lo'])}, {_fmt(row[f'{name}_ci_hi'])}]"
    if row[f"{name}_n"] != row["runs"]:
        text += f" (n={row[f'{name}_n']})"
    return text


def attainment_cell(row: dict) -> str:
    if row["attainment_rate"] is None:
        return "-"
    return (f"{row['attainment_k']}/{row['runs']} = {100 * row['attainment_rate']:.0f} % "
            f"[{100 * row['attainment_ci_lo']:.1f}, {100 * row['attainment_ci_hi']:.1f}]")


def to_markdown(rows: list[dict]) -> str:
    """One table per scenario: indices down, planner x variant across."""
    out = ["Cells: mean ± sd [95 % interval of the mean]; attainment k/n [95 % Clopper-Pearson].", ""]
    for sc in sorted({r["scenario"] for r in rows}):
        mine = [r for r in rows if r["scenario"] == sc]
        varied = [k for k in ("controller", "airframe", "disturbance") if len({r[k] for r in mine}) > 1]  # named where varied
        heads = [f"{r['variant']}-{r['planner']}" + "".join(f" ({r[k]})" for k in varied) for r in mine]
        out += [f"### {sc}", "", "| index | " + " | ".join(heads) + " |", "|---|" + "---|" * len(heads)]
        out.append("| runs (errors) | " + " | ".join(f"{r['runs']} ({r['errors']})" for r in mine) + " |")
        out.append("| target attainment rate | " + " | ".join(attainment_cell(r) for r in mine) + " |")
        for name, label, unit, _ in INDICES:
            out.append(f"| {label}{f' ({unit})' if unit == 'm^2/s^5' else ''} | "
                       + " | ".join(stat_cell(r, name, unit) for r in mine) + " |")
        out.append("| runs with contacts | " + " | ".join(f"{r['runs_with_contacts']}/{r['runs']}" for r in mine) + " |")
        out.append("| statuses | " + " | ".join(r["statuses"] for r in mine) + " |")
        out.append("")
    return "\n".join(out)


def write_summary(records: list[dict], out_dir: Path) -> list[dict]:
    """summary.csv and summary.md in out_dir (each written whole, then renamed); returns the rows."""
    rows = summarise(records)
    for name, text in (("summary.csv", to_csv(rows)), ("summary.md", to_markdown(rows))):
        tmp = out_dir / f".{name}.tmp"
        tmp.write_text(text)
        tmp.replace(out_dir / name)
    return rows
