"""Plant realistic bugs one at a time in a scratch copy of the repository; report which fast test catches each.

    python scripts/plant_bugs.py                 # every bug, prints a table
    python scripts/plant_bugs.py --only contacts-zero speed-check-off

Each bug is one textual edit (it must match exactly once, or the script says the code moved). The
copy is the tracked files of this worktree; the tests run there with `-m "not slow" -x` on the
files listed for the bug (the ones meant to catch it; a bug they miss is reported as missed).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# name -> (file, old text, new text, test files that should catch it)
BUGS: dict[str, tuple[str, str, str, tuple[str, ...]]] = {
    "min-distance-first-pair": (
        "swarm_mj/run/metrics.py", "inter = float(pair_distances(pos).min())", "inter = float(pair_distances(pos)[:, 0].min())",
        ("tests/test_metrics_exact.py",)),
    "contacts-zero": (
        "swarm_mj/run/metrics.py", '"contacts": len(contacts),', '"contacts": 0,', ("tests/test_metrics_exact.py",)),
    "speed-check-off": (
        "swarm_mj/loop/health.py", "if speed.max() > MAX_SPEED_MPS:", "if False:", ("tests/test_loop_rates.py",)),
    "altitude-check-off": (
        "swarm_mj/loop/health.py", "if pos[:, 2].max() > MAX_ALTITUDE_M:", "if False:", ("tests/test_loop_rates.py",)),
    "speed-check-off-compiled": (
        "swarm_mj/loop/engine.py", "vel[i, 2] * vel[i, 2]) > max_speed:", "vel[i, 2] * vel[i, 2]) > 1e300:",
        ("tests/test_loop_rates.py",)),
    "altitude-check-off-compiled": (
        "swarm_mj/loop/engine.py", "if pos[i, 2] > max_alt:", "if pos[i, 2] > 1e300:", ("tests/test_loop_rates.py",)),
    "sphere-radius-unchecked": (
        "swarm_mj/shapes/sphere.py",
        'radius = r.number(r.get(t, prefix, "radius", missing), f"{prefix}.radius", positive=True)',
        'radius = float(r.get(t, prefix, "radius", missing))',
        ("tests/test_robust_input.py",)),
    "box-size-unchecked": (
        "swarm_mj/shapes/box.py",
        'size = r.vector(r.get(t, prefix, "size", missing), f"{prefix}.size", 3, positive=True)',
        'size = tuple(float(v) for v in r.get(t, prefix, "size", missing))',
        ("tests/test_robust_input.py",)),
    "cylinder-height-unchecked": (
        "swarm_mj/shapes/cylinder.py",
        'height = r.number(r.get(t, prefix, "height", missing), f"{prefix}.height", positive=True)',
        'height = float(r.get(t, prefix, "height", missing))',
        ("tests/test_robust_input.py",)),
    "attitude-every-step": (
        "controllers/flight/cascade.py", "self.att_every = rates.rate_hz // rates.attitude_hz", "self.att_every = 1",
        ("tests/test_loop_rates.py",)),
    "position-every-step": (
        "controllers/flight/cascade.py", "self.pos_every = rates.rate_hz // rates.position_hz", "self.pos_every = 1",
        ("tests/test_loop_rates.py",)),
    "planner-every-step": (
        "swarm_mj/loop/sim.py", 'self.plan_every = rates.steps("planner")', "self.plan_every = 1",
        ("tests/test_loop_rates.py",)),
    "range-entry-missing": (
        "swarm_mj/limits.py", '    "swarm.cruise_speed_mps": Range(', '    "swarm.cruise_speed_mps_": Range(',
        ("tests/test_robust_input.py",)),
    "nesting-uncaught": (
        "swarm_mj/scenario/load.py", "    except RecursionError:\n        raise too_deep(path) from None\n    except UnicodeDecodeError",
        "    except UnicodeDecodeError", ("tests/test_robust_input.py",)),
    "placement-bound-off": (
        "swarm_mj/scenario/placement.py", "if spec.count > fits:", "if False:", ("tests/test_robust_input.py",)),
    "tolerance-vs-distance-off": (
        "swarm_mj/scenario/geometry.py", "if sw.goal_tolerance_m >= distance:", "if False:", ("tests/test_robust_input.py",)),
    "ceiling-check-off": (
        "swarm_mj/scenario/geometry.py", "if slot[2] > MAX_ALTITUDE_M - CEILING_MARGIN_M:", "if False:",
        ("tests/test_robust_input.py",)),
    "output-checked-late": (
        "swarm_mj/cli.py", '    runner.check_output_dir(out, "--out")\n', "", ("tests/test_robust_output.py",)),
    "stale-stages-kept": (
        "swarm_mj/run/rundir.py", "    remove_stale_stages(out.parent)\n", "", ("tests/test_robust_output.py",)),
    "dm-control-renderer-on": (
        "swarm_mj/video/gl.py", 'os.environ["MUJOCO_GL"] = "disabled"', "pass", ("tests/test_robust_gl.py",)),
    "enospc-uncaught": (
        "swarm_mj/cli.py", "command=getattr(args, \"argv\", None))\n    except OSError as e:",
        "command=getattr(args, \"argv\", None))\n    except ZeroDivisionError as e:",
        ("tests/test_robust_output.py",)),
    "encoder-in-our-group": (
        "swarm_mj/video/encode.py", "start_new_session=True", "start_new_session=False", ("tests/test_robust_signals.py",)),
    "encoder-outlives-parent": (
        "swarm_mj/video/encode.py", "preexec_fn=lambda: _die_with_parent(parent)", "preexec_fn=None",
        ("tests/test_robust_signals.py",)),
    # issue 22: what the second pass of the adversarial user found
    "se3-gyro-sign": (
        "controllers/flight/se3.py", "M += cross(w, self._J * w, self._jw)", "M -= cross(w, self._J * w, self._jw)",
        ("tests/test_se3_torque.py",)),
    "resume-reflies": (
        "swarm_mj/campaign/sweep.py", 'done = {r["key"] for r in old} - {r["key"] for r, _ in bad}', "done = set()",
        ("tests/test_sweep_state.py",)),
    "stale-records-mixed": (
        "swarm_mj/campaign/sweep_state.py", "        it = by_key.get(r[\"key\"])\n        if it is None:",
        "        it = None\n        if it is None:", ("tests/test_sweep_state.py",)),
    "memory-budget-off": (
        "controllers/planning/budget.py", "    if sum(b.bytes for b in buffers) <= budget:", "    if True:",
        ("tests/test_robust_memory.py",)),
    "route-grid-whole-field": (
        "controllers/planning/route.py", "    margin = corridor_margin(start, goal, params.pad)\n",
        "    margin = 1e9\n", ("tests/test_robust_memory.py",)),
    "seed-map-unchecked": (
        "swarm_mj/scenario/randomize.py", "        check_geometry(Reader(scenario.path), drawn)", "        pass",
        ("tests/test_robust_memory.py",)),
    "setpoints-unchecked": (
        "swarm_mj/loop/checked.py", "            bad = _finite_array(getattr(sp, field), (self.n, width) if width else (self.n,))",
        "            bad = ''", ("tests/test_robust_preflight.py",)),
    "interval-below-zero": (
        "swarm_mj/campaign/summary.py", "    lo = mean - half if lower is None else max(mean - half, lower)", "    lo = mean - half",
        ("tests/test_robust_preflight.py",)),
    "contacts-per-point": (
        "swarm_mj/loop/health.py", "            if key in now:  # MuJoCo gives", "            if False:  # MuJoCo gives",
        ("tests/test_contacts_once.py",)),
    "contact-reason-last": (
        "swarm_mj/loop/sim.py", "c = ep.contacts[0]  # the first event", "c = ep.contacts[-1]  # the first event",
        ("tests/test_contacts_once.py",)),
    "video-size-unchecked": (
        "swarm_mj/video/annotate.py", "    if w % 2 or h % 2:", "    if False:", ("tests/test_robust_preflight.py",)),
}


def _copy(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for f in files:
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)


def plant(name: str, scratch: Path) -> tuple[str, str, float]:
    file, old, new, tests = BUGS[name]
    path = scratch / file
    text = path.read_text()
    if text.count(old) != 1:
        return "code moved", f"{file}: the text to replace occurs {text.count(old)} times", 0.0
    path.write_text(text.replace(old, new))
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(scratch), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-m", "not slow", "-p", "no:cacheprovider", *tests],
                       cwd=scratch, env=env, capture_output=True, text=True)
    path.write_text(text)
    failed = [ln.split(" ")[1] for ln in r.stdout.splitlines() if ln.startswith("FAILED ")]
    if r.returncode == 0:
        return "MISSED", "all fast tests pass", time.perf_counter() - t0
    return "caught", failed[0] if failed else r.stdout.strip().splitlines()[-1], time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", choices=sorted(BUGS), help="plant only these")
    args = ap.parse_args()
    names = args.only or list(BUGS)
    with tempfile.TemporaryDirectory(prefix="plant-") as tmp:
        scratch = Path(tmp)
        _copy(scratch)
        print(f"| bug | planted in | outcome | first failing fast test | s |\n|---|---|---|---|---|")
        missed = 0
        for name in names:
            outcome, detail, secs = plant(name, scratch)
            missed += outcome != "caught"
            print(f"| {name} | `{BUGS[name][0]}` | {outcome} | `{detail}` | {secs:.0f} |", flush=True)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
