"""`swarm-mj sweep`: every scenario x planner x variant x dynamics x controller x airframe x seed, in
parallel, resumable.

    swarm-mj sweep target_behind_obstacle dense_gap --seeds 0-29 --planners traditional,improved \
        --variants paper,engineered --jobs 2 --out runs/sweep

Each run is one `WorkItem` (plain, picklable data) flown by `run_item` in a worker: a local process
pool by default (`concurrent.futures`, spawned interpreters, `--jobs` of them), or a Dask cluster
with `--scheduler ADDRESS` (`--scheduler local` starts a `LocalCluster`; `pip install
'swarm-mj[cluster]'`; start workers with `--preload swarm_mj.campaign.executors`, `executors.dask_setup`). Only the parent process writes: one JSON line per finished run, appended to
DIR/runs.jsonl, flushed and fsynced as each run finishes, so Ctrl-C or a crash loses no finished
run, and a rerun with the same DIR skips every key already there. A run that raises is recorded
with its error (`"status": "error"`) and the sweep goes on. At the end (also after Ctrl-C) the
statistics of everything recorded go to DIR/summary.csv and DIR/summary.md (`swarm_mj.campaign.summary`).
On a remote cluster every worker needs the same swarm-mj installed, and scenario files at the same
paths (shipped scenarios are found by name).
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from swarm_mj.cli_args import out_path
from swarm_mj.errors import InputError
from swarm_mj.campaign.sweep_state import (RecordFile, code_version, load_records, parse_seeds, read_config,  # noqa: F401
                                  refuse_stale, scenario_hash, stale)
from swarm_mj.names import RunStatus

PLANNERS = ("traditional", "improved")


@dataclass(frozen=True)
class WorkItem:
    """One flight: what a worker needs, nothing else (picklable, the same in any process)."""

    scenario: str  # a shipped scenario's name or a path to a .toml (as given)
    scenario_name: str  # the scenario's `name` (the record's key)
    planner: str
    variant: str | None  # None: the planner's default (prepare() is called without it)
    seed: int
    duration_s: float | None = None
    controller: str | None = None  # None: the scenario's (cascade unless its [controller] says)
    dynamics: str = "rigid"  # "rigid" or a point model (swarm_mj.loop.point)
    airframe: str | None = None  # None: the scenario's [airframe] model (x2 unless it says)
    scenario_sha256: str = ""  # the content hash of the scenario file this item flies (`scenario_hash`)
    code_version: str = ""  # the simulator's version that plans it (`code_version`)
    safety: str = "none"  # --safety: "none" or "cbf" (swarm_mj.campaign.baselines)
    disturbance: str | None = None  # --disturbances: a level of swarm_mj.loop.disturbances.LEVELS; None: the scenario's

    @property
    def key(self) -> str:
        tail = "" if self.dynamics == "rigid" else f"|{self.dynamics}"  # rigid keys as before: old sweeps resume
        tail += "" if self.controller is None else f"|{self.controller}"  # so do sweeps without --controllers
        tail += "" if self.airframe is None else f"|{self.airframe}"  # ... and without --airframes
        tail += ("" if self.safety == "none" else f"|{self.safety}") + \
            ("" if self.disturbance is None else f"|{self.disturbance}")
        return f"{self.scenario_name}|{self.planner}|{self.variant or 'default'}|{self.seed}{tail}"


def run_item(item: WorkItem) -> dict:
    """Fly one item; its metrics as a record. Any exception becomes an error record (never raised)."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports MuJoCo
    # no second compiling process per campaign worker (tick_warm.py): the workers share the cores already
    os.environ.setdefault("SWARM_MJ_JIT_HELPER", "0")
    head = record_head(item)
    cpu0 = time.process_time()
    try:
        from swarm_mj.run.runner import fly, metrics_of, prepare

        if item.scenario_sha256 and scenario_hash(item.scenario) != item.scenario_sha256:
            raise InputError(f"{item.scenario} changed since the sweep was planned (its content hash differs); "
                             "not flown")
        kwargs = {"variant": item.variant} if item.variant is not None else {}
        if item.safety != "none":
            kwargs["safety"] = item.safety
        if item.disturbance is not None:
            kwargs["disturbance"] = item.disturbance
        p = prepare(item.scenario, planner=item.planner, seed=item.seed, duration_s=item.duration_s,
                    controller=item.controller, dynamics=item.dynamics, airframe=item.airframe, **kwargs)
        m = metrics_of(p, fly(p))
        # CPU seconds of this run in its worker: the work, whatever else loads the machine
        return m | head | {"error": None, "cpu_time_s": round(time.process_time() - cpu0, 3)}
    except Exception as e:  # noqa: BLE001 - a failing run is data; the sweep goes on
        tb = traceback.format_exception(type(e), e, e.__traceback__)
        return error_record(item, e, "".join(tb[-3:]))


