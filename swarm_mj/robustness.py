"""The robustness table: every planner under every disturbance level (`swarm-mj sweep --disturbances ...`).

`write_robustness(records, out_dir)` writes DIR/robustness.md (per scenario: planner x level rows
with attainment and its 95 % Clopper-Pearson interval, runs with contacts, least obstacle clearance,
least inter-UAV separation in flight and completion time, means with 95 % t intervals) and
DIR/robustness.png (attainment against disturbance level, one panel per scenario). The statistics
are swarm_mj.summary's.
"""

from __future__ import annotations

from pathlib import Path

from swarm_mj.disturbances import LEVEL_NAMES
from swarm_mj.summary import mean_interval, proportion_interval


def label(r: dict) -> str:
    """planner label: variant-planner (the default/engineered variant unnamed; ORCA has none)."""
    v = r.get("variant") or "default"
    return r["planner"] if v in ("default", "engineered") else f"{v}-{r['planner']}"


def rows(records: list[dict]) -> list[dict]:
    ok = [r for r in records if r.get("status") != "error"]
    keys = sorted({(r["scenario"], label(r)) for r in ok})
    out = []
    for sc, lab in keys:
        for lvl in LEVEL_NAMES:
            mine = [r for r in ok if r["scenario"] == sc and label(r) == lab and r.get("disturbance") == lvl]
            if not mine:
                continue
            reached = [r for r in mine if r["status"] == "reached"]
            row = {"scenario": sc, "planner": lab, "level": lvl, "runs": len(mine),
                   "attainment": proportion_interval(len(reached), len(mine)),
                   "contact_runs": sum(1 for r in mine if r.get("contacts")),
                   "errors": sum(1 for r in records if r.get("status") == "error" and r["scenario"] == sc
                                 and label(r) == lab and r.get("disturbance") == lvl)}
            for name in ("min_obstacle_clearance_m", "min_inter_uav_distance_flight_m"):
                row[name] = mean_interval([r.get(name) for r in mine])
            row["time_to_goal_s"] = mean_interval([r.get("time_to_goal_s") for r in reached])
            out.append(row)
    return out


def _stat(st: dict, nd: int = 2) -> str:
    if st["mean"] is None:
        return "-"
    if st["ci_lo"] is None:
        return f"{st['mean']:.{nd}f}"
    return f"{st['mean']:.{nd}f} [{st['ci_lo']:.{nd}f}, {st['ci_hi']:.{nd}f}]"


def to_markdown(table: list[dict]) -> str:
    out = ["Attainment k/n [95 % Clopper-Pearson]; other cells mean [95 % t interval of the mean]; completion "
           "time over reached runs; clearance and separation are each run's least value in flight.", ""]
    for sc in sorted({r["scenario"] for r in table}):
        out += [f"### {sc}", "", "| planner | disturbance | attainment | runs with contacts | min clearance (m) | "
                "min separation (m) | completion time (s) |", "|---|---|---|---|---|---|---|"]
        for r in (r for r in table if r["scenario"] == sc):
            a = r["attainment"]
            att = f"{a['k']}/{r['runs']} = {100 * a['rate']:.0f} % [{100 * a['ci_lo']:.0f}, {100 * a['ci_hi']:.0f}]"
            err = f" ({r['errors']} errors)" if r["errors"] else ""
            out.append(f"| {r['planner']} | {r['level']} | {att}{err} | {r['contact_runs']}/{r['runs']} | "
                       f"{_stat(r['min_obstacle_clearance_m'])} | {_stat(r['min_inter_uav_distance_flight_m'])} | "
                       f"{_stat(r['time_to_goal_s'], 1)} |")
        out.append("")
    return "\n".join(out)


def plot(table: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = sorted({r["scenario"] for r in table})
    fig, axes = plt.subplots(1, len(scenarios), figsize=(4.6 * len(scenarios), 4.2), squeeze=False, sharey=True)
    labels = sorted({r["planner"] for r in table})
    styles = ["-o", "--s", "-.^", ":v", "-D", "--x", "-.P", ":*", "-h", "--d", "-.<", ":>"]
    for ax, sc in zip(axes[0], scenarios):
        for k, lab in enumerate(labels):
            mine = [r for r in table if r["scenario"] == sc and r["planner"] == lab]
            if not mine:
                continue
            x = [LEVEL_NAMES.index(r["level"]) + (k - len(labels) / 2) * 0.025 for r in mine]
            y = [100 * r["attainment"]["rate"] for r in mine]
            lo = [y_ - 100 * r["attainment"]["ci_lo"] for y_, r in zip(y, mine)]
            hi = [100 * r["attainment"]["ci_hi"] - y_ for y_, r in zip(y, mine)]
            ax.errorbar(x, y, yerr=[lo, hi], fmt=styles[k % len(styles)], capsize=2, lw=1.2, ms=4, label=lab)
        ax.set_xticks(range(len(LEVEL_NAMES)), LEVEL_NAMES)
        ax.set_title(sc, fontsize=10)
        ax.set_xlabel("disturbance level")
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("target attainment (%), 95 % interval")
    axes[0][-1].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_robustness(records: list[dict], out_dir: Path) -> list[dict]:
    table = rows(records)
    (out_dir / "robustness.md").write_text(to_markdown(table))
    if table:
        plot(table, out_dir / "robustness.png")
    return table
