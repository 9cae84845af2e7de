"""Position P -> velocity PID (clamped integrator, conditional anti-windup) -> thrust vector.

Runs at `LoopRates.position_hz`. Output is the force the rotors should produce, in the world frame, already
limited in tilt and in total thrust.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.flight.vehicle import GRAVITY, VehicleParams


@dataclass(frozen=True)
class PositionGains:
    """Gains per world axis (x, y, z). Derived for the X2-class airframe, see README "Controller"."""

    kp: tuple[float, float, float] = (1.8, 1.8, 2.0)  # 1/s: position error -> velocity correction
    kv: tuple[float, float, float] = (3.6, 3.6, 4.5)  # 1/s: velocity error -> acceleration
    ki: tuple[float, float, float] = (1.2, 1.2, 2.0)  # 1/s^2: integral of velocity error -> acceleration
    i_max: float = 3.0  # m/s^2, integrator clamp (covers drag at cruise, mass error of +-25 %)
    v_corr_max: float = 4.0  # m/s, largest velocity correction from position error, per axis
    tilt_max_deg: float = 40.0  # largest commanded tilt
    thrust_frac_max: float = 0.9  # of 4 * thrust_max: headroom left for attitude control
    thrust_frac_min: float = 0.1  # of m g, so the attitude stays defined


class PositionController:
    """Vectorised over n UAVs; state: the velocity-error integrator (n, 3)."""

    def __init__(self, vehicle: VehicleParams, n: int, gains: PositionGains = PositionGains()) -> None:
        self.vehicle = vehicle
        self.gains = gains
        self.n = n
        self._kp = np.array(gains.kp)
        self._kv = np.array(gains.kv)
        self._ki = np.array(gains.ki)
        self._tan_tilt = float(np.tan(np.radians(gains.tilt_max_deg)))
        self._f_max = gains.thrust_frac_max * 4.0 * vehicle.thrust_max
        self._fz_min = gains.thrust_frac_min * vehicle.weight
        self.integral = np.zeros((n, 3))  # m/s^2
        self.force = np.zeros((n, 3))  # N, world: the output
        self.saturated = np.zeros(n, dtype=bool)
        self._ev = np.zeros((n, 3))
        self.target = np.zeros((n, 3))  # m, the position the loop tracked at its last tick
        self._inc = np.zeros((n, 3))
        self._free = np.ones((n, 1))  # 0.0 where the thrust was limited last tick
        self.reset()

    def reset(self) -> None:
        self.integral[:] = 0.0
        self.saturated[:] = False
        self._free[:] = 1.0
        self.force[:] = 0.0
        self.force[:, 2] = self.vehicle.weight

    def compute(self, pos: np.ndarray, vel: np.ndarray, pos_sp: np.ndarray, vel_sp: np.ndarray,
                acc_sp: np.ndarray, dt: float, age: float = 0.0) -> np.ndarray:
        """(n, 3) arrays in m, m/s, m/s^2 (world) -> thrust force (n, 3) N, world (a view of `self.force`).

        age: s since the setpoints were made; the position target is pos_sp + vel_sp age + acc_sp age^2 / 2
        (kept in `target`), so a setpoint held between planner ticks does not brake the vehicle.
        """
        g = self.gains
        ev = self._ev
        tgt = self.target
        if age > 0.0:
            np.multiply(acc_sp, 0.5 * age, out=tgt)
            tgt += vel_sp
            tgt *= age
            tgt += pos_sp
        else:
            tgt[:] = pos_sp
        np.subtract(tgt, pos, out=ev)
        ev *= self._kp
        np.minimum(ev, g.v_corr_max, out=ev)
        np.maximum(ev, -g.v_corr_max, out=ev)
        ev += vel_sp
        ev -= vel  # velocity error
        # Conditional integration: a UAV whose thrust was limited last tick does not wind up.
        inc = np.multiply(ev, self._ki * dt, out=self._inc)
        inc *= self._free
        self.integral += inc
        np.minimum(self.integral, g.i_max, out=self.integral)
        np.maximum(self.integral, -g.i_max, out=self.integral)

        f = self.force
        np.multiply(ev, self._kv, out=f)
        f += self.integral
        f += acc_sp
        f[:, 2] += GRAVITY
        f *= self.vehicle.mass
        return self._limit(f)

    def _limit(self, f: np.ndarray) -> np.ndarray:
        limit_thrust_vector(f, self._f_max, self._fz_min, self._tan_tilt, self.saturated)
        np.logical_not(self.saturated, out=self._free[:, 0], casting="unsafe")
        return f


def limit_thrust_vector(f: np.ndarray, f_max: float, fz_min: float, tan_tilt: float,
                        saturated: np.ndarray) -> np.ndarray:
    """Tilt and total-thrust limits on thrust vectors f (n, 3) N, in place, keeping the vertical
    component first: fz_min <= f_z <= f_max, horizontal part <= f_z tan(tilt max) and |f| <= f_max.
    saturated (n,) bool is set where a limit acted."""
    fz = f[:, 2]
    z_limited = (fz > f_max) | (fz < fz_min)
    np.minimum(fz, f_max, out=fz)
    np.maximum(fz, fz_min, out=fz)
    h = np.hypot(f[:, 0], f[:, 1])
    h_max = np.minimum(fz * tan_tilt, np.sqrt(np.maximum(f_max**2 - fz**2, 0.0)))
    over = h > h_max
    np.logical_or(over, z_limited, out=saturated)
    if over.any():
        scale = h_max[over] / h[over]
        f[over, 0] *= scale
        f[over, 1] *= scale
    return f
