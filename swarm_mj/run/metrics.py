"""metrics.json (its fields in docs/metrics.md) from a run's log, plus the formation metrics.

Everything here is computed from the logged arrays (100 Hz), after the run, so the loop stays lean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.loop.log import RunLog
from swarm_mj.names import RunStatus


def nearest_surface(field: ObstacleField, pts: np.ndarray) -> np.ndarray:
    """`field.min_distance` over a whole log's positions, bit for bit, through the compiled obstacle
    grid (no (points, obstacles, 3) temporaries: a 60 s log of 100 UAVs among 500 obstacles fits)."""
    from swarm_mj.controllers.planning.compiled_grid import nearest_surface as grid_nearest  # numba: imported when used

    return grid_nearest(field, pts)

FORMATION_BREAK_M = 0.5  # worst follower slot error above which the formation counts as broken
FORMATION_OK_M = 0.2  # ... and below which it counts as re-formed


@dataclass(frozen=True)
class RunIdentity:
    scenario: str
    planner: str
    seed: int
    variant: str = "engineered"  # the planner variant: "paper" or "engineered"


def pair_distances(pos: np.ndarray) -> np.ndarray:
    """(T, n, 3) -> (T, P) centre distances of the n(n-1)/2 pairs (i < j)."""
    i, j = np.triu_indices(pos.shape[1], k=1)
    return np.linalg.norm(pos[:, i] - pos[:, j], axis=-1)


def _num(x: float | None, nd: int = 4) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), nd)


def formation_events(t: np.ndarray, err: np.ndarray) -> tuple[float | None, float | None]:
    """First break time and the re-form time after it, from the worst follower error (T,) m.

    Break: the error first exceeds FORMATION_BREAK_M. Re-formed: the first later instant from which
    the error is below FORMATION_OK_M and never exceeds FORMATION_BREAK_M again.
    """
    over = err > FORMATION_BREAK_M
    if not over.any():
        return None, None
    k_break = int(np.argmax(over))
    k_last_over = int(len(over) - 1 - np.argmax(over[::-1]))
    ok = np.nonzero(err[k_last_over:] < FORMATION_OK_M)[0]
    t_reform = float(t[k_last_over + ok[0]]) if len(ok) else None
    return float(t[k_break]), t_reform


def compute_metrics(ident: RunIdentity, status: str, time_to_goal: float | None, contacts: list,
                    log: RunLog, obstacles: ObstacleField, start: np.ndarray, goal: np.ndarray,
                    sim_time: float, wall_time: float) -> dict:
    """The metrics dictionary, keys in the contract's order, then the extensions."""
    pos, vel = log.pos, log.vel
    n = pos.shape[1]
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=-1)  # (T-1, n)
    path = steps.sum(axis=0) if len(steps) else np.zeros(n)
    straight = float(np.linalg.norm(np.asarray(goal) - np.asarray(start)))
    speed = np.linalg.norm(vel, axis=-1)
    track = np.linalg.norm(pos[1:] - log.pos_sp[1:], axis=-1) if len(pos) > 1 else np.zeros((0, n))
    if obstacles.count and len(pos):
        clearance = float(nearest_surface(obstacles, pos).min())
    else:
        clearance = math.inf
    inter = float(pair_distances(pos).min()) if n > 1 and len(pos) else math.inf
    ferr = log.formation_error[:, 1:] if n > 1 else np.zeros((len(pos), 0))
    worst = ferr.max(axis=1) if ferr.size else np.zeros(len(pos))
    t_break, t_reform = formation_events(log.t, worst)
    return {
        "scenario": ident.scenario,
        "planner": ident.planner,
        "seed": ident.seed,
        "status": status,
        "reached_goal": status == RunStatus.REACHED,
        "time_to_goal_s": _num(time_to_goal, 3),
        "contacts": len(contacts),
        "contact_events": [c.to_json() for c in contacts],
        "min_obstacle_clearance_m": _num(clearance),
        "min_inter_uav_distance_m": _num(inter),
        "path_length_m": [round(float(p), 3) for p in path],
        "path_length_ratio": _num(path[0] / straight if straight > 0 else None),
        "max_speed_mps": _num(float(speed.max()) if speed.size else 0.0, 3),
        "tracking_error_rms_m": _num(float(np.sqrt(np.mean(track**2))) if track.size else 0.0),
        "tracking_error_max_m": _num(float(track.max()) if track.size else 0.0),
        "sim_time_s": _num(sim_time, 3),
        "wall_time_s": _num(wall_time, 3),
        # extensions
        "variant": ident.variant,
        "realtime_factor": _num(sim_time / wall_time if wall_time > 0 else None, 1),
        "formation_error_rms_m": _num(float(np.sqrt(np.mean(ferr**2))) if ferr.size else 0.0),
        "formation_error_max_m": _num(float(worst.max()) if worst.size else 0.0),
        "formation_break_t_s": _num(t_break, 2),
        "formation_reform_t_s": _num(t_reform, 2),
        "time_to_reform_s": _num(None if t_break is None or t_reform is None else t_reform - t_break, 2),
        "formation_error_final_m": _num(float(worst[-1]) if worst.size else 0.0),  # worst follower, at the end
        "final_goal_distance_m": _num(float(np.linalg.norm(pos[-1, 0] - np.asarray(goal))) if len(pos) else None),
    }