def record_head(item: WorkItem) -> dict:
    head = {"key": item.key, "scenario": item.scenario_name,
            "planner": item.planner + ("" if item.safety == "none" else f"+{item.safety}"),
            "variant": item.variant or "default", "seed": item.seed, "dynamics": item.dynamics,
            "scenario_sha256": item.scenario_sha256, "code_version": item.code_version}
    head |= {} if item.controller is None else {"controller": item.controller}
    head |= {} if item.disturbance is None else {"disturbance": item.disturbance}
    return head if item.airframe is None else head | {"airframe": item.airframe}


def error_record(item: WorkItem, e: BaseException, tb: str = "") -> dict:
    """The record of a run that raised (or whose worker kept dying): it enters no index."""
    return record_head(item) | {"status": "error", "error": f"{type(e).__name__}: {e}", "traceback": tb}


# ---------------------------------------------------------------------------------------------
# Planning the sweep
def _names(text: str) -> list[str]:
    return [v.strip() for v in text.split(",") if v.strip()]


def plan(scenarios: list[str], seeds: list[int], planners: list[str], variants: list[str | None],
         duration_s: float | None = None, dynamics: list[str] | None = None,
         controllers: list[str | None] | None = None, airframes: list[str | None] | None = None,
         safeties: list[str] = ("none",), disturbances: list[str | None] = (None,)) -> list[WorkItem]:
    """Every combination, validated (InputError before anything runs), seed-major order.

    planners, controllers: built-in names, installed plug-ins' names or package.module:Name
    (`swarm_mj.plugins`); controllers None: the scenario's (cascade unless its [controller] says).
    airframes: shipped airframes' names or parameter files; None: the scenario's [airframe] model.
    safeties: "none", "cbf"; disturbances: levels of swarm_mj.loop.disturbances (None: the scenario's own
    tables). A baseline planner (ORCA) has no variants: it is flown once per combination of the others."""
    from swarm_mj.campaign.baselines import BASELINES, check_safety
    from swarm_mj.loop.disturbances import LEVEL_NAMES
    from swarm_mj.run.runner import prepare
    from swarm_mj.scenario import load_scenario

    if not planners:
        raise InputError(f"--planners: empty (expected a list such as {','.join(PLANNERS)})")
    controllers = controllers or [None]
    if any(c is not None and not c for c in controllers) or len(set(controllers)) != len(controllers):
        raise InputError(f"--controllers: expected distinct names such as cascade,se3, got {controllers}")
    airframes = airframes or [None]
    if any(a is not None and not a for a in airframes) or len(set(airframes)) != len(airframes):
        raise InputError(f"--airframes: expected distinct names such as x2,crazyflie2, got {airframes}")
    for sf in safeties:
        check_safety(sf)
    bad = [d for d in disturbances if d is not None and d not in LEVEL_NAMES]
    if bad:
        raise InputError(f"--disturbances: unknown {bad} (expected a list of {', '.join(LEVEL_NAMES)})")
    param = inspect.signature(prepare).parameters.get("variant")
    if any(v is not None for v in variants) and param is None:
        raise InputError("--variants: this version of swarm-mj has no planner variants (leave --variants out)")
    if variants == [None] and param is not None:  # name the default variant in every record
        from swarm_mj.controllers.planning.planner_config import PlannerConfig

        variants = [param.default if isinstance(param.default, str) else PlannerConfig.__dataclass_fields__["variant"].default]
    dynamics = dynamics or ["rigid"]
    pinned = _pinned_variants(planners, param is not None)
    planners = list(pinned)

    def variants_of(pl: str) -> list[str | None]:
        return variants[:1] if pl in BASELINES else ([pinned[pl]] if pinned[pl] else variants)

    loaded = [(ref, load_scenario(ref)) for ref in scenarios]
    for ref, sc in loaded:  # one cheap prepare per combination: bad input fails here, exit 2
        for pl in planners:
            for v in variants_of(pl):
                for dy in dynamics:
                    for c in controllers:
                        for af in airframes:
                            try:
                                prepare(sc, planner=pl, seed=seeds[0], duration_s=duration_s, dynamics=dy,
                                        controller=c, airframe=af, arg_names=("--planners", "--controllers"),
                                        **({"variant": v} if v is not None else {}))
                            except InputError as e:
                                if af is not None and str(e).startswith("--airframe "):
                                    raise InputError("--airframes " + str(e)[len("--airframe "):]) from None
                                raise
    version = code_version()
    shas = {str(ref): scenario_hash(str(ref)) for ref, _ in loaded}
    return [WorkItem(str(ref), sc.name, pl, None if pl in BASELINES else v, s, duration_s, c, dy, af, shas[str(ref)],
                     version, sf, d)
            for s in seeds for ref, sc in loaded for dy in dynamics for d in disturbances for sf in safeties
            for pl in planners for v in variants_of(pl) for c in controllers for af in airframes]


