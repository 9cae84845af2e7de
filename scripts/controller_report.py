"""Print the controller's flight-test numbers (hover, steps, yaw, tracking, recovery, saturation).

    python scripts/controller_report.py [--controller cascade|se3] [--airframe x2|crazyflie2|FILE.toml]
                                        [--out bench/controller-<controller>[-<airframe>].json]

The same tests for every airframe, at its own scale: the line is flown at 6 m/s or the airframe's
cruise-speed cap ([flight] cruise_speed_max_mps) when lower; the rest as they are.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from swarm_mj import flight_tests as ft  # noqa: E402
from swarm_mj.model.airframe import airframe_named, shipped_airframes  # noqa: E402
from swarm_mj.loop.arena import arena_simulation  # noqa: E402
from swarm_mj.loop.sim import BUILT_IN_CONTROLLERS  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", choices=BUILT_IN_CONTROLLERS, default="cascade")
    ap.add_argument("--airframe", default="x2", help=f"a shipped airframe ({', '.join(shipped_airframes())}) or a "
                    "parameter file (default x2)")
    ap.add_argument("--out", type=Path, help="JSON file (default bench/controller-<controller>.json, "
                    "bench/controller-<controller>-<airframe>.json for another airframe)")
    ap.add_argument("--physics", default="as_built", help="a world physics variant to compare (docs/PERFORMANCE.md): "
                    "as_built, static_contype0, no_drag, euler, euler_no_drag")
    args = ap.parse_args(argv)
    frame = airframe_named(args.airframe)
    sim = arena_simulation([ft.P0], controller=args.controller, airframe=frame)
    if args.physics != "as_built":
        from swarm_mj.benchmark.bench_cases import physics_variant  # the model is changed in place: same Simulation

        v = physics_variant(sim.model, args.physics)
        sim.model.opt.integrator, sim.model.opt.density, sim.model.opt.viscosity = v.opt.integrator, v.opt.density, v.opt.viscosity
        sim.model.geom_contype[:] = v.geom_contype
    rep = report(sim, frame)
    for name, row in rep.items():
        cells = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items())
        print(f"{name:<22} {cells}")
    tag = "" if frame.name == "x2" else f"-{frame.name}"
    out = args.out or Path(f"bench/controller-{args.controller}{tag}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rep, indent=2) + "\n")
    return 0


def line_speed(frame) -> float:
    """The line test's speed: 6 m/s, or the airframe's cruise-speed cap when lower."""
    return min(6.0, frame.cruise_speed_max_mps or 6.0)


def report(sim, frame) -> dict:
    """Every flight test on `sim` (one UAV of airframe `frame` at ft.P0), by name."""
    rep: dict = {"hover": ft.hover(sim)}
    for axis, name in enumerate("xyz"):
        rep[f"step_{name}"] = ft.position_step(sim, axis).as_dict()
    rep["step_yaw_90"] = ft.yaw_step(sim, np.pi / 2).as_dict()
    rep["step_yaw_-90"] = ft.yaw_step(sim, -np.pi / 2).as_dict()
    v = line_speed(frame)
    rep[f"line_{v:g}mps"] = ft.line(sim, speed=v)
    rep["circle_r3_3mps"] = ft.circle(sim)
    rep["recovery_45deg_2rads"] = ft.recovery(sim)
    rep["saturation"] = ft.saturation(sim)[0]
    rep["rotor_fault_70pct"] = ft.rotor_fault(sim, efficiency=0.7)
    rep["rotor_fault_50pct"] = ft.rotor_fault(sim, efficiency=0.5)
    return rep


if __name__ == "__main__":
    sys.exit(main())
