"""The planner's own cost per 50 Hz tick (``swarm-mj bench`` section "planner").

- ``replay``: a shipped scenario flown once in the closed loop; its planner inputs (t, measured
  positions and velocities of every tick) recorded, then replayed into fresh planners of both paths
  (the NumPy reference of every stage, ``compiled=False``, and the numba kernels), alternated over
  `repeat` rounds: the planner's cost on a real flight, without the physics between ticks (which
  evicts the planner's data from the caches: the closed loop's own figure is the "loop" section's
  planner_us_per_tick).
- ``scaling``: the compiled planner flying a kinematic stand-in of the vehicles (first-order lag
  toward pos_sp with vel_sp feed-forward, tau = 0.1 s) from rest toward a goal 60 m away through a
  forest of columns, for n UAVs (a grid, all following the leader) among k columns; median and mean
  us per tick over the ticks after a warm-up. The fit: the cost per UAV against ln n
  (c/n = a + b ln n, least squares) and the exponent p of c ~ n^p between the smallest and largest n.
"""

from __future__ import annotations

import time

import numpy as np

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.controllers.planning.planner import FormationSpec, SwarmPlanner
from swarm_mj.controllers.planning.planner_config import PlannerConfig

TAU_S = 0.1  # s, the kinematic stand-in's lag
WARMUP_TICKS = 50


def record_inputs(scenario: str, seed: int = 0) -> tuple[list, object]:
    """One closed-loop flight -> ([(t, pos, vel) per planner tick], the `Prepared` run)."""
    from swarm_mj.run.runner import goal_check, prepare

    p = prepare(scenario, seed=seed)
    inner, rec = p.planner, []

    class Recorder:
        def reset(self, pos):
            inner.reset(pos)

        def step(self, t, pos, vel):
            rec.append((t, pos.copy(), vel.copy()))
            return inner.step(t, pos, vel)

    p.sim.run(Recorder(), p.duration_s, reached=goal_check(p.layout.goal_slots, p.scenario.swarm.goal_tolerance_m))
    return rec, p


def _replay(p, rec: list, compiled: bool) -> float:
    """us per tick of a fresh planner fed the recorded inputs (after a warm-up)."""
    pl = SwarmPlanner(p.planner.config, p.planner.st.formation, p.layout.field, p.planner.dt, compiled=compiled)
    pl.reset(rec[0][1])
    for t, pos, vel in rec[:WARMUP_TICKS]:
        pl.step(t, pos, vel)
    t0 = time.perf_counter()
    for t, pos, vel in rec[WARMUP_TICKS:]:
        pl.step(t, pos, vel)
    return (time.perf_counter() - t0) / max(len(rec) - WARMUP_TICKS, 1) * 1e6


def replay_row(scenario: str, repeat: int) -> dict:
    rec, p = record_inputs(scenario)
    best = {"numpy": np.inf, "compiled": np.inf}
    for _ in range(repeat):
        for path in best:
            best[path] = min(best[path], _replay(p, rec, path == "compiled"))
    return {"scenario": scenario, "n_uav": p.scenario.swarm.n_uav, "n_obstacles": p.layout.field.count,
            "ticks": len(rec), "numpy_us_per_tick": round(best["numpy"], 1),
            "compiled_us_per_tick": round(best["compiled"], 1),
            "speedup": round(best["numpy"] / best["compiled"], 1)}


def forest(k: int, width: float, length: float, seed: int = 0) -> ObstacleField:
    """k columns (radius 0.3-0.6 m, 6 m tall) jittered on a lattice over x 8..8+length, |y| < width/2."""
    if k == 0:
        return ObstacleField.empty()
    rng = np.random.default_rng(seed)
    cols = int(np.ceil(np.sqrt(k * length / width)))
    rows = int(np.ceil(k / cols))
    xs, ys = np.meshgrid(np.linspace(8.0, 8.0 + length, cols), np.linspace(-width / 2, width / 2, rows), indexing="ij")
    pts = np.c_[xs.ravel(), ys.ravel()][:k] + rng.uniform(-0.6, 0.6, (k, 2))
    cyl = np.c_[pts, rng.uniform(0.3, 0.6, k), np.full(k, 6.0)]
    return ObstacleField(cyl, np.zeros((0, 7)), np.zeros((0, 4)), tuple(f"c{i}" for i in range(k)))