def _pinned_variants(planners: list[str], has_variants: bool) -> dict[str, str | None]:
    """--planners entries NAME or NAME@VARIANT (that planner flown in that variant only, whatever
    --variants says): {name: variant or None}, in the given order."""
    from swarm_mj.controllers.planning.planner_config import VARIANTS
    from swarm_mj.campaign.baselines import BASELINES

    out: dict[str, str | None] = {}
    for entry in planners:
        name, at, var = entry.partition("@")
        if at and (not has_variants or var not in VARIANTS or name in BASELINES):
            why = ("this planner has no variants" if name in BASELINES or not has_variants
                   else f"expected one of {', '.join(VARIANTS)}")
            raise InputError(f"--planners: {entry!r}: {why} (NAME or NAME@VARIANT, e.g. traditional@paper)")
        if name in out:
            raise InputError(f"--planners: {name!r} given twice")
        out[name] = var or None
    return out


# ---------------------------------------------------------------------------------------------
# Running it
def run_sweep(items: list[WorkItem], out: Path, jobs: int, scheduler: str | None = None,
              progress: bool = True, after_record: Callable[[dict], None] | None = None,
              refly_stale: bool = False) -> dict:
    """Fly every item not yet in out/runs.jsonl; returns counts. KeyboardInterrupt propagates
    after the finished runs are on disk and the summary is written. Records of another scenario file
    or code version (swarm_mj/campaign/sweep_state.py) are refused (InputError, nothing written), or flown
    again with `refly_stale`.

    after_record(record) is called in this process after each record is on disk (tests use it to
    act at a known point of a sweep)."""
    from swarm_mj.campaign import executors
    from swarm_mj.campaign.summary import write_summary

    runs_path = out / "runs.jsonl"
    old = load_records(runs_path)
    bad = stale(old, items)
    if bad and not refly_stale:
        raise refuse_stale(out, bad)
    out.mkdir(parents=True, exist_ok=True)
    done = {r["key"] for r in old} - {r["key"] for r, _ in bad}
    todo = [it for it in items if it.key not in done]
    counts = {"planned": len(items), "skipped": len(items) - len(todo), "ran": 0, "errors": 0, "not_reached": 0}
    bar = _bar(len(todo), progress)
    records = RecordFile(runs_path)

    def emit(rec: dict) -> None:
        if rec["key"] in done:  # a rescheduled duplicate (worker lost after it finished): once only
            return
        records.append(rec)
        done.add(rec["key"])
        counts["ran"] += 1
        if rec["status"] == "error":
            counts["errors"] += 1
            bar.write(f"  error {rec['key']}: {rec['error']}")
        elif rec["status"] != RunStatus.REACHED:
            counts["not_reached"] += 1
        bar.set_postfix(not_reached=counts["not_reached"], errors=counts["errors"], refresh=False)
        bar.update(1)
        if after_record is not None:
            after_record(rec)

    try:
        if todo:
            if scheduler:
                executors.run_dask(todo, scheduler, jobs, emit)
            else:
                executors.run_local(todo, jobs, emit)
    finally:
        bar.close()
        records.close()
        current = {it.key: (it.scenario_sha256, it.code_version) for it in items}
        counts["rows"] = len(write_summary([r for r in load_records(runs_path) if current.get(r["key"]) == (
            r.get("scenario_sha256"), r.get("code_version"))], out))
    return counts


