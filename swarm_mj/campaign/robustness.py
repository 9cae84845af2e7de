"""The robustness table: every planner under every disturbance level (`swarm-mj sweep --disturbances ...`).

`write_robustness(records, out_dir)` writes DIR/robustness.md (per scenario: planner x level rows
with attainment and its 95 % Wilson score interval, runs with contacts, least obstacle clearance,
least inter-UAV separation in flight, completion time and, with the CBF filter, the time its command
was changed, means with 95 % t intervals) and
DIR/robustness.png (attainment against disturbance level, one panel per scenario). The statistics
are swarm_mj.campaign.summary's.
"""

from __future__ import annotations

from pathlib import Path

from swarm_mj.loop.disturbances import LEVEL_NAMES, LEVELS
from swarm_mj.campaign.summary import index_interval, proportion_interval
from swarm_mj.names import RunStatus


def label(r: dict) -> str:
    """planner label: variant-planner[+filter] (ORCA and plug-ins without variants: the planner's name)."""
    v = r.get("variant") or "default"
    return r["planner"] if v == "default" else f"{v}-{r['planner']}"


ORDER = ("paper-traditional", "adapted-traditional", "engineered-traditional", "paper-improved", "adapted-improved",
         "engineered-improved", "orca")  # the table's order of planners (others after them, by name)


def order_key(lab: str) -> tuple:
    base, _, flt = lab.partition("+")
    return (ORDER.index(base) if base in ORDER else len(ORDER), base, flt)


def rows(records: list[dict]) -> list[dict]:
    ok = [r for r in records if r.get("status") != "error"]
    keys = sorted({(r["scenario"], label(r)) for r in ok}, key=lambda k: (k[0], order_key(k[1])))
    out = []
    for sc, lab in keys:
        for lvl in LEVEL_NAMES:
            mine = [r for r in ok if r["scenario"] == sc and label(r) == lab and r.get("disturbance") == lvl]
            if not mine:
                continue
            reached = [r for r in mine if r["status"] == RunStatus.REACHED]
            row = {"scenario": sc, "planner": lab, "level": lvl, "runs": len(mine),
                   "attainment": proportion_interval(len(reached), len(mine), "wilson"),
                   "contact_runs": sum(1 for r in mine if r.get("contacts")),
                   "errors": sum(1 for r in records if r.get("status") == "error" and r["scenario"] == sc
                                 and label(r) == lab and r.get("disturbance") == lvl)}
            for name in ("min_obstacle_clearance_m", "min_inter_uav_distance_flight_m"):
                row[name] = index_interval(name, [r.get(name) for r in mine])
            row["time_to_goal_s"] = index_interval("time_to_goal_s", [r.get("time_to_goal_s") for r in reached])
            row["cbf_time_on_barrier_s"] = index_interval("cbf_time_on_barrier_s",
                                                         [r.get("cbf_time_on_barrier_s") for r in mine])
            out.append(row)
    return out


def _stat(st: dict, nd: int = 2) -> str:
    if st["mean"] is None:
        return "-"
    if st["ci_lo"] is None:
        return f"{st['mean']:.{nd}f}"
    return f"{st['mean']:.{nd}f} [{st['ci_lo']:.{nd}f}, {st['ci_hi']:.{nd}f}]"


