"""The scaling plot of `swarm-mj bench --plot`: real-time factor and planner cost against swarm size and obstacles."""

from __future__ import annotations

from pathlib import Path


def scaling_plot(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), dpi=90)
    for ax, key, xkey, xlabel in ((axes[0], "scaling_uavs", "n_uav", "UAVs (grid, 20 columns)"),
                                  (axes[1], "scaling_obstacles", "n_obstacles", "obstacles (5 UAVs, V)")):
        rows = report.get(key) or []
        if not rows:
            ax.set_visible(False)
            continue
        x = [r[xkey] for r in rows]
        ax.loglog(x, [r["raw_realtime_factor"] for r in rows], "o-", label="raw mj_step")
        ax.loglog(x, [r["full_realtime_factor"] for r in rows], "s-", label="full closed loop")
        ax.loglog(x, [r["full_realtime_factor"] / max(r["ratio_full_to_raw"], 1e-9) * r["no_planner_ratio_to_raw"]
                      for r in rows], "^--", label="loop without planner")
        ax.axhline(1.0, color="0.6", lw=0.8)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("x real time")
        ax.grid(True, which="both", alpha=0.3)
        tw = ax.twinx()
        tw.loglog(x, [r["planner_us_per_tick"] for r in rows], "d:", color="tab:red", label="planner us/tick")
        tw.set_ylabel("planner us per tick", color="tab:red")
        ax.legend(fontsize=7, loc="lower left")
    m = report.get("machine", {})
    fig.suptitle(f"swarm-mj bench, {m.get('date_utc', '?')} UTC: one process, {m.get('cpus', '?')} CPUs, "
                 f"1-minute load average {m.get('load_avg_1min', float('nan')):.1f}", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
