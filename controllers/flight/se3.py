"""The geometric tracking controller on SE(3) (Lee, Leok, McClamroch, CDC 2010; RotorPy's default).

One loop at `RATE_HZ`, every physics step, vectorised over n UAVs; it outputs collective thrust and
body torques, which the simulator's mixer allocates to the rotors with its saturation priority.

    e_x = x - x_d,  e_v = v - v_d                                    (world, z up)
    F   = m (-k_x sat(e_x) - k_v e_v - k_i int e_x + a_d + g e3)       (then tilt and thrust limits)
    b3d = F / |F|,  b2d = b3d x b1c / |b3d x b1c|,  b1d = b2d x b3d,  b1c = (cos psi, sin psi, 0)
    R_d = [b1d b2d b3d]
    f   = F . R e3                                                    (collective thrust)
    e_R = vee(R_d^T R - R^T R_d) / 2,  e_W = W - R^T R_d W_d,  W_d = 0
    M   = J (-k_R e_R - k_W e_W) + W x J W                            (body torques)

As in RotorPy the desired body rate W_d is zero (the planner gives no jerk). Gains are in
acceleration units (1/s^2, 1/s) and are multiplied by the mass and the inertia, so they carry over
to an airframe of the same agility. Practical additions to the paper's law, the first two as the
cascade's: the position error is clipped per axis so that it alone asks for at most `v_max` of
approach speed, and the thrust vector is limited in tilt and total thrust before the attitude is
formed (`swarm_mj.controllers.flight.position.limit_thrust_vector`); the desired heading is kept within
`yaw_error_max_deg` of the current one (a large yaw and a tilt at once otherwise follow a geodesic
that tilts far beyond the limit); and an integral of the position error
(as in Lee et al.'s later robust version), integrated only within `i_zone_m` of the setpoint so that
steps and approaches do not wind it up: it removes the steady error of drag, wind and a weak rotor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .position import limit_thrust_vector
from .vehicle import GRAVITY, VehicleParams
from ..protocols import THRUST_TORQUES, Setpoints, StateEstimate

RATE_HZ = 500


@dataclass(frozen=True)
class SE3Gains:
    """Per axis: position gains per world axis (x, y, z), attitude gains per body axis (roll, pitch, yaw)."""

    kx: tuple[float, float, float] = (6.5, 6.5, 8.0)  # 1/s^2: position error -> acceleration
    kv: tuple[float, float, float] = (4.0, 4.0, 5.0)  # 1/s: velocity error -> acceleration
    ki: tuple[float, float, float] = (5.0, 5.0, 6.0)  # 1/s^3: integral of position error -> acceleration
    i_max: float = 2.0  # m/s^2, clamp of the integral term
    i_zone_m: float = 0.15  # m: the position error is integrated where it is below this, per axis ...
    i_stuck_mps: float = 0.2  # ... or, clipped to i_zone_m, where the velocity error is below this
    v_max: float = 4.0  # m/s: the position error is clipped to v_max kv / kx per axis
    kR: tuple[float, float, float] = (150.0, 150.0, 12.0)  # 1/s^2: attitude error -> angular acceleration
    kW: tuple[float, float, float] = (20.0, 20.0, 6.0)  # 1/s: body-rate error -> angular acceleration
    tilt_max_deg: float = 40.0
    yaw_error_max_deg: float = 60.0  # the desired heading is kept within this of the current one
    thrust_frac_max: float = 0.9  # of 4 * thrust_max: headroom left for the torques
    thrust_frac_min: float = 0.1  # of m g, so the attitude stays defined


class SE3Controller:
    """`swarm_mj.controllers.protocols.Controller`: rate_hz 500, output collective thrust + body torques."""

    name = "se3"
    rate_hz = RATE_HZ
    output = THRUST_TORQUES

    def __init__(self, gains: SE3Gains = SE3Gains()) -> None:
        self.gains = gains
        self.n = 0

    def reset(self, vehicle: VehicleParams, state: StateEstimate) -> None:
        g, n = self.gains, state.n
        self.vehicle, self.n = vehicle, n
        self._kx, self._kv, self._ki = np.array(g.kx), np.array(g.kv), np.array(g.ki)
        self._ex_max = g.v_max * self._kv / self._kx
        self._J = np.array(vehicle.inertia)
        self._kR = np.array(g.kR) * self._J  # N m per unit of e_R
        self._kW = np.array(g.kW) * self._J  # N m per rad/s
        self._f_max = g.thrust_frac_max * 4.0 * vehicle.thrust_max
        self._fz_min = g.thrust_frac_min * vehicle.weight
        self._tan_tilt = float(np.tan(np.radians(g.tilt_max_deg)))
        self._dt = 1.0 / self.rate_hz
        self._yaw_err_max = np.radians(g.yaw_error_max_deg)
        self.integral = np.zeros((n, 3))  # m s, integral of the position error
        self.force = np.zeros((n, 3))  # N, world: the limited thrust vector
        self.saturated = np.zeros(n, dtype=bool)  # the thrust vector was limited this tick
        self.R = np.zeros((n, 3, 3))  # body to world, from the estimate
        self.Rd = np.zeros((n, 3, 3))  # desired attitude
        self.e_R = np.zeros((n, 3))
        self.out = np.zeros((n, 4))  # [f, Mx, My, Mz]
        self._jw = np.zeros((n, 3))

    def compute(self, t: float, state: StateEstimate, sp: Setpoints) -> np.ndarray:
        """State estimate and setpoints -> (n, 4): collective thrust N, body torques N m."""
        g, m = self.gains, self.vehicle.mass
        ex = np.clip(state.pos - sp.pos_sp, -self._ex_max, self._ex_max)
        ev = state.vel - sp.vel_sp
        f = self.force
        if g.ki[0] or g.ki[1] or g.ki[2]:
            # conditional integration: not while the thrust vector is limited (no wind-up)
            # conditional integration: near the setpoint, or (clipped to the zone) while the vehicle is
            # stuck away from it; not during a step or an approach, which would wind it up into an
            # overshoot, and not while the thrust vector is limited
            near = ((np.abs(ex) < g.i_zone_m) | (np.abs(ev) < g.i_stuck_mps)) & ~self.saturated[:, None]
            self.integral += np.clip(ex, -g.i_zone_m, g.i_zone_m) * (self._dt * near)
            np.clip(self.integral, -g.i_max / np.maximum(self._ki, 1e-12), g.i_max / np.maximum(self._ki, 1e-12),
                    out=self.integral)
            np.multiply(self.integral, -self._ki, out=f)
        else:
            f[:] = 0.0
        f -= self._kx * ex
        f -= self._kv * ev
        f += sp.acc_sp
        f[:, 2] += GRAVITY
        f *= m
        limit_thrust_vector(f, self._f_max, self._fz_min, self._tan_tilt, self.saturated)

        R = quat_to_matrix(state.quat, self.R)
        # the heading asked for is at most yaw_error_max from the current one: a geodesic through a
        # near-180 deg yaw error and a tilt at once would tilt the vehicle far beyond the tilt limit
        yaw_now = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        yaw_err = np.remainder(sp.yaw_sp - yaw_now + np.pi, 2 * np.pi) - np.pi
        Rd = desired_attitude(f, yaw_now + np.clip(yaw_err, -self._yaw_err_max, self._yaw_err_max), self.Rd)
        out = self.out
        np.einsum("ij,ij->i", f, R[:, :, 2], out=out[:, 0])  # F . b3
        np.maximum(out[:, 0], 0.0, out=out[:, 0])
        a = np.einsum("nji,njk->nik", Rd, R)  # R_d^T R
        e_R = self.e_R
        e_R[:, 0] = 0.5 * (a[:, 2, 1] - a[:, 1, 2])  # vee of the skew part of R_d^T R
        e_R[:, 1] = 0.5 * (a[:, 0, 2] - a[:, 2, 0])
        e_R[:, 2] = 0.5 * (a[:, 1, 0] - a[:, 0, 1])
        w = state.omega
        M = out[:, 1:4]
        np.multiply(e_R, -self._kR, out=M)
        M -= self._kW * w
        M += cross(w, self._J * w, self._jw)  # gyroscopic term W x J W
        return out


def quat_to_matrix(q: np.ndarray, out: np.ndarray) -> np.ndarray:
    """(n, 4) wxyz -> (n, 3, 3) body-to-world rotation matrices, into `out`."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out[:, 0, 0] = 1 - 2 * (y * y + z * z)
    out[:, 0, 1] = 2 * (x * y - w * z)
    out[:, 0, 2] = 2 * (x * z + w * y)
    out[:, 1, 0] = 2 * (x * y + w * z)
    out[:, 1, 1] = 1 - 2 * (x * x + z * z)
    out[:, 1, 2] = 2 * (y * z - w * x)
    out[:, 2, 0] = 2 * (x * z - w * y)
    out[:, 2, 1] = 2 * (y * z + w * x)
    out[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (n, 3) arrays, into `out` (np.cross costs ten times as much for small n)."""
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    bx, by, bz = b[:, 0], b[:, 1], b[:, 2]
    out[:, 0] = ay * bz - az * by
    out[:, 1] = az * bx - ax * bz
    out[:, 2] = ax * by - ay * bx
    return out


def desired_attitude(force: np.ndarray, yaw: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Thrust vector (n, 3) and yaw (n,) -> R_d (n, 3, 3): body z along the force, body x toward the yaw."""
    b3 = out[:, :, 2]
    np.divide(force, np.sqrt(np.einsum("ij,ij->i", force, force))[:, None], out=b3)
    c, s = np.cos(yaw), np.sin(yaw)
    b2 = out[:, :, 1]  # b3 x (cos yaw, sin yaw, 0)
    b2[:, 0] = -b3[:, 2] * s
    b2[:, 1] = b3[:, 2] * c
    b2[:, 2] = b3[:, 0] * s - b3[:, 1] * c
    b2 /= np.sqrt(np.einsum("ij,ij->i", b2, b2))[:, None]  # singular only with the thrust horizontal (tilt-limited)
    cross(b2, b3, out[:, :, 0])
    return out
