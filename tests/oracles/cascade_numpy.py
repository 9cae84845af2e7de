"""The cascade derived again, vectorised NumPy, as the tests' oracle for the one body the simulator
flies (`swarm_mj.controllers.flight.cascade.cascade_tick` and the loops' kernels).

Written from the loops' definitions, not from the kernels: the rate PID as J (kp (sp - w) + I - kd (w -
w_prev) / dt) rather than the feature-buffer matrices, the allocation through `allocation_inv`, the
attitude error as a Hamilton product and the body z axis of its rotation matrix. Same decimation, same
saturation rules (the mixer's priorities entered for all UAVs when any rotor of any UAV leaves its
range, the anti-windup holds), so it agrees with the kernels to rounding.
"""

from __future__ import annotations

import numpy as np

from swarm_mj.controllers.flight.cascade import ControllerGains
from swarm_mj.controllers.flight.rates import RATES, LoopRates
from swarm_mj.controllers.flight.vehicle import GRAVITY, VehicleParams


def quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton products p * q of (n, 4) wxyz quaternions."""
    pw, px, py, pz = p.T
    qw, qx, qy, qz = q.T
    return np.stack([pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw], axis=1)


def body_z(q: np.ndarray) -> np.ndarray:
    """The third column of the rotation matrix of unit quaternions q (n, 4) wxyz."""
    w, x, y, z = q.T
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), w * w - x * x - y * y + z * z], axis=1)


def limit_thrust_vector(f: np.ndarray, f_max: float, fz_min: float, tan_tilt: float) -> np.ndarray:
    """Tilt and total-thrust limits, vertical first; returns the (n,) mask of UAVs a limit acted on."""
    fz = f[:, 2]
    z_limited = (fz > f_max) | (fz < fz_min)
    fz[:] = np.clip(fz, fz_min, f_max)
    h = np.hypot(f[:, 0], f[:, 1])
    h_max = np.minimum(fz * tan_tilt, np.sqrt(np.maximum(f_max**2 - fz**2, 0.0)))
    over = h > h_max
    f[over, :2] *= (h_max[over] / h[over])[:, None]
    return over | z_limited


def prioritise(share: np.ndarray, rp: np.ndarray, y: np.ndarray, fmax: float) -> np.ndarray:
    """Roll/pitch first, then collective, yaw last: share (n,), rp (n, 4), y (n, 4) -> thrusts (n, 4)."""
    lo, hi = rp.min(axis=1), rp.max(axis=1)
    s = np.minimum(1.0, fmax / np.maximum(hi - lo, 1e-12))
    rp = rp * s[:, None]
    base = np.minimum(np.maximum(share, -lo * s), fmax - hi * s)
    f = rp + base[:, None]
    room = np.where(y > 0.0, fmax - f, f)
    ratio = np.maximum(room, 0.0) / np.maximum(np.abs(y), 1e-12)
    f = f + y * np.minimum(ratio.min(axis=1), 1.0)[:, None]
    return np.clip(f, 0.0, fmax)


class NumpyCascade:
    """position P -> velocity PID -> attitude P -> rate PID -> mixer, for n UAVs, tick by tick."""

    def __init__(self, vehicle: VehicleParams, n: int, gains: ControllerGains = ControllerGains(),
                 rates: LoopRates = RATES) -> None:
        pg, ag, rg = gains.position, gains.attitude, gains.rate
        self.v, self.n, self.pg, self.rg = vehicle, n, pg, rg
        self.dt = rates.rate_dt
        self.att_every = rates.rate_hz // rates.attitude_hz
        self.pos_every = rates.rate_hz // rates.position_hz
        self.kp, self.kv, self.ki = np.array(pg.kp), np.array(pg.kv), np.array(pg.ki)
        self.tan_tilt = np.tan(np.radians(pg.tilt_max_deg))
        self.f_max = pg.thrust_frac_max * 4.0 * vehicle.thrust_max
        self.fz_min = pg.thrust_frac_min * vehicle.weight
        self.att_kp, self.rate_max = np.array(ag.kp), np.array(ag.rate_max)
        self.J = np.array(vehicle.inertia)
        self.reset()

    def reset(self, omega: np.ndarray | None = None) -> None:
        n = self.n
        self.integral = np.zeros((n, 3))  # position loop, m/s^2
        self.free = np.ones(n, bool)  # the thrust was not limited last tick
        self.q_sp = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self.thrust_norm = np.zeros(n)
        self.rate_sp = np.zeros((n, 3))
        self.collective = np.full(n, self.v.weight)
        self.rate_i = np.zeros((n, 3))  # rad/s^2
        self.prev = np.zeros((n, 3)) if omega is None else np.array(omega, float)
        self.saturated = np.zeros(n, bool)

    def tick(self, k, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, age=0.0) -> np.ndarray:
        if k % self.pos_every == 0:
            self._position(pos, vel, pos_sp, vel_sp, acc_sp, age, yaw_sp)
        if k % self.att_every == 0:
            self._attitude(quat)
        return self._rate_and_mixer(np.asarray(omega, float))

    def _position(self, pos, vel, pos_sp, vel_sp, acc_sp, age, yaw):
        pg, dt = self.pg, self.pos_every * self.dt
        target = pos_sp + (vel_sp + acc_sp * (0.5 * age)) * age if age > 0.0 else np.array(pos_sp, float)
        ev = np.clip((target - pos) * self.kp, -pg.v_corr_max, pg.v_corr_max) + vel_sp - vel
        self.integral = np.clip(self.integral + ev * self.ki * dt * self.free[:, None], -pg.i_max, pg.i_max)
        f = (ev * self.kv + self.integral + acc_sp + np.array([0.0, 0.0, GRAVITY])) * self.v.mass
        self.free = ~limit_thrust_vector(f, self.f_max, self.fz_min, self.tan_tilt)
        # the attitude setpoint: yaw, then the least tilt taking the body z axis onto f
        b = f / np.linalg.norm(f, axis=1)[:, None]
        c, s = np.cos(yaw), np.sin(yaw)
        v = np.stack([c * b[:, 0] + s * b[:, 1], -s * b[:, 0] + c * b[:, 1], b[:, 2]], axis=1)  # Rz(-yaw) b
        tilt = np.stack([1.0 + v[:, 2], -v[:, 1], v[:, 0], np.zeros(self.n)], axis=1)
        tilt /= np.linalg.norm(tilt, axis=1)[:, None]
        q_yaw = np.stack([np.cos(yaw / 2), np.zeros(self.n), np.zeros(self.n), np.sin(yaw / 2)], axis=1)
        self.q_sp = quat_mul(q_yaw, tilt)
        self.thrust_norm = np.linalg.norm(f, axis=1)

    def _attitude(self, quat):
        conj = np.asarray(quat, float) * np.array([1.0, -1.0, -1.0, -1.0])
        qe = quat_mul(conj, self.q_sp)
        v = body_z(qe)  # the desired thrust axis seen from the body
        inv = 1.0 / np.sqrt(np.maximum(2.0 + 2.0 * v[:, 2], 1e-9))
        k2 = 2.0 * self.att_kp
        rates = np.stack([-k2[0] * v[:, 1] * inv, k2[1] * v[:, 0] * inv, qe[:, 3] * np.copysign(k2[2], qe[:, 0])], axis=1)
        self.rate_sp = np.clip(rates, -self.rate_max, self.rate_max)
        self.collective = np.maximum(self.thrust_norm * v[:, 2], 0.0)

    def _rate_and_mixer(self, omega):
        rg, dt, fmax = self.rg, self.dt, self.v.thrust_max
        torque = self.J * (np.array(rg.kp) * (self.rate_sp - omega) + self.rate_i
                           - np.array(rg.kd) / dt * (omega - self.prev))
        inv = self.v.allocation_inv
        f_rp = self.collective[:, None] * inv[:, 0] + torque[:, 0:2] @ inv[:, 1:3].T  # roll/pitch + collective
        f_y = torque[:, 2:3] @ inv[:, 3:4].T
        f = f_rp + f_y
        hold = np.zeros(self.n, bool)
        if f.min() < 0.0 or f.max() > fmax:  # any rotor of any UAV out of range: priorities for those out
            bad = (f.min(axis=1) < 0.0) | (f.max(axis=1) > fmax)
            self.saturated = bad
            share = self.collective * inv[0, 0]
            f = np.where(bad[:, None], prioritise(share, f_rp - share[:, None], f_y, fmax), f)
            hold = bad
        new_i = self.rate_i + np.array(rg.ki) * dt * (self.rate_sp - omega)
        self.rate_i = np.clip(np.where(hold[:, None], self.rate_i, new_i), -rg.i_max, rg.i_max)
        self.prev = omega.copy()
        return f
