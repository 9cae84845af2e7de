"""`swarm-mj bench --only envs`: environment steps per second beside the closed loop's ticks per second.

For each scenario, in one process, best of `repeat`: the closed loop's planner ticks per second
flying its planner (`Simulation.run`), the same without the planner's own time, and hovering on a
fixed reference (no planner: the physics and controller of the environments' zero action); the
environments' steps per second on the zero action (`Swarm-v0`, the PettingZoo parallel env), and the
observation's own cost per step. An environment step is one planner tick, so the two rates compare
directly: the difference is the observation, the reward and the API around them. The target (issue
18): an env step costs no more than the closed loop's own tick plus the observation, i.e.
`*_step_over_loop_tick_plus_observation` <= 1 (one run's ratio; docs/envs.md).

Every rate is per second of this process's CPU time (`time.process_time`, numba's compiling left
out), not of wall time: on a machine shared with other jobs a wall clock counts the time the
process waited for a core, which can multiply a row by ten.
"""

from __future__ import annotations

import time

import numpy as np

from swarm_mj.controllers.flight.trajectories import StepReference
from swarm_mj.envs.parallel import SwarmParallelEnv
from swarm_mj.envs.swarm_env import SwarmEnv
from swarm_mj.run.runner import prepare


CLOCK_NS = time.process_time_ns  # CPU time of this process


class CpuTimedPlanner:
    """Wraps a planner; adds up the CPU time of its `step` calls (ns)."""

    def __init__(self, inner) -> None:
        self.inner, self.ns = inner, 0

    def step(self, t, pos, vel):
        t0 = CLOCK_NS()
        sp = self.inner.step(t, pos, vel)
        self.ns += CLOCK_NS() - t0
        return sp


def _run_cpu_s(sim, source, seconds: float, **kw):
    """(RunResult, CPU seconds of the flight, numba's compiling left out)."""
    t0 = CLOCK_NS()
    r = sim.run(source, seconds, **kw)
    return r, (CLOCK_NS() - t0) * 1e-9 - r.compile_s


def _env_rate(env, steps: int, parallel: bool) -> float:
    env.reset(seed=0)
    n = env.task.n
    act = {a: np.zeros(3, np.float32) for a in env.possible_agents} if parallel else np.zeros((n, 3), np.float32)
    env.step(act)  # the first step warms the compiled loop
    t0 = CLOCK_NS()
    for _ in range(steps):
        env.step(act)
    return steps / ((CLOCK_NS() - t0) * 1e-9)


def env_rows(scenario: str, seconds: float, repeat: int) -> dict:
    best: dict[str, float] = {}

    def keep(key: str, v: float) -> None:
        best[key] = max(best.get(key, 0.0), v)

    swarm = SwarmEnv(scenario, duration_s=seconds + 1.0)
    par = SwarmParallelEnv(scenario, duration_s=seconds + 1.0)
    for _ in range(repeat):
        p = prepare(scenario, seed=0, duration_s=seconds)
        timed = CpuTimedPlanner(p.planner)
        r, cpu = _run_cpu_s(p.sim, timed, seconds, reached=p.sim.flight["reached"])
        ticks = r.steps / p.sim.plan_every
        keep("loop_ticks_per_s", ticks / cpu)
        keep("loop_without_planner_ticks_per_s", ticks / max(cpu - timed.ns * 1e-9, 1e-9))
        starts = p.layout.start_positions
        p.sim.reset(starts, p.layout.heading)
        h, cpu = _run_cpu_s(p.sim, StepReference(starts, starts, p.layout.heading), seconds)
        keep("loop_hover_ticks_per_s", h.steps / p.sim.plan_every / cpu)
        steps = int(round(seconds * p.sim.rates.planner_hz))
        keep("swarm_env_steps_per_s", _env_rate(swarm, steps, False))
        keep("parallel_env_steps_per_s", _env_rate(par, steps, True))
        t0 = CLOCK_NS()
        for _ in range(steps):
            swarm.task.observe()
        keep("observations_per_s", steps / ((CLOCK_NS() - t0) * 1e-9))
    out = {k: round(v) for k, v in best.items()}
    out["observation_us"] = round(1e6 / best["observations_per_s"], 1)
    out["env_step_us_over_hover_tick"] = round(1e6 / best["swarm_env_steps_per_s"] - 1e6 / best["loop_hover_ticks_per_s"], 1)
    budget = 1.0 / best["loop_ticks_per_s"] + 1.0 / best["observations_per_s"]  # s: the loop's tick + the observation
    for key in ("swarm_env", "parallel_env"):
        out[f"{key}_step_over_loop_tick_plus_observation"] = round(1.0 / best[f"{key}_steps_per_s"] / budget, 3)
    return {"scenario": scenario, "seconds": seconds, "repeat": repeat, "status_of_flight": r.status, **out}


LABELS = {"loop_ticks_per_s": "closed loop, its planner", "loop_without_planner_ticks_per_s": "closed loop without planner time",
          "loop_hover_ticks_per_s": "closed loop hovering (no planner)", "swarm_env_steps_per_s": "Swarm-v0, zero action",
          "parallel_env_steps_per_s": "parallel_env, zero action"}


def print_envs(rows: list[dict]) -> None:
    for row in rows:
        print(f"\nenvs: {row['scenario']}, {row['seconds']:g} s, best of {row['repeat']}, per CPU second (an env step = a planner tick)")
        print(f"{'':<36}{'per s':>10}{'us':>9}")
        for key, label in LABELS.items():
            print(f"{label:<36}{row[key]:>10}{1e6 / row[key]:>9.1f}")
        print(f"observation {row['observation_us']} us; env step - hovering tick {row['env_step_us_over_hover_tick']} us")
        print("env step / (closed-loop tick + observation), target <= 1: "
              f"Swarm-v0 {row['swarm_env_step_over_loop_tick_plus_observation']:.2f}, "
              f"parallel_env {row['parallel_env_step_over_loop_tick_plus_observation']:.2f}")
