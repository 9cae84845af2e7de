"""Position P -> velocity PID (clamped integrator, conditional anti-windup) -> thrust vector.

Runs at `LoopRates.position_hz`. Output is the force the rotors should produce, in the world frame, already
limited in tilt and in total thrust.

`position_compute` (numba, in place) is the one body of the loop, `limit_thrust` of the tilt and
thrust limits (the SE(3) controller uses it too); `PositionController` owns the state and its public
parameter record `params` (indices `P_*`). The independent derivation, vectorised NumPy, is in
tests/oracles/cascade_numpy.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .mixer import mn, mx
from .vehicle import GRAVITY, VehicleParams

# the parameter record `PositionController.params`: indices of its float slots
P_KP, P_KV, P_KI = 0, 3, 6
P_IMAX, P_VCORR, P_TAN, P_FMAX, P_FZMIN, P_MASS, P_G = 9, 10, 11, 12, 13, 14, 15
N_PARAMS = 16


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


@njit(cache=True)
def limit_thrust(f, i, f_max, fz_min, tan_tilt):
    """Tilt and total-thrust limits on the thrust vector f[i] (3,) N, in place, keeping the vertical
    component first: fz_min <= f_z <= f_max, horizontal part <= f_z tan(tilt max) and |f| <= f_max.
    Returns whether a limit acted."""
    fz = f[i, 2]
    z_limited = (fz > f_max) or (fz < fz_min)
    fz = mx(mn(fz, f_max), fz_min)
    f[i, 2] = fz
    h = np.hypot(f[i, 0], f[i, 1])
    h_max = mn(fz * tan_tilt, np.sqrt(mx(f_max * f_max - fz * fz, 0.0)))
    over = h > h_max
    if over:
        scale = h_max / h
        f[i, 0] *= scale
        f[i, 1] *= scale
    return over or z_limited


@njit(cache=True)
def limit_thrust_vector(f, f_max, fz_min, tan_tilt, saturated):
    """`limit_thrust` for every row of f (n, 3); saturated (n,) bool is set where a limit acted."""
    for i in range(f.shape[0]):
        saturated[i] = limit_thrust(f, i, f_max, fz_min, tan_tilt)
    return f


@njit(cache=True)
def position_compute(pos, vel, pos_sp, vel_sp, acc_sp, age, dt, P, integral, force, saturated, target, free, ev):
    """One tick of the position loop for n UAVs, in place: target, velocity error `ev`, the clamped
    integrator (held where `free` is 0: the thrust was limited last tick) and the limited thrust `force`."""
    vmax, imax = P[P_VCORR], P[P_IMAX]
    mass, g = P[P_MASS], P[P_G]
    for i in range(pos.shape[0]):
        for j in range(3):
            # age: s since the setpoints were made; a setpoint held between planner ticks is extrapolated
            if age > 0.0:
                t = acc_sp[i, j] * (0.5 * age)
                t += vel_sp[i, j]
                t *= age
                t += pos_sp[i, j]
            else:
                t = pos_sp[i, j]
            target[i, j] = t
            e = (t - pos[i, j]) * P[P_KP + j]
            e = mx(mn(e, vmax), -vmax)
            e += vel_sp[i, j]
            e -= vel[i, j]
            ev[i, j] = e
            inc = e * (P[P_KI + j] * dt)
            inc *= free[i, 0]  # conditional integration: no wind-up while the thrust is limited
            s = integral[i, j] + inc
            integral[i, j] = mx(mn(s, imax), -imax)
            f = e * P[P_KV + j]
            f += integral[i, j]
            f += acc_sp[i, j]
            if j == 2:
                f += g
            force[i, j] = f * mass
        saturated[i] = limit_thrust(force, i, P[P_FMAX], P[P_FZMIN], P[P_TAN])
        free[i, 0] = 0.0 if saturated[i] else 1.0


class PositionController:
    """Vectorised over n UAVs; state: the velocity-error integrator (n, 3)."""

    def __init__(self, vehicle: VehicleParams, n: int, gains: PositionGains = PositionGains()) -> None:
        self.vehicle = vehicle
        self.gains = gains
        self.n = n
        P = np.zeros(N_PARAMS)  # the parameter record the kernel reads
        P[P_KP:P_KP + 3], P[P_KV:P_KV + 3], P[P_KI:P_KI + 3] = gains.kp, gains.kv, gains.ki
        P[P_IMAX], P[P_VCORR], P[P_TAN] = gains.i_max, gains.v_corr_max, np.tan(np.radians(gains.tilt_max_deg))
        P[P_FMAX] = gains.thrust_frac_max * 4.0 * vehicle.thrust_max
        P[P_FZMIN], P[P_MASS], P[P_G] = gains.thrust_frac_min * vehicle.weight, vehicle.mass, GRAVITY
        self.params = P
        self.integral = np.zeros((n, 3))  # m/s^2
        self.force = np.zeros((n, 3))  # N, world: the output
        self.saturated = np.zeros(n, dtype=bool)
        self.vel_error = np.zeros((n, 3))  # m/s, at the last tick
        self.target = np.zeros((n, 3))  # m, the position the loop tracked at its last tick
        self.free = np.ones((n, 1))  # 0.0 where the thrust was limited last tick
        self.reset()

    def reset(self) -> None:
        self.integral[:] = 0.0
        self.saturated[:] = False
        self.free[:] = 1.0
        self.force[:] = 0.0
        self.force[:, 2] = self.vehicle.weight

    def compute(self, pos: np.ndarray, vel: np.ndarray, pos_sp: np.ndarray, vel_sp: np.ndarray,
                acc_sp: np.ndarray, dt: float, age: float = 0.0) -> np.ndarray:
        """(n, 3) arrays in m, m/s, m/s^2 (world) -> thrust force (n, 3) N, world (a view of `self.force`).

        age: s since the setpoints were made; the position target is pos_sp + vel_sp age + acc_sp age^2 / 2
        (kept in `target`), so a setpoint held between planner ticks does not brake the vehicle.
        """
        position_compute(pos, vel, pos_sp, vel_sp, acc_sp, float(age), float(dt), self.params, self.integral,
                         self.force, self.saturated, self.target, self.free, self.vel_error)
        return self.force
