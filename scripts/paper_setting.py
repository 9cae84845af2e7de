"""The paper in its own setting, each reading of its text, the bridge to the rigid body, the adapted variant.

    python scripts/paper_setting.py            # everything; ~15 min on the shared 2-core machine
    python scripts/paper_setting.py --parts setting,readings   # the point-mass parts only (~1 min)

Parts (each writes generated blocks of docs/RESULTS.md or docs/planner.md; its flights are cached in
OUT/*.jsonl, so a rerun only re-renders):

- ``setting``: paper-improved and paper-traditional on first-order point masses (`--dynamics point`),
  30 randomised maps of each paper scenario (= `swarm-mj sweep ... --variants paper --dynamics point`),
  the Table 2 indices with intervals beside the paper's; the speed profile after its Figure 17;
- ``readings``: every reading of the printed text (planner_config keys), point masses,
  target_behind_obstacle, 30 maps, improved (docs/planner.md section 10);
- ``bridge``: the paper's improved method on (a) first-order points, (b) second-order points with the
  X2's tilt/thrust limits, (c) + the reference slew, (d) + motor lag, (e) the rigid X2, at cruise
  6, 4, 3, 2 m/s, `--bridge-seeds` maps each (target_behind_obstacle); a table and a plot;
- ``rigid``: the paper variant (the same reading) on the rigid X2, 30 maps of each paper scenario;
- ``changes``: the adapted variant with each of its changes removed, rigid X2 (docs/planner.md section 10);
- ``adapted``: the adapted variant and the traditional planner with the same changes on the rigid X2,
  30 maps of each paper scenario (= `swarm-mj sweep ... --variants adapted`).

The flights run in this process, one after the other (a 2-core machine shared with other work).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

import results_tables as rt  # noqa: E402

from swarm_mj.campaign import summary  # noqa: E402
from swarm_mj.campaign.sweep import load_records, parse_seeds  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS, PLANNER_MD, FIG_DIR = ROOT / "docs" / "RESULTS.md", ROOT / "docs" / "planner.md", ROOT / "docs" / "figures"
SCENARIOS = ("target_behind_obstacle", "dense_gap", "random_forest")
# (label, [planner] overrides over the paper variant): every reading of the printed text
READINGS = (
    ("paper variant (force law, escape placement, adds, fixed cap, no slew, 0.01 s)", {}),
    ("VT law: potential (F_vir = phi d)", {"vt_law": "potential"}),
    ("VT placement: nearest free point", {"vt_placement": "nearest"}),
    ("potential law + nearest placement (the earlier reading)", {"vt_law": "potential", "vt_placement": "nearest"}),
    ("VT replaces the attraction", {"vt_mode": "replace"}),
    ("VT distance 10 m (escape placement)", {"vt_distance": 10.0}),
    ("repulsion cap tied to speed (identical at 6 m/s)", {"rep_cap_mode": "speed"}),
    ("reference slew 3.5 m/s^2", {"reference_slew": True}),
    ("planner step 0.02 s", {"planner_dt": 0.02}),
    ("attraction limited (saturated at the cruise force)", {"attraction_saturation": True}),
)
# the readings that matter on the other two paper scenarios
READINGS_OTHER = (
    ("paper variant", {}),
    ("attraction limited (saturated at the cruise force)", {"attraction_saturation": True}),
)
# (label, dynamics, [planner] overrides over the paper variant): one physical element at a time
BRIDGE = (
    ("(a) first-order point", "point", {}),
    ("(b) second-order point, X2 tilt/thrust limits", "point-accel", {}),
    ("(c) (b) + reference slew", "point-accel", {"reference_slew": True}),
    ("(d) (c) + motor lag", "point-lag", {"reference_slew": True}),
    ("(e) rigid X2 (cascade)", "rigid", {"reference_slew": True}),
)
SPEEDS = (6.0, 4.0, 3.0, 2.0)
FLOWN = [0]  # flights flown by this process (the others came from the cache)
# (label, scenario, [planner] overrides over the adapted variant): each change of the adapted variant removed
CHANGES = (
    ("adapted", "target_behind_obstacle", {}),
    ("- governor (= paper + reference slew)", "target_behind_obstacle", {"governor": False}),
    ("- reference slew (governor only)", "target_behind_obstacle", {"reference_slew": False}),
    ("- low-passed feed-forward (accel_ff_tau = 0: the slew's raw acceleration)", "target_behind_obstacle",
     {"accel_ff_tau": 0.0}),
    ("adapted", "random_forest", {}),
    ("- the governor's pair term (governor_pair_hold = 0)", "random_forest", {"governor_pair_hold": 0.0}),
    ("- low-passed feed-forward (accel_ff_tau = 0: the slew's raw acceleration)", "random_forest",
     {"accel_ff_tau": 0.0}),
    ("adapted", "dense_gap", {}),
    ("- the governor's pair term (governor_pair_hold = 0)", "dense_gap", {"governor_pair_hold": 0.0}),
)


def fly_set(path: Path, tag: str, scenario: str, planner: str, variant: str, dynamics: str, seeds, params: dict,
            cruise: float | None = None) -> list[dict]:
    """Metrics of each seed (cached by tag and seed in the jsonl at `path`)."""
    from swarm_mj.run.runner import fly, metrics_of, prepare
    from swarm_mj.scenario import load_scenario

    cache = {(r["tag"], r["seed"]): r for r in load_records(path)}
    sc = load_scenario(scenario)
    if cruise is not None:
        sc = dataclasses.replace(sc, swarm=dataclasses.replace(sc.swarm, cruise_speed_mps=cruise))
    out = []
    with path.open("a") as fh:
        for s in seeds:
            if (tag, s) not in cache:
                p = prepare(sc, planner=planner, variant=variant, seed=s, dynamics=dynamics, planner_params=params)
                m = metrics_of(p, fly(p)) | {"tag": tag, "key": f"{tag}|{s}"}
                FLOWN[0] += 1
                fh.write(json.dumps(m) + "\n")
                fh.flush()
                cache[(tag, s)] = m
            out.append(cache[(tag, s)])
    return out


def cells(ms: list[dict]) -> dict[str, str]:
    """Table 2 cells of a set of runs: attainment k/n [CI]; mean ± sd [CI] of the distances and time."""
    k = sum(m["status"] == "reached" for m in ms)
    att = summary.proportion_interval(k, len(ms))
    out = {"attainment": f"{k}/{len(ms)} [{100 * att['ci_lo']:.0f}, {100 * att['ci_hi']:.0f} %]"}
    for key, only in (("min_obstacle_clearance_m", False), ("min_inter_uav_distance_flight_m", False),
                      ("time_to_goal_s", True)):
        st = summary.mean_interval([m[key] for m in ms if not only or m["status"] == "reached"])
        out[key] = "-" if st["mean"] is None else (
            f"{st['mean']:.3g}" + ("" if st["sd"] is None else f" ± {st['sd']:.2g} [{st['ci_lo']:.3g}, {st['ci_hi']:.3g}]"))
    out["collisions"] = str(sum(m["status"] == "collision" for m in ms))
    out["vt"] = str(sum(m["virtual_target_events"] > 0 for m in ms))
    out["tip"] = str(sum((m.get("time_within_rotor_radius_s") or 0.0) > 0.0 for m in ms))
    return out


def row(label: str, c: dict[str, str]) -> str:
    return (f"| {label} | {c['attainment']} | {c['collisions']} | {c['min_obstacle_clearance_m']} | "
            f"{c['min_inter_uav_distance_flight_m']} | {c['time_to_goal_s']} | {c['vt']} | {c['tip']} |")


HEAD = ("| configuration | reached [95 % CI] | collisions | min obstacle distance (m) | min inter-UAV distance "
        "in flight (m) | completion time (s) | runs with a VT | runs within the rotor radius |\n"
        "|---|---|---|---|---|---|---|---|")


def campaign(out: Path, name: str, seeds, variant: str, dynamics: str, seeds_other=None) -> list[dict]:
    """Both planners on the three paper scenarios, in this process (numba's cache loads once; a sweep's
    spawned workers would each load it again). The records are sweep records (summary.summarise)."""
    t0 = time.perf_counter()
    recs = []
    for sc in SCENARIOS:
        for pl in ("improved", "traditional"):
            mine = seeds if sc == SCENARIOS[0] or seeds_other is None else seeds_other
            recs += fly_set(out / f"{name}.jsonl", f"{sc}|{pl}|{variant}|{dynamics}", sc, pl, variant, dynamics, mine, {})
    print(f"{name}: {len(recs)} flights, {time.perf_counter() - t0:.0f} s", flush=True)
    return recs


def part_setting(out: Path, seeds) -> dict[str, str]:
    rows = summary.summarise(campaign(out, "setting", seeds, "paper", "point"))
    blocks = {f"setting:{sc}": rt.table2_block(rows, sc, with_paper=sc == "target_behind_obstacle")
              for sc in SCENARIOS}
    blocks["setting:figure"] = speed_figure()
    return blocks


def speed_figure() -> str:
    """The speeds of seed 0 (paper-improved, point masses) beside the paper's Figure 17."""
    import matplotlib.pyplot as plt

    from swarm_mj.plot import plots
    from swarm_mj.run.runner import fly, prepare

    p = prepare("target_behind_obstacle", planner="improved", variant="paper", seed=0, dynamics="point")
    r = fly(p)
    fig = plots.speed_figure(r.log, title=f"after Fig. 17: paper-improved, point masses, seed 0, "
                                          f"{r.status} at {r.time_to_goal_s:.1f} s")
    FIG_DIR.mkdir(parents=True, exist_ok=True)
    name = "point_fig17_target_behind_obstacle_speed.png"
    fig.savefig(FIG_DIR / name, dpi=72)
    plt.close(fig)
    return f"![speeds, paper-improved on point masses, seed 0](figures/{name})"


