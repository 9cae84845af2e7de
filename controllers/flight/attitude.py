"""Thrust vector and yaw -> attitude setpoint -> attitude P on the quaternion error -> body rates.

Runs at `LoopRates.attitude_hz` (`swarm_mj.controllers.flight.rates`). The desired attitude is the yaw rotation followed by the smallest tilt that
points the body z axis along the thrust vector (singular only upside down, which the position
stage's tilt limit excludes):

    q_sp = q_yaw(psi) * q_tilt,   q_tilt = normalise([1 + v_z, -v_y, v_x, 0]),   v = Rz(-psi) F / |F|.

The error rotation in the body frame is q_e = conj(q) * q_sp. Tilt is corrected first, as PX4's
reduced attitude: with v the desired thrust axis seen from the body (the z axis of q_e), the roll
and pitch rates come from the shortest rotation e3 -> v, q_red = normalise([1 + v_z, -v_y, v_x, 0]),
so a large yaw error never weakens the tilt correction; the yaw rate comes from q_e's z part, taken
the short way round. Rates are 2 K (q_red_x, q_red_y, sign(w_e) z_e), clipped to the rate limits. Collective thrust is
the thrust vector projected on the *current* body z axis, so a tilted vehicle does not climb while
it rights itself.

`attitude_target` and `attitude_compute` (numba, in place) are the one body of the loop;
`AttitudeController` owns the buffers and its public parameter record `params` (indices `P_*`). The
independent derivation, vectorised NumPy with the quadratic forms below, is in
tests/oracles/cascade_numpy.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .mixer import mn, mx

# the parameter record `AttitudeController.params`: indices of its float slots
P_KRED, P_RMAX, P_KP2Z = 0, 2, 5  # (-2 K_roll, 2 K_pitch), the rate limits (3,), 2 K_yaw
N_PARAMS = 6


# conj(q) * p = L(q) @ p, with L(q) = (q @ CONJ_LEFT).reshape(4, 4) for q in wxyz.
CONJ_LEFT = np.zeros((4, 16))
for _row, _signs in enumerate(
    [((0, 1), (1, 1), (2, 1), (3, 1)),  # w_e = w pw + x px + y py + z pz
     ((1, -1), (0, 1), (3, 1), (2, -1)),  # x_e = -x pw + w px + z py - y pz
     ((2, -1), (3, -1), (0, 1), (1, 1)),  # y_e = -y pw - z px + w py + x pz
     ((3, -1), (2, 1), (1, -1), (0, 1))]  # z_e = -z pw + y px - x py + w pz
):
    for _col, (_qi, _s) in enumerate(_signs):
        CONJ_LEFT[_qi, 4 * _row + _col] = _s


# Body z axis of q: (2(xz + wy), 2(yz - wx), w^2 - x^2 - y^2 + z^2) = (q @ BODY_Z).reshape(3, 4) @ q.
BODY_Z = np.zeros((4, 12))
for _k, _terms in enumerate([((1, 3, 2.0), (0, 2, 2.0)), ((2, 3, 2.0), (0, 1, -2.0)),
                             ((0, 0, 1.0), (1, 1, -1.0), (2, 2, -1.0), (3, 3, 1.0))]):
    for _a, _b, _c in _terms:
        BODY_Z[_a, 4 * _k + _b] = _c


@dataclass(frozen=True)
class AttitudeGains:
    kp: tuple[float, float, float] = (8.0, 8.0, 3.0)  # 1/s: error angle -> body rate (roll, pitch, yaw)
    # rad/s: roll/pitch 220 deg/s as PX4; yaw 103 deg/s, not PX4's 200: the X2's yaw authority at hover is
    # only 4 * 0.0201 m * 3.25 N = 0.26 N m (4 rad/s^2), and a faster yaw overshoots a 90 deg step by 30 %.
    rate_max: tuple[float, float, float] = (3.84, 3.84, 1.8)


@njit(cache=True)
def attitude_target(force, yaw_sp, q_sp, thrust_norm):
    """Thrust vector (n, 3) N world and yaw (n,) rad -> desired attitude q_sp (n, 4) wxyz and |F|
    thrust_norm (n,), in place. Runs with the position loop (the thrust vector changes only there)."""
    for i in range(force.shape[0]):
        f0, f1, f2 = force[i, 0], force[i, 1], force[i, 2]
        nn = f0 * f0 + f1 * f1 + f2 * f2
        inv = 1.0 / np.sqrt(nn)
        bx, by, bz = f0 * inv, f1 * inv, f2 * inv
        y = yaw_sp[i]
        c, s = np.cos(y), np.sin(y)
        ch, sh = np.cos(0.5 * y), np.sin(0.5 * y)
        wt = 1.0 + bz
        xt = s * bx - c * by  # -v_y
        yt = c * bx + s * by  # v_x
        norm = 1.0 / np.sqrt(wt * wt + xt * xt + yt * yt)
        q_sp[i, 0] = ch * wt * norm
        q_sp[i, 1] = (ch * xt - sh * yt) * norm
        q_sp[i, 2] = (ch * yt + sh * xt) * norm
        q_sp[i, 3] = sh * wt * norm
        thrust_norm[i] = np.sqrt(nn)


@njit(cache=True)
def attitude_compute(quat, q_sp, thrust_norm, P, rate_sp, collective):
    """quat (n, 4) wxyz -> rate_sp (n, 3) rad/s body toward q_sp, and collective (n,) N: the thrust
    vector projected on the current body z axis; in place."""
    lq = np.empty(16)
    qe = np.empty(4)
    vq = np.empty(12)
    v = np.empty(3)
    kp2z = P[P_KP2Z]
    for i in range(quat.shape[0]):
        for c in range(16):  # conj(q) as a matrix
            a = 0.0
            for r in range(4):
                a += quat[i, r] * CONJ_LEFT[r, c]
            lq[c] = a
        for r in range(4):  # q_e = conj(q) * q_sp
            a = 0.0
            for c in range(4):
                a += lq[4 * r + c] * q_sp[i, c]
            qe[r] = a
        for c in range(12):  # the desired thrust axis in body coordinates: q_e's z axis
            a = 0.0
            for r in range(4):
                a += qe[r] * BODY_Z[r, c]
            vq[c] = a
        for r in range(3):
            a = 0.0
            for c in range(4):
                a += vq[4 * r + c] * qe[c]
            v[r] = a
        # q_red = [1 + v_z, -v_y, v_x, 0] / sqrt(2 + 2 v_z), since |v| = 1
        inv = 1.0 / np.sqrt(mx(2.0 + 2.0 * v[2], 1e-9))
        r0 = v[1] * P[P_KRED] * inv
        r1 = v[0] * P[P_KRED + 1] * inv
        r2 = qe[3] * np.copysign(kp2z, qe[0])  # yaw, the short way round
        rate_sp[i, 0] = mx(mn(r0, P[P_RMAX]), -P[P_RMAX])
        rate_sp[i, 1] = mx(mn(r1, P[P_RMAX + 1]), -P[P_RMAX + 1])
        rate_sp[i, 2] = mx(mn(r2, P[P_RMAX + 2]), -P[P_RMAX + 2])
        collective[i] = mx(thrust_norm[i] * v[2], 0.0)  # F . body_z = |F| v_z


class AttitudeController:
    """Stateless apart from its buffers; vectorised over n UAVs."""

    def __init__(self, n: int, gains: AttitudeGains = AttitudeGains()) -> None:
        self.gains = gains
        self.n = n
        kp2 = 2.0 * np.array(gains.kp)
        P = np.zeros(N_PARAMS)  # the parameter record the kernel reads
        P[P_KRED:P_KRED + 2], P[P_RMAX:P_RMAX + 3], P[P_KP2Z] = (-kp2[0], kp2[1]), gains.rate_max, kp2[2]
        self.params = P
        self.rate_sp = np.zeros((n, 3))  # rad/s, body: the output (the cascade points it into the rate PID)
        self.collective = np.zeros(n)  # N: the output (the cascade points it into the rate PID too)
        self.q_sp = np.zeros((n, 4))  # wxyz, the attitude setpoint
        self.q_sp[:, 0] = 1.0
        self.thrust_norm = np.zeros(n)  # N, |F| of the last thrust vector

    def reset(self) -> None:
        self.rate_sp[:] = 0.0
        self.collective[:] = 0.0
        self.q_sp[:] = (1.0, 0.0, 0.0, 0.0)

    def set_target(self, force: np.ndarray, yaw_sp: np.ndarray) -> None:
        """New thrust vector (n, 3) N world and yaw (n,) rad from the position loop."""
        attitude_target(force, np.ascontiguousarray(yaw_sp, float), self.q_sp, self.thrust_norm)

    def compute(self, quat: np.ndarray) -> np.ndarray:
        """quat (n, 4) wxyz -> rate_sp (n, 3) rad/s body, toward the target of `set_target`.

        Also sets `collective` (n,) N: the thrust vector projected on the current body z axis.
        """
        attitude_compute(quat, self.q_sp, self.thrust_norm, self.params, self.rate_sp, self.collective)
        return self.rate_sp