def to_markdown(table: list[dict]) -> str:
    out = ["Attainment k/n [95 % Wilson score interval]; other cells mean [95 % t interval of the mean]; completion "
           "time over reached runs; clearance and separation are each run's least value in flight.", ""]
    for sc in sorted({r["scenario"] for r in table}):
        out += [f"### {sc}", "", "| planner | disturbance | attainment | runs with contacts | min clearance (m) | "
                "min separation (m) | completion time (s) | time on the barrier (s) |", "|---|---|---|---|---|---|---|---|"]
        for r in (r for r in table if r["scenario"] == sc):
            a = r["attainment"]
            att = f"{a['k']}/{r['runs']} = {100 * a['rate']:.0f} % [{100 * a['ci_lo']:.0f}, {100 * a['ci_hi']:.0f}]"
            err = f" ({r['errors']} errors)" if r["errors"] else ""
            out.append(f"| {r['planner']} | {r['level']} | {att}{err} | {r['contact_runs']}/{r['runs']} | "
                       f"{_stat(r['min_obstacle_clearance_m'])} | {_stat(r['min_inter_uav_distance_flight_m'])} | "
                       f"{_stat(r['time_to_goal_s'], 1)} | {_stat(r['cbf_time_on_barrier_s'], 1)} |")
        out.append("")
    return "\n".join(out)


def plot(table: list[dict], path: Path) -> None:
    """Attainment against disturbance level: one column per scenario, one row per safety filter."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = sorted({r["scenario"] for r in table})
    filters = sorted({r["planner"].partition("+")[2] or "none" for r in table}, key=lambda f: f != "none")
    bases = sorted({r["planner"].partition("+")[0] for r in table}, key=order_key)
    levels = [lv for lv in LEVEL_NAMES if any(r["level"] == lv for r in table)]
    fig, axes = plt.subplots(len(filters), len(scenarios), figsize=(4.4 * len(scenarios), 3.4 * len(filters)),
                             squeeze=False, sharex=True, sharey=True)
    styles = ["-o", "--s", "-.^", ":v", "-D", "--x", "-.P", ":*", "-h", "--d"]
    for row, flt in enumerate(filters):
        for ax, sc in zip(axes[row], scenarios):
            for k, base in enumerate(bases):
                name = base if flt == "none" else f"{base}+{flt}"
                mine = [r for r in table if r["scenario"] == sc and r["planner"] == name]
                if not mine:
                    continue
                x = [levels.index(r["level"]) + (k - (len(bases) - 1) / 2) * 0.06 for r in mine]
                y = [100 * r["attainment"]["rate"] for r in mine]
                err = [[y_ - 100 * r["attainment"]["ci_lo"] for y_, r in zip(y, mine)],
                       [100 * r["attainment"]["ci_hi"] - y_ for y_, r in zip(y, mine)]]
                ax.errorbar(x, y, yerr=err, fmt=styles[k % len(styles)], color=f"C{k}", capsize=2, lw=1.2, ms=4,
                            elinewidth=0.6, label=base)
            ax.set_xticks(range(len(levels)), [strength_label(lv) for lv in levels])
            ax.set_title(f"{sc}" + ("" if flt == "none" else f", with {flt}"), fontsize=10)
            ax.set_ylim(-5, 105)
            ax.grid(alpha=0.3)
        axes[row][0].set_ylabel("attainment (%), 95 % Wilson")
    for ax in axes[-1]:
        ax.set_xlabel("disturbance level (Dryden σ_u at 2 m)")
    axes[0][-1].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def strength_label(level: str) -> str:
    """A level's tick label with its strength: the Dryden σ_u at the shipped scenarios' 2 m height."""
    turb = LEVELS[level].get("turbulence")
    if turb is None:
        return level
    from swarm_mj.loop.dryden import low_altitude

    return f"{level}\n{low_altitude(turb.intensity, 2.0).sigma[0]:.1f} m/s"


def write_robustness(records: list[dict], out_dir: Path) -> list[dict]:
    table = rows(records)
    (out_dir / "robustness.md").write_text(to_markdown(table))
    if table:
        plot(table, out_dir / "robustness.png")
    return table


def main(argv: list[str] | None = None) -> int:
    """python -m swarm_mj.campaign.robustness DIR: rewrite DIR/robustness.md and .png from DIR/runs.jsonl."""
    import sys

    from swarm_mj.campaign.sweep import load_records

    out = Path((argv if argv is not None else sys.argv[1:])[0])
    write_robustness(load_records(out / "runs.jsonl"), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