# ---------------------------------------------------------------------------------------------
# Flight indices (issue 8: the paper's Table 2 as it defines them, plus what it did not measure)
AIR_DENSITY_KGPM3 = 1.225  # sea level, the drag model's air
DEPART_M = 1.0  # the flight window opens when the leader is this far from its start position


def flight_window_start(t: np.ndarray, pos: np.ndarray) -> float | None:
    """First time the leader is DEPART_M from its start position (None: it never left)."""
    if not len(pos):
        return None
    away = np.linalg.norm(pos[:, 0] - pos[0, 0], axis=-1) >= DEPART_M
    return float(t[int(np.argmax(away))]) if away.any() else None


def reference_jerk_sq_integral(vel_sp: np.ndarray, log_dt: float, planner_dt: float) -> float:
    """Mean over UAVs of the integral of |jerk|^2 of the planner's velocity setpoint, m^2/s^5.

    The setpoint changes at the planner rate, so it is sampled there (every planner_dt / log_dt log
    samples) before differencing twice: a = dv/dt, j = da/dt, integral of |j|^2 dt.
    """
    k = max(1, int(round(planner_dt / log_dt)))
    v = vel_sp[::k]
    if len(v) < 3:
        return 0.0
    j = np.diff(v, n=2, axis=0) / planner_dt**2  # (T-2, n, 3)
    return float((np.einsum("tnc,tnc->tn", j, j) * planner_dt).sum(axis=0).mean())


def time_within(log: RunLog, obstacles: ObstacleField, radius_m: float) -> float | None:
    """Time (at the log rate) some UAV's centre is closer than radius_m to an obstacle surface, s."""
    if not obstacles.count or not len(log.pos):
        return 0.0
    clear = nearest_surface(obstacles, log.pos).reshape(len(log.pos), -1).min(axis=1)
    return _num(float(np.count_nonzero(clear < radius_m) * log.dt), 2)


def flight_indices(log: RunLog, obstacles: ObstacleField, l_safe: float, obstacle_safe: float,
                   rotor_disk_radius_m: float, planner_dt: float) -> dict:
    """Per-run figures beyond the contract (docs/RESULTS.md gives the definitions).

    - min inter-UAV distance, centre to centre: at the start layout (t = 0) and over the flight
      window [flight_window_start_s, end of run], the window opening when the leader is DEPART_M
      from its start;
    - time below each safe distance over the whole run: any pair closer than l_safe, any UAV
      closer than obstacle_safe to an obstacle surface (sampled at the log rate);
    - jerk integral of the reference (the planner's velocity setpoint);
    - rotor thrust impulse, integral of the sum of the four actual (lagged) rotor thrusts over
      all UAVs, N s; and ideal induced rotor energy from momentum theory, integral of the sum of
      T^1.5 / sqrt(2 rho A) with rho = AIR_DENSITY_KGPM3 and A the prop disk area, J (a lower bound
      of the electrical energy: no profile drag, motor or ESC losses).
    """
    t, pos, dt = log.t, log.pos, log.dt
    n = pos.shape[1]
    t0 = flight_window_start(t, pos)
    start_min = flight_min = None
    below_uav = 0.0
    if n > 1 and len(pos):
        pair_min = pair_distances(pos).min(axis=1)  # (T,)
        start_min = float(pair_min[0])
        if t0 is not None:
            flight_min = float(pair_min[t >= t0].min())
        below_uav = float(np.count_nonzero(pair_min < l_safe) * dt)
    below_obs = 0.0
    if obstacles.count and len(pos):
        clear = nearest_surface(obstacles, pos).reshape(len(pos), n).min(axis=1)
        below_obs = float(np.count_nonzero(clear < obstacle_safe) * dt)
    thrust = np.clip(log.rotor_thrust, 0.0, None)
    area = math.pi * rotor_disk_radius_m**2
    return {
        "flight_window_start_s": _num(t0, 2),
        "min_inter_uav_distance_start_m": _num(start_min),
        "min_inter_uav_distance_flight_m": _num(flight_min),
        "time_below_uav_safe_s": _num(below_uav, 2),
        "time_below_obstacle_safe_s": _num(below_obs, 2),
        "reference_jerk_sq_integral_m2ps5": _num(reference_jerk_sq_integral(log.vel_sp, dt, planner_dt), 2),
        "rotor_thrust_impulse_Ns": _num(float(thrust.sum() * dt), 1),
        "rotor_induced_energy_J": _num(float((thrust**1.5).sum() * dt / math.sqrt(2 * AIR_DENSITY_KGPM3 * area)), 1),
    }
