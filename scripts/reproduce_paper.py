"""Regenerate docs/RESULTS.md: the paper's Table 2 campaigns, the figures, the tables, in one command.

    python scripts/reproduce_paper.py --jobs 2            # about 5 minutes on 2 free cores

1. `swarm-mj sweep target_behind_obstacle dense_gap --seeds 0-29 --planners traditional,improved
   --variants paper,engineered` into OUT/table2 (240 flights, timed), and the same for random_forest
   into OUT/random_forest (120 flights). Resumable: a rerun skips finished runs (the timings of a
   sweep that flew nothing are kept from the run that flew it).
2. Seed 0 of each variant flown again for figures in the manner of the paper's Figures 12-18
   (docs/figures/*.png, about 40-80 kB each).
3. docs/RESULTS.md: every block between `<!-- BEGIN generated:NAME -->` and `<!-- END ... -->` is
   rewritten (command, machine, versions, timings, tables, figures); the prose around them is kept.

--variants is left out where the planner has no variants (it then flies its default).
4. Unless --no-paper-setting: scripts/paper_setting.py (the paper's setting on point masses, its
   readings, the bridge to the rigid body, the paper and adapted variants on the X2), which rewrites
   its own blocks of docs/RESULTS.md and docs/planner.md.
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

import results_tables as rt  # noqa: E402

from swarm_mj.campaign import summary  # noqa: E402
from swarm_mj.campaign.sweep import load_records, parse_seeds, plan, run_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "RESULTS.md"
FIG_DIR = ROOT / "docs" / "figures"
SWEEPS = {"table2": ["target_behind_obstacle", "dense_gap"], "random_forest": ["random_forest"]}
FIG_DPI = 72


def variants_supported() -> list[str | None]:
    from swarm_mj.run.runner import prepare

    return ["paper", "engineered"] if "variant" in inspect.signature(prepare).parameters else [None]


def run_sweeps(out: Path, seeds: list[int], jobs: int, variants: list[str | None]) -> dict:
    timings_path = out / "timings.json"
    timings = json.loads(timings_path.read_text()) if timings_path.exists() else {}
    for name, scenarios in SWEEPS.items():
        items = plan(scenarios, seeds, ["traditional", "improved"], variants)
        load0, t0 = os.getloadavg()[0], time.perf_counter()
        c = run_sweep(items, out / name, jobs)
        wall = time.perf_counter() - t0
        print(f"{name}: {c['ran']} flown, {c['skipped']} already done, {wall:.0f} s")
        if c["ran"]:
            keys = {it.key for it in items}
            cpu = sum(r.get("cpu_time_s") or 0.0 for r in load_records(out / name / "runs.jsonl") if r["key"] in keys)
            timings[f"{name} ({', '.join(scenarios)})" if name == "table2" else name] = {
                "planned": c["planned"], "ran": c["ran"], "wall_s": wall, "flights_per_min": 60 * c["ran"] / wall,
                "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg()[0], "jobs": jobs}
    out.mkdir(parents=True, exist_ok=True)
    rt.save_json(timings_path, timings)
    return timings


def _fly(scenario: str, planner: str, variant: str | None, seed: int = 0):
    from swarm_mj.run.runner import fly, prepare

    p = prepare(scenario, planner=planner, seed=seed, **({"variant": variant} if variant else {}))
    return p, fly(p)


def make_figures(variants: list[str | None]) -> list[tuple[str, str]]:
    import matplotlib.pyplot as plt

    from swarm_mj.plot import plots

    FIG_DIR.mkdir(parents=True, exist_ok=True)
    made: list[tuple[str, str]] = []

    def save(fig, name: str, caption: str) -> None:
        fig.savefig(FIG_DIR / name, dpi=FIG_DPI)
        plt.close(fig)
        made.append((name, caption))

    save(_map_figure(), "fig15_target_behind_obstacle_maps.png",
         "Figure 15 after the paper: target_behind_obstacle, the wall of each of seeds 0-29 (seed 0 dark)")
    for v in variants:
        tag = v or "default"
        p, r = _fly("dense_gap", "improved", v)
        sc = p.scenario
        t = f"dense_gap, {tag}-improved, seed 0, {r.status}"
        save(plots.trajectory_figure(r.log, obstacles=p.layout.field, start=sc.swarm.start, goal=sc.swarm.goal,
                                     title=f"Fig. 12: swarm path, {t}"), f"{tag}_fig12_dense_gap_paths.png",
             f"Figure 12 after the paper ({t}): the swarm's paths through the corridor")
        save(plots.speed_figure(r.log, title=f"Fig. 13: speeds, {t}"), f"{tag}_fig13_dense_gap_speed.png",
             f"Figure 13 after the paper ({t}): UAV speeds")
        save(plots.distances_figure(r.log, title=f"Fig. 14: inter-UAV distances, {t}"),
             f"{tag}_fig14_dense_gap_distances.png", f"Figure 14 after the paper ({t}): inter-UAV distances")
        for planner, letter in (("traditional", "a"), ("improved", "b")):
            p, r = _fly("target_behind_obstacle", planner, v)
            sc = p.scenario
            t = f"target_behind_obstacle, {tag}-{planner}, seed 0, {r.status}"
            save(plots.trajectory_figure(r.log, obstacles=p.layout.field, start=sc.swarm.start, goal=sc.swarm.goal,
                                         title=f"Fig. 16{letter}: paths, {t}"),
                 f"{tag}_fig16{letter}_target_behind_obstacle_{planner}_paths.png",
                 f"Figure 16{letter} after the paper ({t}): paths")
        save(plots.speed_figure(r.log, title=f"Fig. 17: speeds, {t}"), f"{tag}_fig17_target_behind_obstacle_speed.png",
             f"Figure 17 after the paper ({t}): UAV speeds")
        save(plots.distances_figure(r.log, title=f"Fig. 18: inter-UAV distances, {t}"),
             f"{tag}_fig18_target_behind_obstacle_distances.png", f"Figure 18 after the paper ({t}): inter-UAV distances")
    return made


def _map_figure():
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Polygon

    from swarm_mj.scenario import load_scenario, resolve

    sc = load_scenario("target_behind_obstacle")
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for s in range(29, -1, -1):
        lay = resolve(sc, s)
        w = lay.obstacles[0]
        (cx, cy, _), (hx, hy, _) = w.center, w.size
        corners = np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])
        ax.add_patch(Polygon(corners, closed=True, fc="#9c8f80" if s == 0 else "none",
                             ec="#4d443b" if s == 0 else "#9c8f80", lw=1.2 if s == 0 else 0.6, alpha=1 if s == 0 else 0.7))
        ax.plot(*lay.scenario.swarm.goal[:2], "*", color="gold", mec="black", ms=12 if s == 0 else 6)
        ax.plot(*lay.start_positions[:, :2].T, ".", color="0.4", ms=3)
    ax.set_aspect("equal")
    ax.set_xlim(-3, 42)
    ax.set_ylim(-8, 8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("target_behind_obstacle: walls, starts and goals of seeds 0-29 (seed 0 filled)")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def write_doc(out: Path, timings: dict, figures: list[tuple[str, str]], command: str) -> None:
    blocks = {"environment": rt.environment_block(rt.environment(), command), "timings": rt.timings_block(timings)}
    for name, scenarios in SWEEPS.items():
        recs = load_records(out / name / "runs.jsonl")
        rows = summary.summarise(recs)
        for sc in scenarios:
            blocks[f"table2:{sc}"] = rt.table2_block(rows, sc, with_paper=sc == "target_behind_obstacle")
            blocks[f"extra:{sc}"] = rt.extra_block(rows, sc)
    if figures:
        blocks["figures"] = rt.figures_block(figures)
    text = DOC.read_text() if DOC.exists() else "# Results: the paper's Table 2 in swarm-mj\n"
    DOC.write_text(rt.replace_blocks(text, blocks))
    print(f"wrote {DOC}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-29"))
    ap.add_argument("--out", type=Path, default=Path("runs/paper"), help="sweep folders (default runs/paper)")
    ap.add_argument("--no-figures", action="store_true", help="keep docs/figures as they are")
    ap.add_argument("--no-paper-setting", action="store_true", help="skip scripts/paper_setting.py")
    a = ap.parse_args(argv)
    variants = variants_supported()
    timings = run_sweeps(a.out, a.seeds, a.jobs, variants)
    figures = [] if a.no_figures else make_figures(variants)
    write_doc(a.out, timings, figures, "python scripts/reproduce_paper.py " + " ".join(argv or sys.argv[1:]))
    if not a.no_paper_setting:
        import paper_setting

        paper_setting.main([])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
