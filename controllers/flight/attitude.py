"""Thrust vector and yaw -> attitude setpoint -> attitude P on the quaternion error -> body rates.

Runs at `LoopRates.attitude_hz` (`controllers.flight.rates`). The desired attitude is the yaw rotation followed by the smallest tilt that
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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


# conj(q) * p = L(q) @ p, with L(q) = (q @ _CONJ_LEFT).reshape(4, 4) for q in wxyz.
_CONJ_LEFT = np.zeros((4, 16))
for _row, _signs in enumerate(
    [((0, 1), (1, 1), (2, 1), (3, 1)),  # w_e = w pw + x px + y py + z pz
     ((1, -1), (0, 1), (3, 1), (2, -1)),  # x_e = -x pw + w px + z py - y pz
     ((2, -1), (3, -1), (0, 1), (1, 1)),  # y_e = -y pw - z px + w py + x pz
     ((3, -1), (2, 1), (1, -1), (0, 1))]  # z_e = -z pw + y px - x py + w pz
):
    for _col, (_qi, _s) in enumerate(_signs):
        _CONJ_LEFT[_qi, 4 * _row + _col] = _s


# Body z axis of q: (2(xz + wy), 2(yz - wx), w^2 - x^2 - y^2 + z^2) = (q @ _BODY_Z).reshape(3, 4) @ q.
_BODY_Z = np.zeros((4, 12))
for _k, _terms in enumerate([((1, 3, 2.0), (0, 2, 2.0)), ((2, 3, 2.0), (0, 1, -2.0)),
                             ((0, 0, 1.0), (1, 1, -1.0), (2, 2, -1.0), (3, 3, 1.0))]):
    for _a, _b, _c in _terms:
        _BODY_Z[_a, 4 * _k + _b] = _c


@dataclass(frozen=True)
class AttitudeGains:
    kp: tuple[float, float, float] = (8.0, 8.0, 3.0)  # 1/s: error angle -> body rate (roll, pitch, yaw)
    # rad/s: roll/pitch 220 deg/s as PX4; yaw 103 deg/s, not PX4's 200: the X2's yaw authority at hover is
    # only 4 * 0.0201 m * 3.25 N = 0.26 N m (4 rad/s^2), and a faster yaw overshoots a 90 deg step by 30 %.
    rate_max: tuple[float, float, float] = (3.84, 3.84, 1.8)


def attitude_setpoint(force: np.ndarray, yaw_sp: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Thrust vector (n, 3) N world and yaw (n,) rad -> desired attitude (n, 4) wxyz, into `out`.

    Runs with the position loop (the thrust vector changes only there), not at the attitude rate.
    """
    inv = 1.0 / np.sqrt(np.einsum("ij,ij->i", force, force))
    bx, by, bz = force[:, 0] * inv, force[:, 1] * inv, force[:, 2] * inv
    c, s = np.cos(yaw_sp), np.sin(yaw_sp)
    ch, sh = np.cos(0.5 * yaw_sp), np.sin(0.5 * yaw_sp)
    wt = 1.0 + bz
    xt = s * bx - c * by  # -v_y
    yt = c * bx + s * by  # v_x
    norm = 1.0 / np.sqrt(wt * wt + xt * xt + yt * yt)
    out[:, 0] = ch * wt
    out[:, 1] = ch * xt - sh * yt
    out[:, 2] = ch * yt + sh * xt
    out[:, 3] = sh * wt
    out *= norm[:, None]
    return out


class AttitudeController:
    """Stateless apart from its buffers; vectorised over n UAVs."""

    def __init__(self, n: int, gains: AttitudeGains = AttitudeGains()) -> None:
        self.gains = gains
        self.n = n
        self._kp2 = 2.0 * np.array(gains.kp)
        self._rmax = np.array(gains.rate_max)
        self.rate_sp = np.zeros((n, 3))  # rad/s, body: the output (the cascade points it into the rate PID)
        self.collective = np.zeros(n)  # N: the output (the cascade points it into the rate PID too)
        self.q_sp = np.zeros((n, 4))  # wxyz, the attitude setpoint
        self.q_sp[:, 0] = 1.0
        self._lq = np.zeros((n, 16))
        self._qe = np.zeros((n, 4, 1))  # q_e as a column, for the quadratic forms
        self._k_red = np.array([-self._kp2[0], self._kp2[1]])
        self._vq = np.zeros((n, 12))
        self._v = np.zeros((n, 3, 1))
        self.thrust_norm = np.zeros(n)  # N, |F| of the last thrust vector

    def reset(self) -> None:
        self.rate_sp[:] = 0.0
        self.collective[:] = 0.0
        self.q_sp[:] = (1.0, 0.0, 0.0, 0.0)

    def set_target(self, force: np.ndarray, yaw_sp: np.ndarray) -> None:
        """New thrust vector (n, 3) N world and yaw (n,) rad from the position loop."""
        attitude_setpoint(force, yaw_sp, self.q_sp)
        np.sqrt(np.einsum("ij,ij->i", force, force), out=self.thrust_norm)

    def compute(self, quat: np.ndarray) -> np.ndarray:
        """quat (n, 4) wxyz -> rate_sp (n, 3) rad/s body, toward the target of `set_target`.

        Also sets `collective` (n,) N: the thrust vector projected on the current body z axis.
        """
        n = self.n
        np.matmul(quat, _CONJ_LEFT, out=self._lq)
        np.matmul(self._lq.reshape(n, 4, 4), self.q_sp[:, :, None], out=self._qe)
        qe = self._qe[:, :, 0]
        # desired thrust axis in body coordinates: the z axis of q_e, as a quadratic form in q_e
        np.matmul(qe, _BODY_Z, out=self._vq)
        v = np.matmul(self._vq.reshape(n, 3, 4), self._qe, out=self._v)[:, :, 0]
        # q_red = [1 + v_z, -v_y, v_x, 0] / sqrt(2 + 2 v_z), since |v| = 1
        inv = 1.0 / np.sqrt(np.maximum(2.0 + 2.0 * v[:, 2], 1e-9))
        r = self.rate_sp
        np.multiply(v[:, 1::-1], self._k_red, out=r[:, 0:2])  # (v_y, v_x) * (-2 K_roll, 2 K_pitch)
        r[:, 0:2] *= inv[:, None]
        np.multiply(qe[:, 3], np.copysign(self._kp2[2], qe[:, 0]), out=r[:, 2])  # yaw, the short way round
        np.minimum(self.rate_sp, self._rmax, out=self.rate_sp)
        np.maximum(self.rate_sp, -self._rmax, out=self.rate_sp)
        # F . body_z = |F| (desired axis . current axis) = |F| v_z
        np.multiply(self.thrust_norm, v[:, 2], out=self.collective)
        np.maximum(self.collective, 0.0, out=self.collective)
        return self.rate_sp
