"""What `swarm-mj bench` measures, one function per row kind. All loop timings of one model are taken
in the same process, back to back, so their ratios hold on a loaded machine even when the absolute
numbers do not. Times are wall-clock (time.perf_counter); memory is tracemalloc's peak (Python and
NumPy allocations; MuJoCo's own arena is reported apart as mjData's size)."""

from __future__ import annotations

import time
import tracemalloc

import mujoco
import numpy as np

from swarm_mj.controllers.flight.trajectories import StepReference
from swarm_mj.benchmark.formations import formation
from swarm_mj.loop.log import RunLog
from swarm_mj.run.runner import goal_check, prepare


class TimedPlanner:
    """Wraps a planner; adds up the wall time of its `step` calls. coast False: the planner's fused tick
    is not offered to the compiled loop (`Simulation._coast`), so that every tick is a timed `step`."""

    def __init__(self, inner, coast: bool = True) -> None:
        self.inner, self.ns, self.ticks, self.calls, self.coast = inner, 0, 0, 0, coast

    def fused_tick(self):
        offer = getattr(self.inner, "fused_tick", None)
        return offer() if self.coast and callable(offer) else None

    def reset(self, pos):
        return self.inner.reset(pos)

    def step(self, t, pos, vel):
        t0 = time.perf_counter_ns()
        sp = self.inner.step(t, pos, vel)
        if self.calls:  # the first call comes before the loop's clock starts: not counted
            self.ns += time.perf_counter_ns() - t0
            self.ticks += 1
        self.calls += 1
        return sp

    def __getattr__(self, name):
        return getattr(self.inner, name)


def _rotors_at(model: mujoco.MjModel, data: mujoco.MjData, ctrl, act) -> None:
    """Rotor commands and motor states into `data`: MuJoCo's actuators if the model has them, else the
    rotor wrench they make at data's attitude into xfrc_applied (`swarm_mj.loop.rotors`), held over the steps."""
    if model.nu:
        data.ctrl[:], data.act[:] = np.ravel(ctrl), np.ravel(act)
        return
    from swarm_mj.model.airframe import load_airframe
    from swarm_mj.loop.rotors import RotorLoop, RotorSet

    n = model.njnt
    loop = RotorLoop(RotorSet.from_model(model, n, load_airframe().vehicle), data.xfrc_applied,
                     data.qpos.reshape(n, 7)[:, 3:7], model.opt.timestep)
    loop.act[:] = np.reshape(act, (n, 4))
    loop.apply_wrench()


def _hover_data(model: mujoco.MjModel, hover: float, qvel: float) -> mujoco.MjData:
    """Data at the model's start, every velocity `qvel`, the rotors at hover thrust, forward run."""
    data = mujoco.MjData(model)
    data.qvel[:] = qvel
    _rotors_at(model, data, hover, np.full(4 * model.njnt, hover))
    mujoco.mj_forward(model, data)
    return data


def raw_steps_per_s(model: mujoco.MjModel, hover: float, n_steps: int, qvel: float = 0.0) -> float:
    """Bare `mujoco.mj_step` in a Python loop, rotors at hover thrust (the hover wrench), contacts on, every
    velocity starting at `qvel` (m/s, rad/s). At rest (0) the step is 15-20 % cheaper than from any moving
    state: MuJoCo's velocity-dependent terms (the fluid drag and the implicit integrator's derivatives of
    it) cost nothing at zero velocity, and at hover thrust the swarm stays exactly at rest."""
    data = _hover_data(model, hover, qvel)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return n_steps / (time.perf_counter() - t0)