def part_readings(out: Path, seeds) -> dict[str, str]:
    lines = [HEAD]
    for label, params in READINGS:
        ms = fly_set(out / "readings.jsonl", label, SCENARIOS[0], "improved", "paper", "point", seeds, params)
        lines.append(row(label, cells(ms)))
    ms = fly_set(out / "readings.jsonl", "traditional", SCENARIOS[0], "traditional", "paper", "point", seeds, {})
    lines.append(row("paper traditional (for comparison)", cells(ms)))
    other = [HEAD]
    for sc in SCENARIOS[1:]:
        for label, params in READINGS_OTHER:
            ms = fly_set(out / "readings.jsonl", f"{sc}|{label}", sc, "improved", "paper", "point", seeds, params)
            other.append(row(f"{sc}: {label}", cells(ms)))
    return {"readings": "\n".join(lines), "readings:other": "\n".join(other)}


def part_bridge(out: Path, seeds) -> dict[str, str]:
    import matplotlib.pyplot as plt

    heads = " | ".join(f"{v:g} m/s" for v in SPEEDS)
    lines = [f"| element | {heads} |", "|---|" + "---|" * len(SPEEDS)]
    reached: dict[str, list[float]] = {}
    for label, dyn, params in BRIDGE:
        cols = []
        for v in SPEEDS:
            ms = fly_set(out / "bridge.jsonl", f"{label}@{v}", SCENARIOS[0], "improved", "paper", dyn, seeds, params, v)
            c = cells(ms)
            k = sum(m["status"] == "reached" for m in ms)
            reached.setdefault(label, []).append(k / len(ms))
            clear = c["min_obstacle_clearance_m"].split(" ")[0]
            cols.append(f"{k}/{len(ms)} reached, {c['collisions']} coll., {clear} m, VT {c['vt']}")
        lines.append(f"| {label} | " + " | ".join(cols) + " |")
    fig, ax = plt.subplots(figsize=(8.5, 3.6))
    for label, ys in reached.items():
        ax.plot(SPEEDS, [100 * y for y in ys], "o-", label=label)
    ax.set_xlabel("cruise speed (m/s)")
    ax.set_ylabel("reached (%)")
    ax.set_ylim(-5, 105)
    ax.set_title(f"paper-improved, target_behind_obstacle, {len(seeds)} maps per point", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    FIG_DIR.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG_DIR / "bridge_point_to_rigid.png", dpi=72)
    plt.close(fig)
    return {"bridge": "\n".join(lines) + "\n\n![reached vs cruise speed, one element at a time]"
                                       "(figures/bridge_point_to_rigid.png)"}


