"""Closed-loop speed, measured in one process so the ratios are fair on a shared, noisy machine.

    python scripts/bench_loop.py [--scenario open_field] [--repeat 3] [--out bench/loop.json]

Rows (best of --repeat, each on the same compiled model):
  raw mj_step         physics only, rotors at hover thrust, contacts on
  controller only     cascaded controller at 500/250/100 Hz + physics, a fixed hover setpoint
  full closed loop    planner (50 Hz) + controller + physics + contact checks + logging: a real run
The real-time factor is simulated seconds per wall second. The controller's cost per step and the
planner's per tick are the differences between the rows.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from controllers.flight.trajectories import StepReference  # noqa: E402
from swarm_mj.runner import fly, prepare  # noqa: E402
from swarm_mj.sim import PHYSICS_HZ  # noqa: E402


def raw_steps(model: mujoco.MjModel, hover: float, n_steps: int) -> float:
    data = mujoco.MjData(model)
    data.ctrl[:] = hover
    data.act[:] = hover
    mujoco.mj_forward(model, data)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return n_steps / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="open_field")
    ap.add_argument("--planner", default="improved")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("bench/loop.json"))
    args = ap.parse_args(argv)

    rows: dict[str, dict] = {}
    best = {"raw": 0.0, "ctrl": 0.0, "full": 0.0}
    full_info = {}
    for _ in range(args.repeat):
        p = prepare(args.scenario, planner=args.planner, seed=0)
        hover = p.airframe.vehicle.hover_thrust
        n = p.scenario.swarm.n_uav
        best["raw"] = max(best["raw"], raw_steps(p.model, hover, 5 * PHYSICS_HZ))

        starts = p.layout.start_positions
        p.sim.reset(starts, p.layout.heading)
        ref = StepReference(starts, starts, p.layout.heading)
        r = p.sim.run(ref, 5.0)
        best["ctrl"] = max(best["ctrl"], r.steps / r.wall_time_s)

        p = prepare(args.scenario, planner=args.planner, seed=0)
        r = fly(p)
        rate = r.steps / r.wall_time_s
        if rate > best["full"]:
            best["full"] = rate
            full_info = {"status": r.status, "sim_time_s": round(r.sim_time_s, 3), "wall_time_s": round(r.wall_time_s, 3)}

    # Costs per physics step, from the differences of the three loops (no isolated micro-benchmark:
    # a controller ticked on a frozen state winds up and takes its saturation path, which it never
    # does in flight).
    us = {k: 1e6 / v for k, v in best.items()}
    ctrl_us = us["ctrl"] - us["raw"]
    planner_us = (us["full"] - us["ctrl"]) * (PHYSICS_HZ // 50)  # per planner tick (50 Hz)

    for name, key in (("raw mj_step", "raw"), ("controller only", "ctrl"), ("full closed loop", "full")):
        rows[name] = {"steps_per_s": round(best[key]), "realtime_factor": round(best[key] / PHYSICS_HZ, 1)}
    out = {
        "scenario": args.scenario, "planner": args.planner, "n_uav": n, "physics_hz": PHYSICS_HZ,
        "rows": rows, "physics_us_per_step": round(us["raw"], 1), "controller_us_per_step": round(ctrl_us, 1),
        "planner_and_in_flight_extras_us_per_planner_tick": round(planner_us, 1),
        "full_run": full_info,
        "ratio_full_to_raw": round(best["full"] / best["raw"], 3),
        "python": sys.version.split()[0], "mujoco": mujoco.__version__, "cpus": os.cpu_count(),
    }
    print(f"{args.scenario} ({n} UAVs, {args.planner}), best of {args.repeat}, one process")
    print(f"{'loop':<20}{'steps/s':>10}{'x real time':>14}")
    for name, row in rows.items():
        print(f"{name:<20}{row['steps_per_s']:>10}{row['realtime_factor']:>14}")
    print(f"per step: physics {us['raw']:.1f} us, controller {ctrl_us:.1f} us (500 Hz); "
          f"planner + in-flight extras (saturation handling, checks, logging) {planner_us:.0f} us per planner tick")
    print(f"full loop / raw physics: {out['ratio_full_to_raw']:.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