def at_rest_parts(model: mujoco.MjModel, hover: float, n_calls: int = 2000) -> dict:
    """us per call of `mj_step`, `mj_forward` and `mj_implicit` (the model's integrator, implicitfast) at
    hover thrust from rest and from every velocity at 1 mm/s: where MuJoCo's step from rest is cheaper."""
    out: dict = {}
    for key, qvel in (("at_rest", 0.0), ("moving", 1e-3)):
        for name in ("mj_step", "mj_forward", "mj_implicit"):
            fn = getattr(mujoco, name)
            data = _hover_data(model, hover, qvel)
            t0 = time.perf_counter()
            for _ in range(n_calls):
                fn(model, data)
            out.setdefault(key, {})[name] = round((time.perf_counter() - t0) / n_calls * 1e6, 2)
    return out


def raw_along_flight(model: mujoco.MjModel, log: RunLog, steps_per_row: int) -> float:
    """Bare `mj_step` from the states a flight logged (100 Hz rows: qpos, velocities, rotor commands and
    thrusts), `steps_per_row` steps from each: what the physics of that flight costs, contacts and
    obstacle proximity included, without the loop around it. Steps/s."""
    data = mujoco.MjData(model)
    n = log.pos.shape[1]
    qvel = np.concatenate([log.vel, log.omega], axis=2).reshape(len(log.t), 6 * n)
    total = 0.0
    for i in range(len(log.t)):
        data.qpos[:] = log.qpos[i]
        data.qvel[:] = qvel[i]
        _rotors_at(model, data, log.rotor_cmd[i], log.rotor_thrust[i])
        mujoco.mj_forward(model, data)
        t0 = time.perf_counter()
        for _ in range(steps_per_row):
            mujoco.mj_step(model, data)
        total += time.perf_counter() - t0
    return len(log.t) * steps_per_row / total


def _hover_run(p, duration_s: float):
    starts = p.layout.start_positions
    p.sim.reset(starts, p.layout.heading)
    return p.sim.run(StepReference(starts, starts, p.layout.heading), duration_s)


def _flight(p, duration_s: float | None, stop_on_contact: bool = True, coast: bool = True):
    """The closed loop with a timed planner -> (result, planner seconds, planner ticks). coast: the planner's
    ticks after the first inside the compiled loop when it can (then they are not timed), else each one
    a timed Python call."""
    timed = TimedPlanner(p.planner, coast)
    reached = goal_check(p.layout.goal_slots, p.scenario.swarm.goal_tolerance_m)
    r = p.sim.run(timed, duration_s or p.duration_s, reached=reached, stop_on_contact=stop_on_contact)
    return r, timed.ns * 1e-9, timed.ticks


