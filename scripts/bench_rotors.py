"""Raw physics cost of the scaled worlds with MuJoCo's rotor actuators and without them (the rotor
wrench through xfrc_applied, `swarm_mj.loop.rotors`), interleaved in one process, best of --repeat rounds.

    python scripts/bench_rotors.py [--uavs 5,20,50,100] [--repeat 5]

The worlds are `swarm_mj.benchmark.bench_cases.scaled_scenario(n, 20, 2.0)` (a grid among 20 columns); rotors at
hover. Prints us per `mj_step` for both models and MuJoCo's `mj_transmission` of the actuated one.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco  # noqa: E402

from swarm_mj.benchmark.bench_cases import raw_steps_per_s, scaled_scenario, transmission_us  # noqa: E402
from swarm_mj.model.compile import compile_model  # noqa: E402
from swarm_mj.run.runner import prepare  # noqa: E402
from swarm_mj.model.world import build_world  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--uavs", default="5,20,50,100", help="comma list of swarm sizes")
    ap.add_argument("--repeat", type=int, default=5, help="rounds (best of)")
    args = ap.parse_args()
    for n in (int(x) for x in args.uavs.split(",")):
        p = prepare(scaled_scenario(n, 20, 2.0), seed=0)
        hover = p.airframe.vehicle.hover_thrust
        actuated = compile_model(build_world(p.layout, p.airframe, actuators=True))
        actuated.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        steps = max(200, 40000 // n)
        before = after = 0.0
        trans = float("inf")
        for _ in range(args.repeat):
            before = max(before, raw_steps_per_s(actuated, hover, steps))
            after = max(after, raw_steps_per_s(p.model, hover, steps))
            trans = min(trans, transmission_us(actuated, hover))
        b, a = 1e6 / before, 1e6 / after
        print(f"{n:4d} UAVs (nv {p.model.nv}): actuators {b:7.1f} us/step (mj_transmission {trans:6.1f} us), "
              f"rotor wrench {a:7.1f} us/step, x{b / a:.2f}", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
