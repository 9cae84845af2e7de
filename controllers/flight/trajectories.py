"""Reference trajectories for controller tests: hover, steps, straight lines, circles.

Each implements the same `step(t, pos, vel) -> setpoint` protocol as the swarm planner, so the
simulation loop flies either. Setpoint arrays are allocated once and filled in place.
"""

from __future__ import annotations

import numpy as np


class Setpoints:
    """Position (n, 3) m, velocity (n, 3) m/s, acceleration (n, 3) m/s^2, yaw (n,) rad, world frame."""

    def __init__(self, n: int) -> None:
        self.pos_sp = np.zeros((n, 3))
        self.vel_sp = np.zeros((n, 3))
        self.acc_sp = np.zeros((n, 3))
        self.yaw_sp = np.zeros(n)


class StepReference:
    """Hold `p0`/`yaw0`, then from `t_step` on hold `p1`/`yaw1` (a hover when they are equal)."""

    def __init__(self, p0: np.ndarray, p1: np.ndarray, yaw0: float = 0.0, yaw1: float | None = None,
                 t_step: float = 0.0) -> None:
        self.p0 = np.atleast_2d(np.asarray(p0, float))
        self.p1 = np.atleast_2d(np.asarray(p1, float))
        self.yaw0, self.yaw1 = yaw0, yaw0 if yaw1 is None else yaw1
        self.t_step = t_step
        self.out = Setpoints(self.p0.shape[0])

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> Setpoints:
        after = t >= self.t_step
        self.out.pos_sp[:] = self.p1 if after else self.p0
        self.out.yaw_sp[:] = self.yaw1 if after else self.yaw0
        return self.out


class LineReference:
    """Accelerate at `accel` along `direction` from `p0` to `speed`, then cruise (smooth feed-forward)."""

    def __init__(self, p0: np.ndarray, direction: np.ndarray, speed: float, accel: float = 2.0,
                 t_start: float = 1.0) -> None:
        self.p0 = np.atleast_2d(np.asarray(p0, float))
        d = np.asarray(direction, float)
        self.u = d / np.linalg.norm(d)
        self.speed, self.accel, self.t_start = speed, accel, t_start
        self.t_ramp = speed / accel
        self.yaw = 0.0
        self.out = Setpoints(self.p0.shape[0])

    def arc(self, t: float) -> tuple[float, float, float]:
        """Distance, speed and acceleration along the line at time t."""
        tau = t - self.t_start
        if tau <= 0:
            return 0.0, 0.0, 0.0
        if tau < self.t_ramp:
            return 0.5 * self.accel * tau**2, self.accel * tau, self.accel
        s_ramp = 0.5 * self.accel * self.t_ramp**2
        return s_ramp + self.speed * (tau - self.t_ramp), self.speed, 0.0

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> Setpoints:
        s, v, a = self.arc(t)
        self.out.pos_sp[:] = self.p0 + s * self.u
        self.out.vel_sp[:] = v * self.u
        self.out.acc_sp[:] = a * self.u
        self.out.yaw_sp[:] = self.yaw
        return self.out


class CircleReference:
    """Horizontal circle of `radius` about `centre` at `speed`, after a smooth angular-speed ramp."""

    def __init__(self, centre: np.ndarray, radius: float, speed: float, ramp_s: float = 2.0) -> None:
        self.c = np.asarray(centre, float)
        self.r, self.speed, self.ramp = radius, speed, ramp_s
        self.w = speed / radius
        self.out = Setpoints(1)

    def phase(self, t: float) -> tuple[float, float, float]:
        """Angle, angular rate, angular acceleration."""
        if t < self.ramp:
            a = self.w / self.ramp
            return 0.5 * a * t**2, a * t, a
        return 0.5 * self.w * self.ramp + self.w * (t - self.ramp), self.w, 0.0

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> Setpoints:
        th, w, al = self.phase(t)
        c, s = np.cos(th), np.sin(th)
        r = self.r
        self.out.pos_sp[0] = self.c + (r * c, r * s, 0.0)
        self.out.vel_sp[0] = (-r * w * s, r * w * c, 0.0)
        self.out.acc_sp[0] = (-r * w * w * c - r * al * s, -r * w * w * s + r * al * c, 0.0)
        return self.out