def loop_rows(scenario, repeat: int, ctrl_s: float, planner: str = "improved", duration_s: float | None = None,
              numpy_too: bool = True) -> dict:
    """raw mj_step / controller only / full closed loop (compiled and NumPy engines) of one model,
    best of `repeat`, plus the per-component costs per physics step."""
    best: dict[str, float] = {}
    ratios: dict[str, list[float]] = {}
    info: dict = {}

    def keep(key: str, rate: float, raw: float | None) -> None:
        best[key] = max(best.get(key, 0.0), rate)
        if raw:  # the ratio to raw physics measured just before: robust to the machine's load drifting
            ratios.setdefault(key, []).append(rate / raw)

    for _ in range(repeat):
        p = prepare(scenario, planner=planner, seed=0)
        hz = p.sim.rates.physics_hz
        hover, n_raw = p.airframe.vehicle.hover_thrust, int(ctrl_s * hz)

        def raw_now() -> float:
            r = raw_steps_per_s(p.model, hover, n_raw)
            keep("raw", r, None)
            return r

        raw = raw_now()
        keep("raw_moving", raw_steps_per_s(p.model, hover, n_raw, qvel=1e-3), raw)
        raw = raw_now()
        r = _hover_run(p, ctrl_s)
        keep("ctrl", r.steps / r.wall_time_s, raw)
        for engine, coast in (("compiled", True), ("compiled", False), ("numpy", False))[:3 if numpy_too else 2]:
            raw = raw_now()
            q = prepare(scenario, planner=planner, seed=0, engine=engine)
            r, plan_s, ticks = _flight(q, duration_s, coast=coast)
            key = "full_numpy" if engine == "numpy" else ("full" if coast else "full_per_tick")
            if r.steps / r.wall_time_s > best.get(key, 0.0):
                info[key] = {"status": str(r.status), "sim_time_s": round(r.sim_time_s, 3),
                             "wall_time_s": round(r.wall_time_s, 3), "engine": q.sim.engine,
                             "planner_calls_from_python": ticks + 1}
                if key != "full":  # with the ticks in the compiled loop, Python times only the first and the events'
                    info[key]["planner_us_per_tick"] = round(plan_s / max(ticks, 1) * 1e6, 1)
            keep(key, r.steps / r.wall_time_s, raw)
            if key == "full_per_tick":  # every tick a timed Python call: the planner's own cost, and the loop without it
                keep("no_planner", r.steps / max(r.wall_time_s - plan_s, 1e-9), raw)
                keep("raw_flight", raw_along_flight(q.model, r.log, q.sim.log_every), raw)
        if numpy_too:
            raw = raw_now()
            q = prepare(scenario, planner=planner, seed=0, engine="numpy")
            r = _hover_run(q, ctrl_s)
            keep("ctrl_numpy", r.steps / r.wall_time_s, raw)
    n = p.scenario.swarm.n_uav
    us = {k: 1e6 / v for k, v in best.items()}
    plan_us_tick = info["full_per_tick"]["planner_us_per_tick"]  # the fused tick's call from Python, kernel included
    per_step = {  # of the loop with a Python call per tick (where the planner's time can be taken apart)
        "physics": us["raw"],
        "controller": us["ctrl"] - us["raw"],
        "planner": plan_us_tick / p.sim.plan_every,
        "contact_checks_logging_and_tick_overhead": us["full_per_tick"] - us["ctrl"] - plan_us_tick / p.sim.plan_every,
        "saved_by_the_ticks_in_the_compiled_loop": us["full_per_tick"] - us["full"],
    }
    rows = {k: {"steps_per_s": round(v), "realtime_factor": round(v / hz, 1),
                "ratio_to_raw": round(float(np.median(ratios[k])), 3) if k in ratios else 1.0}
            for k, v in best.items()}
    info["at_rest_parts_us"] = at_rest_parts(p.model, p.airframe.vehicle.hover_thrust)
    moving = {k: round(rows[k]["ratio_to_raw"] / rows["raw_moving"]["ratio_to_raw"], 3)
              for k in ("full", "raw_flight") if k in rows}  # the same ratios against raw physics in motion
    return {"scenario": p.scenario.name, "n_uav": n, "n_obstacles": len(p.layout.obstacles), "planner": planner,
            "repeat": repeat, "rows": rows, "ratio_to_raw_moving": moving,
            "per_step_us": {k: round(v, 2) for k, v in per_step.items()}, "planner_us_per_tick": plan_us_tick,
            "runs": info}


def log_cost(scenario, n_steps: int) -> dict:
    """The compiled kernel's own cost with and without writing log rows (hover, no planner, no Python per step)."""
    from swarm_mj.loop.engine import CompiledSteps

    loops = {}
    for name, cap in (("with_log", n_steps), ("without_log", 0)):
        p = prepare(scenario, seed=0)
        sim = p.sim
        starts = p.layout.start_positions
        sp = StepReference(starts, starts, p.layout.heading).step(0.0, sim.pos, sim.vel)
        loop = CompiledSteps(sim)
        log = RunLog(n_uav=sim.n, nq=sim.model.nq, dt=sim.rates.log_dt, capacity=cap)
        loop.warm(sp, log)
        loops[name] = (p, loop, sp, cap)
    out = {name: float("inf") for name in loops}
    for _ in range(5):  # interleaved rounds, best of each: the load drifts less within a round
        for name, (p, loop, sp, cap) in loops.items():
            sim = p.sim
            sim.reset(p.layout.start_positions, p.layout.heading)
            log = RunLog(n_uav=sim.n, nq=sim.model.nq, dt=sim.rates.log_dt, capacity=cap)
            t0 = time.perf_counter()
            for k in range(0, n_steps, sim.plan_every):
                loop.steps(k, k + sim.plan_every, sp, log)
            out[name] = min(out[name], (time.perf_counter() - t0) / n_steps * 1e6)
    return {"kernel_us_per_step": {k: round(v, 2) for k, v in out.items()},
            "logging_us_per_step": round(out["with_log"] - out["without_log"], 2)}