def _bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="run", desc="sweep", file=sys.stderr, disable=not enabled or total == 0,
                dynamic_ncols=True)


# ---------------------------------------------------------------------------------------------
# Command line (registered by swarm_mj.cli)
EXAMPLES = """examples:
  swarm-mj sweep target_behind_obstacle --seeds 0-29 --out runs/tbo
  swarm-mj sweep target_behind_obstacle dense_gap --seeds 0-29 --planners traditional,improved \\
      --variants paper,engineered --jobs 2 --out runs/table2
  swarm-mj sweep random_forest --seeds 0-99 --scheduler tcp://10.0.0.5:8786 --out runs/rf
  swarm-mj sweep dense_gap --seeds 0-9 --planners improved --controllers cascade,se3 --out runs/ctl
  swarm-mj sweep dense_gap u_trap --seeds 0-4 --planners improved --airframes x2,crazyflie2 --out runs/af
Rerun the same command to resume: runs already in DIR/runs.jsonl are skipped.
"""


def add_parser(sub) -> None:
    s = sub.add_parser("sweep", help="fly every scenario x planner x variant x seed; statistics with intervals",
                       description="Fly every combination in parallel, one JSON line per finished run in "
                                   "DIR/runs.jsonl (resumable), statistics in DIR/summary.csv and DIR/summary.md.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario files or shipped scenario names")
    s.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-29"), help="e.g. 0-29 or 0,3,7 (default 0-29)")
    s.add_argument("--planners", type=_names, default=list(PLANNERS),
                   help="comma list of planner names: built in, installed plug-ins (swarm-mj list) or "
                        "package.module:Name (default traditional,improved); NAME@VARIANT flies that planner "
                        "in that variant only (e.g. traditional@paper beside --variants paper,adapted,engineered)")
    s.add_argument("--controllers", type=_names, default=None,
                   help="comma list of flight controllers to vary, e.g. cascade,se3 or package.module:Name "
                        "(default: each scenario's, cascade unless its [controller] says)")
    s.add_argument("--airframes", type=_names, default=None,
                   help="comma list of airframes to vary: x2, crazyflie2 or parameter files (.toml) "
                        "(default: each scenario's [airframe] model, x2 unless it says)")
    s.add_argument("--variants", type=_names, default=None,
                   help="comma list of planner variants, e.g. paper,engineered (default: the planner's default)")
    s.add_argument("--dynamics", type=_names, default=["rigid"],
                   help="comma list: rigid (default), point (the paper's point masses), point-accel, point-lag")
    s.add_argument("--safety", type=_names, default=["none"],
                   help="comma list of safety filters, e.g. none,cbf (default none; docs/baselines.md)")
    s.add_argument("--disturbances", type=_names, default=None,
                   help="comma list of disturbance levels none,light,moderate,severe (default: each scenario's own "
                   "tables); writes DIR/robustness.md and robustness.png as well")
    s.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    s.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster at ADDRESS (e.g. tcp://host:8786), or 'local' for a LocalCluster of --jobs workers")
    s.add_argument("--duration", type=float, default=None, help="simulated-time limit per run, s (default: each scenario's)")
    s.add_argument("--out", type=out_path, required=True, metavar="DIR", help="output folder (runs.jsonl, summary.csv, summary.md)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--refly-stale", action="store_true",
                   help="fly again the runs in DIR flown from another scenario file or code version (default: refuse)")


def main(args: argparse.Namespace) -> int:
    from swarm_mj.campaign import executors

    from swarm_mj.run.rundir import check_output_dir

    if args.jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {args.jobs}")
    check_output_dir(args.out, "--out", staged=False)  # a file, /proc, a read-only mount: exit 2 now
    _check_config(args.out, args.duration)
    old = load_records(args.out / "runs.jsonl")  # damage is refused before anything flies
    items = plan(args.scenarios, args.seeds, args.planners, args.variants or [None], args.duration, args.dynamics,
                 args.controllers, args.airframes, args.safety, args.disturbances or [None])
    bad = stale(old, items)
    if bad and not args.refly_stale:
        raise refuse_stale(args.out, bad)
    if args.scheduler:
        executors.check_scheduler(args.scheduler)
    from swarm_mj.run.provenance import write_sweep_recipe

    try:  # a folder the probe passed can still fail here (a symlink loop, a full disk): one line
        _write_config(args.out, args.duration)
        write_sweep_recipe(args.out, args.scenarios, getattr(args, "argv", None),
                           {"seeds": args.seeds, "planners": args.planners, "variants": args.variants,
                            "duration_s": args.duration})
    except OSError as e:
        raise InputError(f"--out {args.out}: cannot write the sweep's state: {e.strerror or e}") from None
    try:
        c = run_sweep(items, args.out, args.jobs, args.scheduler, progress=not args.quiet,
                      after_record=_hold_hook(os.environ.get(HOLD_ENV)), refly_stale=args.refly_stale)
    except KeyboardInterrupt:
        print(f"swarm-mj: interrupted; finished runs are in {args.out / 'runs.jsonl'} (rerun to resume)", file=sys.stderr)
        return 130
    except executors.SweepAborted as e:
        print(f"swarm-mj: {e}", file=sys.stderr)
        return 1
    if args.disturbances:
        from swarm_mj.campaign.robustness import write_robustness

        write_robustness(load_records(args.out / "runs.jsonl"), args.out)
    if not args.quiet:
        print(f"{c['ran']} runs flown, {c['skipped']} already done, {c['not_reached']} not reached, "
              f"{c['errors']} errors; wrote {args.out / 'summary.md'} and summary.csv")
    return 1 if c["errors"] else 0


HOLD_ENV = "SWARM_MJ_SWEEP_HOLD_AFTER"  # test hook: after N records, stop taking results and wait for a signal


def _hold_hook(value: str | None) -> Callable[[dict], None] | None:
    if not value:
        return None
    count = [0]

    def hold(_rec: dict) -> None:
        count[0] += 1
        if count[0] >= int(value):
            while True:  # until Ctrl-C / kill: a deterministic "part-way" for tests/test_sweep.py
                time.sleep(0.5)

    return hold


def _check_config(out: Path, duration: float | None) -> None:
    cfg = read_config(out)
    if cfg is not None:
        old = cfg.get("duration_s")
        if old != duration:
            raise InputError(f"--out {out} holds a sweep flown with --duration {old}; this one asks {duration} "
                             "(use another --out, or the same --duration to resume)")


def _write_config(out: Path, duration: float | None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(json.dumps({"duration_s": duration}) + "\n")
