"""metrics.flight_indices on hand-made logs: the flight window, the in-flight separation apart from
the start layout's, time below the safe distances, the reference jerk integral, rotor energy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarm_mj.controllers.planning.obstacles import ObstacleField
from swarm_mj.loop.log import RunLog
from swarm_mj.run.metrics import AIR_DENSITY_KGPM3, flight_indices

RATE = 100.0


def _log(pos: np.ndarray) -> RunLog:
    T, n, _ = pos.shape
    log = RunLog(n_uav=n, nq=7 * n, dt=1 / RATE, capacity=T)
    log.t[:] = np.arange(T) / RATE
    log.pos[:] = pos
    log.count = T
    return log


def _no_obstacles() -> ObstacleField:
    return ObstacleField(np.zeros((0, 4)), np.zeros((0, 7)), np.zeros((0, 4)), ())


def test_flight_window_separates_the_start_layout_from_the_flight() -> None:
    t = np.arange(0, 10.0 + 1e-9, 1 / RATE)
    pos = np.zeros((len(t), 2, 3))
    pos[:, 0, 0] = 2.0 * t  # leader flies x at 2 m/s: 1.0 m from its start at t = 0.5 s
    gap = np.where(t < 0.3, 0.9, 1.5)  # the start layout has the pair 0.9 m apart, the flight 1.5 m
    gap[(t > 4.0) & (t < 4.25)] = 0.95  # ... except a 0.25 s squeeze in flight
    pos[:, 1, 0] = pos[:, 0, 0]
    pos[:, 1, 1] = gap
    m = flight_indices(_log(pos), _no_obstacles(), 1.0, 0.5, 0.13, 0.02)
    assert m["flight_window_start_s"] == pytest.approx(0.5)
    assert m["min_inter_uav_distance_start_m"] == pytest.approx(0.9)
    assert m["min_inter_uav_distance_flight_m"] == pytest.approx(0.95)
    assert m["time_below_uav_safe_s"] == pytest.approx(0.30 + 0.24, abs=0.011)  # start + squeeze samples
    assert m["time_below_obstacle_safe_s"] == 0.0


def test_time_below_obstacle_safe_distance() -> None:
    t = np.arange(0, 4.0, 1 / RATE)
    pos = np.zeros((len(t), 1, 3))
    pos[:, 0, 0] = t  # passes a column at x = 2 whose surface is 0.3 m off the path
    pos[:, 0, 2] = 2.0
    field = ObstacleField(np.array([[2.0, 0.5, 0.2, 6.0]]), np.zeros((0, 7)), np.zeros((0, 4)), ("c",))
    m = flight_indices(_log(pos), field, 1.0, 0.5, 0.13, 0.02)
    # below 0.5 m from the surface: |(x - 2, 0.5)| < 0.7 -> |x - 2| < sqrt(0.24) = 0.49 m, 0.98 s at 1 m/s
    assert m["time_below_obstacle_safe_s"] == pytest.approx(2 * math.sqrt(0.24), abs=0.02)
    assert m["min_inter_uav_distance_flight_m"] is None  # one UAV: no pairs


def test_reference_jerk_integral_and_rotor_energy() -> None:
    t = np.arange(0, 5.0 + 1e-9, 1 / RATE)
    pos = np.zeros((len(t), 2, 3))
    log = _log(pos)
    planner_dt = 0.02
    held = np.floor(t / planner_dt + 1e-9) * planner_dt  # the setpoint changes at the planner rate only
    log.vel_sp[:, :, 0] = (held**3 / 6.0)[:, None]  # v = t^3 / 6 -> a = t^2 / 2 -> j = t
    log.rotor_thrust[:] = 3.25  # N on every rotor: hover of a 1.325 kg X2
    m = flight_indices(log, _no_obstacles(), 1.0, 0.5, 0.13, planner_dt)
    # integral of t^2 from 0 to 5 = 41.7 (finite differences lag one step: within 2 %)
    assert m["reference_jerk_sq_integral_m2ps5"] == pytest.approx(125.0 / 3.0, rel=0.02)
    n_samples = len(t)
    assert m["rotor_thrust_impulse_Ns"] == pytest.approx(2 * 4 * 3.25 * n_samples / RATE, abs=0.1)
    p_rotor = 3.25**1.5 / math.sqrt(2 * AIR_DENSITY_KGPM3 * math.pi * 0.13**2)  # about 14 W
    assert m["rotor_induced_energy_J"] == pytest.approx(2 * 4 * p_rotor * n_samples / RATE, abs=0.1)