def scaled_scenario(n_uav: int, n_obstacles: int, duration_s: float, kind: str = "grid"):
    """n UAVs in a V or grid (>= 1.5 m apart) flying 60 m through n_obstacles random columns."""
    from swarm_mj.scenario import Scenario

    off = formation(n_uav, kind)
    width = max(24.0, 2.0 * (abs(off[:, 1]).max() + 6.0))
    length = max(24.0, 30.0 * n_obstacles / width)  # ~30 m^2 per column
    data = {"name": f"bench_{n_uav}uav_{n_obstacles}obs", "duration_s": duration_s,
            "swarm": {"start": [0.0, 0.0, 2.0], "goal": [length + 20.0, 0.0, 2.0], "formation": off,
                      "parents": [0] + [1] * (n_uav - 1)}}
    if n_obstacles:
        data["random_obstacles"] = {"count": n_obstacles, "shape": "cylinder", "radius": [0.3, 0.6], "height": 6.0,
                                    "region": [[8.0, -width / 2], [8.0 + length, width / 2]], "min_gap_m": 1.5,
                                    "keep_clear_m": 2.0}
    return Scenario.from_dict(data, origin=f"bench scaling case {n_uav} UAVs / {n_obstacles} obstacles")


def transmission_us(model: mujoco.MjModel, hover: float, n_calls: int | None = None) -> float:
    """us per call of MuJoCo's actuator transmission (each rotor is a site actuator: one site Jacobian
    of 3 x nv per rotor, so its cost grows as rotors x nv = O(N^2) in the swarm size). The simulation's
    model has no actuators (`swarm_mj.loop.rotors`): there it is the empty call's cost."""
    data = mujoco.MjData(model)
    _rotors_at(model, data, hover, np.full(4 * model.njnt, hover))
    mujoco.mj_forward(model, data)
    n_calls = n_calls or max(200, 40000 // max(model.nu, 1))
    for _ in range(20):  # warm the caches
        mujoco.mj_transmission(model, data)
    t0 = time.perf_counter()
    for _ in range(n_calls):
        mujoco.mj_transmission(model, data)
    return (time.perf_counter() - t0) / n_calls * 1e6


def scaling_row(n_uav: int, n_obstacles: int, duration_s: float, kind: str = "grid") -> dict:
    """One scaling case: raw physics of that model, the full loop, planner cost, peak memory."""
    sc = scaled_scenario(n_uav, n_obstacles, duration_s, kind)
    t0 = time.perf_counter()
    p = prepare(sc, seed=0)
    build_s = time.perf_counter() - t0
    hz = p.sim.rates.physics_hz
    raw = raw_steps_per_s(p.model, p.airframe.vehicle.hover_thrust, int(duration_s * hz))
    trans = transmission_us(p.model, p.airframe.vehicle.hover_thrust)
    r, _, _ = _flight(p, duration_s, stop_on_contact=False)
    full = r.steps / r.wall_time_s
    q = prepare(sc, seed=0)  # the same flight with a timed Python call per tick: the planner's cost
    r_tick, plan_s, ticks = _flight(q, duration_s, stop_on_contact=False, coast=False)
    tracemalloc.start()
    q = prepare(sc, seed=0)
    _flight(q, duration_s, stop_on_contact=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return {"n_uav": n_uav, "n_obstacles": n_obstacles, "formation": kind, "sim_s": round(r.sim_time_s, 3),
            "build_s": round(build_s, 2), "raw_steps_per_s": round(raw), "raw_realtime_factor": round(raw / hz, 2),
            "full_steps_per_s": round(full), "full_realtime_factor": round(full / hz, 2),
            "ratio_full_to_raw": round(full / raw, 3),
            "per_tick_ratio_to_raw": round(r_tick.steps / r_tick.wall_time_s / raw, 3),
            "no_planner_ratio_to_raw": round(r_tick.steps / max(r_tick.wall_time_s - plan_s, 1e-9) / raw, 3),
            "planner_us_per_tick": round(plan_s / max(ticks, 1) * 1e6, 1),
            "transmission_share_of_raw": round(trans * 1e-6 * raw, 3),
            "peak_traced_mb": round(peak / 2**20, 2), "mjdata_mb": round(p.sim.data.nbuffer / 2**20 + p.sim.data.narena / 2**20, 2),
            "status": str(r.status)}  # the plain string (a RunStatus prints as its repr in a dict)


def log_memory(n_uav: int = 5, duration_s: float = 60.0, nq: int | None = None) -> dict:
    """Bytes of the preallocated RunLog of a `duration_s` run of n UAVs."""
    from swarm_mj.controllers.flight.rates import RATES

    cap = int(round(duration_s * RATES.physics_hz)) // RATES.steps("log") + 2
    log = RunLog(n_uav=n_uav, nq=nq or 7 * n_uav, dt=RATES.log_dt, capacity=cap)
    nbytes = sum(v.nbytes for v in log.__dict__.values() if isinstance(v, np.ndarray))
    return {"n_uav": n_uav, "duration_s": duration_s, "rows": cap, "mb": round(nbytes / 2**20, 2)}


def physics_variant(model: mujoco.MjModel, name: str) -> mujoco.MjModel:
    """A copy of `model` with one of the world's physics cost choices changed (see docs/PERFORMANCE.md)."""
    import copy

    m = copy.copy(model)
    if "no_drag" in name:  # the inertia-box fluid model: off with zero density and viscosity
        m.opt.density, m.opt.viscosity = 0.0, 0.0
    if "euler" in name:
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    if "static_contype0" in name:  # world-body geoms (ground, obstacles) never pair with each other
        m.geom_contype[m.geom_bodyid == 0] = 0
    if "no_collisions" in name:  # reference only: no contacts at all
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return m


PHYSICS_VARIANTS = ("as_built", "static_contype0", "no_drag", "euler", "euler_no_drag", "no_collisions")


def physics_options(scenario, n_steps: int, repeat: int) -> dict:
    """Raw mj_step rate of the scenario's world under each physics choice: 4 x `repeat` rounds of short
    interleaved runs (rotating the order), each variant's ratio to the as-built run of the same round,
    median over rounds; the machine's drifting load cancels in the ratios."""
    p = prepare(scenario, seed=0)
    hover = p.airframe.vehicle.hover_thrust
    models = {v: physics_variant(p.model, v) for v in PHYSICS_VARIANTS}
    rates: dict[str, list[float]] = {v: [] for v in PHYSICS_VARIANTS}
    names = list(PHYSICS_VARIANTS)
    for k in range(4 * repeat):
        for v in names[k % len(names):] + names[:k % len(names)]:
            rates[v].append(raw_steps_per_s(models[v], hover, max(n_steps // 4, 200)))
    ratio = {v: float(np.median(np.array(rates[v]) / np.array(rates["as_built"]))) for v in names}
    return {"scenario": p.scenario.name, "n_steps": max(n_steps // 4, 200), "rounds": 4 * repeat,
            "steps_per_s": {v: round(max(x)) for v, x in rates.items()},
            "ratio_to_as_built": {v: round(x, 3) for v, x in ratio.items()}}