def kinematic_cost(n: int, k: int, ticks: int, compiled: bool = True) -> dict:
    """The planner flying the kinematic stand-in: n UAVs (grid) among k columns."""
    from swarm_mj.benchmark.formations import grid_formation

    off = grid_formation(n)
    width = max(24.0, 2.0 * (abs(off[:, 1]).max() + 8.0))
    field = forest(k, width, 60.0)
    start, goal = np.array([0.0, 0.0, 2.0]), np.array([80.0, 0.0, 2.0])
    spec = FormationSpec(off, np.array([0] + [1] * (n - 1)), start, goal, 0.5)
    pl = SwarmPlanner(PlannerConfig(), spec, field, 0.02, compiled=compiled)
    pos, vel = start + off, np.zeros((n, 3))
    pl.reset(pos)
    us = np.zeros(ticks)
    for i in range(ticks):
        t0 = time.perf_counter_ns()
        out = pl.step(i * 0.02, pos, vel)
        us[i] = (time.perf_counter_ns() - t0) * 1e-3
        for _ in range(4):
            vel = out.vel_sp + (out.pos_sp - pos) / TAU_S
            pos = pos + vel * 0.005
    w = us[min(WARMUP_TICKS, ticks // 2):]
    return {"n_uav": n, "n_obstacles": k, "path": "compiled" if compiled else "numpy", "ticks": int(len(w)),
            "median_us": round(float(np.median(w)), 1), "mean_us": round(float(w.mean()), 1),
            "p99_us": round(float(np.percentile(w, 99)), 1), "leader_x_m": round(float(pos[0, 0]), 1)}


def fit_per_uav(rows: list[dict]) -> dict:
    """c/n = a + b ln n over the rows of one obstacle count (median us), and c ~ n^p end to end."""
    n = np.array([r["n_uav"] for r in rows], float)
    c = np.array([r["median_us"] for r in rows], float)
    b, a = np.polyfit(np.log(n), c / n, 1)
    p = float(np.log(c[-1] / c[0]) / np.log(n[-1] / n[0]))
    return {"per_uav_us": {"a": round(float(a), 2), "b_per_ln_n": round(float(b), 2)},
            "per_uav_us_at": {int(x): round(float(y), 2) for x, y in zip(n, c / n)}, "exponent_p": round(p, 2)}


def planner_section(cfg: dict) -> dict:
    replay = [replay_row(s, cfg["repeat"]) for s in cfg["planner_replay"]]
    scaling, fits = [], {}
    for k in cfg["planner_obstacles"]:
        rows = [kinematic_cost(n, k, cfg["planner_ticks"]) for n in cfg["planner_uavs"]]
        scaling += rows
        if len(rows) > 1:
            fits[str(k)] = fit_per_uav(rows)
    return {"replay": replay, "scaling": scaling, "fit": fits}


def print_planner(sec: dict) -> None:
    print("\nplanner, us per 50 Hz tick (replayed inputs of a real flight; best of the rounds)")
    print(f"{'scenario':<24} {'UAVs':>4} {'obst':>4} {'NumPy':>8} {'compiled':>9} {'speed-up':>9}")
    for r in sec["replay"]:
        print(f"{r['scenario']:<24} {r['n_uav']:>4} {r['n_obstacles']:>4} {r['numpy_us_per_tick']:>8} "
              f"{r['compiled_us_per_tick']:>9} {r['speedup']:>8}x")
    print("\nplanner scaling (compiled, kinematic stand-in), us per tick")
    print(f"{'UAVs':>5} {'obst':>5} {'median':>8} {'mean':>8} {'p99':>8} {'per UAV':>8}")
    for r in sec["scaling"]:
        print(f"{r['n_uav']:>5} {r['n_obstacles']:>5} {r['median_us']:>8} {r['mean_us']:>8} {r['p99_us']:>8} "
              f"{r['median_us'] / r['n_uav']:>8.2f}")
    for k, f in sec["fit"].items():
        print(f"fit, {k} obstacles: per UAV = {f['per_uav_us']['a']} + {f['per_uav_us']['b_per_ln_n']} ln n us; "
              f"c ~ n^{f['exponent_p']}")