def part_rigid(out: Path, seeds, variant: str, seeds_other) -> dict[str, str]:
    """`variant` on the rigid X2: the headline table and the Table 2 blocks per scenario (`seeds` of
    target_behind_obstacle, `seeds_other` of the others)."""
    recs = campaign(out, variant, seeds, variant, "rigid", seeds_other)
    rows = summary.summarise(recs)
    lines = [HEAD]
    for sc in SCENARIOS:
        for pl in ("improved", "traditional"):
            ms = [r for r in recs if r["scenario"] == sc and r["planner"] == pl and r.get("status") != "error"]
            if ms:
                lines.append(row(f"{sc}, {variant}-{pl}", cells(ms)))
    return {variant: "\n".join(lines)} | {f"{variant}:{sc}": rt.table2_block(rows, sc, with_paper=sc == SCENARIOS[0])
                                          for sc in SCENARIOS}


def part_changes(out: Path, seeds) -> dict[str, str]:
    lines = [HEAD]
    for label, sc, params in CHANGES:
        ms = fly_set(out / "changes.jsonl", f"{sc}|{label}", sc, "improved", "adapted", "rigid", seeds, params)
        lines.append(row(f"{sc}: {label}", cells(ms)))
    return {"changes": "\n".join(lines)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parts", default="setting,readings,bridge,rigid,adapted,changes")
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-29"))
    ap.add_argument("--rigid-other-seeds", type=parse_seeds, default=parse_seeds("0-9"),
                    help="maps of dense_gap and random_forest in the rigid parts (default 0-9: a shared 2-core machine)")
    ap.add_argument("--changes-seeds", type=parse_seeds, default=parse_seeds("0-4"))
    ap.add_argument("--bridge-seeds", type=parse_seeds, default=parse_seeds("0-9"))
    ap.add_argument("--out", type=Path, default=Path("runs/paper_setting"))
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    parts = [p.strip() for p in a.parts.split(",") if p.strip()]
    command = "python scripts/paper_setting.py " + " ".join(argv if argv is not None else sys.argv[1:])
    env = rt.environment_block(rt.environment(), command)
    res: dict[str, str] = {}
    plan_blocks: dict[str, str] = {}
    for part in parts:
        t0, flown0 = time.perf_counter(), FLOWN[0]
        if part == "setting":
            res |= part_setting(a.out, a.seeds)
        elif part == "readings":
            plan_blocks |= part_readings(a.out, a.seeds)
        elif part == "bridge":
            res |= part_bridge(a.out, a.bridge_seeds)
        elif part == "changes":
            plan_blocks |= part_changes(a.out, a.changes_seeds)
        elif part in ("adapted", "rigid"):
            res |= part_rigid(a.out, a.seeds, "adapted" if part == "adapted" else "paper", a.rigid_other_seeds)
        else:
            raise SystemExit(f"--parts: unknown part {part!r} (setting, readings, bridge, rigid, adapted, changes)")
        res[f"env:{part}"] = env + (f"\n- this part: {time.perf_counter() - t0:.0f} s of wall time, "
                                    f"{FLOWN[0] - flown0} flights flown (any others read from {a.out})")
        print(f"{part}: {time.perf_counter() - t0:.0f} s", flush=True)
    for part in ("readings", "changes"):
        if part in parts:
            plan_blocks[f"env:{part}"] = res.pop(f"env:{part}")
    if plan_blocks:
        PLANNER_MD.write_text(rt.replace_blocks(PLANNER_MD.read_text(), plan_blocks))
    RESULTS.write_text(rt.replace_blocks(RESULTS.read_text(), res))
    print(f"wrote {RESULTS}" + (f" and {PLANNER_MD}" if plan_blocks else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
