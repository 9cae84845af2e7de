"""The cascade compiled: the same position, attitude, rate loops and mixer as the NumPy modules, as
numba functions (on-disk cache) that work in place on the NumPy controller's own arrays.

`CascadedController` (NumPy) stays the reference and owns every state array; `CompiledCascade` wraps
one and ticks it through `cascade_tick`, so the two can be swapped mid-flight and compared tick by
tick (tests/test_compiled.py: same rotor commands to 1e-9). The formulas and their order of operations
follow `position.py`, `attitude.py`, `rate.py` and `mixer.py` line by line, including the NumPy
code's global branches (the saturation path is entered for all UAVs when any rotor of any UAV leaves
its range; the anti-windup hold uses the mixer's last `saturated` mask). Matrix products are sums in
index order where NumPy calls BLAS, so results agree to rounding (~1e-15 relative), not bit for bit.

`swarm_mj.engine` calls `cascade_tick` from inside its compiled physics loop; `tick` here is for
tests and for callers without MuJoCo.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from controllers.flight.attitude import _BODY_Z, _CONJ_LEFT
from controllers.flight.cascade import CascadedController
from controllers.flight.vehicle import GRAVITY

# indices into the float parameter vector (see `CompiledCascade.params`)
P_KP, P_KV, P_KI = 0, 3, 6
P_IMAX, P_VCORR, P_TAN, P_FMAX_POS, P_FZMIN, P_MASS, P_G = 9, 10, 11, 12, 13, 14, 15
P_KP2, P_RMAX, P_KRED = 16, 19, 22
P_RATE_IMAX, P_FMAX, P_SHARE, P_POS_DT = 24, 25, 26, 27
N_PARAMS = 28


@njit(cache=True, inline="always")
def _mn(a, b):
    """np.minimum for scalars: NaN wins."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a < b else b


@njit(cache=True, inline="always")
def _mx(a, b):
    """np.maximum for scalars: NaN wins."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a > b else b


@njit(cache=True)
def position_compute(pos, vel, pos_sp, vel_sp, acc_sp, age, P, integral, force, saturated, target, free, ev):
    """controllers.flight.position.PositionController.compute + _limit, in place."""
    n = pos.shape[0]
    vmax, imax, dt = P[P_VCORR], P[P_IMAX], P[P_POS_DT]
    fmax, fzmin, tan_t, mass, g = P[P_FMAX_POS], P[P_FZMIN], P[P_TAN], P[P_MASS], P[P_G]
    fmax2 = fmax * fmax
    for i in range(n):
        for j in range(3):
            if age > 0.0:
                t = acc_sp[i, j] * (0.5 * age)
                t += vel_sp[i, j]
                t *= age
                t += pos_sp[i, j]
            else:
                t = pos_sp[i, j]
            target[i, j] = t
            e = (t - pos[i, j]) * P[P_KP + j]
            e = _mx(_mn(e, vmax), -vmax)
            e += vel_sp[i, j]
            e -= vel[i, j]
            ev[i, j] = e
            inc = e * (P[P_KI + j] * dt)
            inc *= free[i, 0]
            s = integral[i, j] + inc
            integral[i, j] = _mx(_mn(s, imax), -imax)
            f = e * P[P_KV + j]
            f += integral[i, j]
            f += acc_sp[i, j]
            if j == 2:
                f += g
            force[i, j] = f * mass
        fz = force[i, 2]
        z_limited = (fz > fmax) or (fz < fzmin)
        fz = _mx(_mn(fz, fmax), fzmin)
        force[i, 2] = fz
        h = np.hypot(force[i, 0], force[i, 1])
        h_max = _mn(fz * tan_t, np.sqrt(_mx(fmax2 - fz * fz, 0.0)))
        over = h > h_max
        saturated[i] = over or z_limited
        free[i, 0] = 0.0 if saturated[i] else 1.0
        if over:
            scale = h_max / h
            force[i, 0] *= scale
            force[i, 1] *= scale


@njit(cache=True)
def attitude_set_target(force, yaw_sp, q_sp, thrust_norm):
    """controllers.flight.attitude.attitude_setpoint + AttitudeController.set_target, in place."""
    for i in range(force.shape[0]):
        f0, f1, f2 = force[i, 0], force[i, 1], force[i, 2]
        nn = f0 * f0 + f1 * f1 + f2 * f2
        inv = 1.0 / np.sqrt(nn)
        bx, by, bz = f0 * inv, f1 * inv, f2 * inv
        y = yaw_sp[i]
        c, s = np.cos(y), np.sin(y)
        ch, sh = np.cos(0.5 * y), np.sin(0.5 * y)
        wt = 1.0 + bz
        xt = s * bx - c * by
        yt = c * bx + s * by
        norm = 1.0 / np.sqrt(wt * wt + xt * xt + yt * yt)
        q_sp[i, 0] = ch * wt * norm
        q_sp[i, 1] = (ch * xt - sh * yt) * norm
        q_sp[i, 2] = (ch * yt + sh * xt) * norm
        q_sp[i, 3] = sh * wt * norm
        thrust_norm[i] = np.sqrt(nn)


@njit(cache=True)
def attitude_compute(quat, q_sp, thrust_norm, P, conj_left, body_z, X):
    """controllers.flight.attitude.AttitudeController.compute: rate_sp -> X[:, 0:3], collective -> X[:, 12]."""
    lq = np.empty(16)
    qe = np.empty(4)
    vq = np.empty(12)
    v = np.empty(3)
    kp2z = P[P_KP2 + 2]
    for i in range(quat.shape[0]):
        for c in range(16):
            a = 0.0
            for r in range(4):
                a += quat[i, r] * conj_left[r, c]
            lq[c] = a
        for r in range(4):
            a = 0.0
            for c in range(4):
                a += lq[4 * r + c] * q_sp[i, c]
            qe[r] = a
        for c in range(12):
            a = 0.0
            for r in range(4):
                a += qe[r] * body_z[r, c]
            vq[c] = a
        for r in range(3):
            a = 0.0
            for c in range(4):
                a += vq[4 * r + c] * qe[c]
            v[r] = a
        inv = 1.0 / np.sqrt(_mx(2.0 + 2.0 * v[2], 1e-9))
        r0 = v[1] * P[P_KRED] * inv
        r1 = v[0] * P[P_KRED + 1] * inv
        r2 = qe[3] * np.copysign(kp2z, qe[0])  # yaw, the short way round
        X[i, 0] = _mx(_mn(r0, P[P_RMAX]), -P[P_RMAX])
        X[i, 1] = _mx(_mn(r1, P[P_RMAX + 1]), -P[P_RMAX + 1])
        X[i, 2] = _mx(_mn(r2, P[P_RMAX + 2]), -P[P_RMAX + 2])
        X[i, 12] = _mx(thrust_norm[i] * v[2], 0.0)


@njit(cache=True)
def _prioritise(share, rp, y, fmax, out):
    """controllers.flight.mixer.Mixer._prioritise for one UAV: rp, y (4,) -> out (4,)."""
    lo, hi = rp[0], rp[0]
    for j in range(1, 4):
        lo = _mn(lo, rp[j])
        hi = _mx(hi, rp[j])
    s = _mn(1.0, fmax / _mx(hi - lo, 1e-12))
    lo *= s
    hi *= s
    base = _mn(_mx(share, -lo), fmax - hi)
    ratio_min = np.inf
    for j in range(4):
        out[j] = rp[j] * s + base
    for j in range(4):
        room = fmax - out[j] if y[j] > 0.0 else out[j]
        ratio = _mx(room, 0.0) / _mx(abs(y[j]), 1e-12)
        ratio_min = _mn(ratio_min, ratio) if j else ratio
    k = _mn(ratio_min, 1.0)
    for j in range(4):
        f = out[j] + y[j] * k
        out[j] = _mn(_mx(f, 0.0), fmax)


@njit(cache=True)
def rate_and_mixer(omega, X, P, w_f, w_rp, w_y, w_i, f_rp, f_y, mix_sat, out):
    """controllers.flight.cascade rate-loop step: X -> rotor thrusts `out` (n, 4), then RateController.advance."""
    n = X.shape[0]
    fmax, share = P[P_FMAX], P[P_SHARE]
    lo, hi = np.inf, -np.inf
    nan = False
    for i in range(n):
        for j in range(3):
            X[i, 3 + j] = omega[i, j]
        for c in range(4):
            a = 0.0
            for r in range(13):
                a += X[i, r] * w_f[r, c]
            out[i, c] = a
            if a != a:
                nan = True
            lo = min(lo, a)
            hi = max(hi, a)
    hold = False
    if not nan and (lo < 0.0 or hi > fmax):  # NumPy: f.min() < 0 or f.max() > f_max (False with a NaN)
        hold = True
        lo2, hi2 = np.inf, -np.inf
        nan2 = False
        for i in range(n):
            for c in range(4):
                a = 0.0
                b = 0.0
                for r in range(13):
                    a += X[i, r] * w_rp[r, c]
                    b += X[i, r] * w_y[r, c]
                f_rp[i, c] = a
                f_y[i, c] = b
                out[i, c] = a + b
                if out[i, c] != out[i, c]:
                    nan2 = True
                lo2 = min(lo2, out[i, c])
                hi2 = max(hi2, out[i, c])
        if nan2 or lo2 < 0.0 or hi2 > fmax:  # Mixer.combine: f.min() >= 0 and f.max() <= f_max returns early
            rp = np.empty(4)
            pr = np.empty(4)
            for i in range(n):
                rmin, rmax = out[i, 0], out[i, 0]
                for c in range(1, 4):
                    rmin = _mn(rmin, out[i, c])
                    rmax = _mx(rmax, out[i, c])
                bad = rmin < 0.0 or rmax > fmax
                mix_sat[i] = bad
                if bad:
                    sh = X[i, 12] * share
                    for c in range(4):
                        rp[c] = f_rp[i, c] - sh
                    _prioritise(sh, rp, f_y[i], fmax, pr)
                    for c in range(4):
                        out[i, c] = pr[c]
    imax = P[P_RATE_IMAX]
    inew = np.empty(3)
    for i in range(n):
        for c in range(3):
            a = 0.0
            for r in range(13):
                a += X[i, r] * w_i[r, c]
            inew[c] = X[i, 6 + c] if hold and mix_sat[i] else a
        for c in range(3):
            X[i, 6 + c] = _mx(_mn(inew[c], imax), -imax)
        for c in range(3):
            X[i, 9 + c] = X[i, 3 + c]


@njit(cache=True)
def cascade_tick(k, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, age, P, I, S):
    """CascadedController.tick(k, ...) on the arrays of S (see `CompiledCascade.state`); I = (att_every, pos_every)."""
    (X, w_f, w_rp, w_y, w_i, f_rp, f_y, mix_sat, out, p_int, p_force, p_sat, p_target, p_free, p_ev,
     q_sp, thrust_norm, conj_left, body_z) = S
    if k % I[1] == 0:
        position_compute(pos, vel, pos_sp, vel_sp, acc_sp, age, P, p_int, p_force, p_sat, p_target, p_free, p_ev)
        attitude_set_target(p_force, yaw_sp, q_sp, thrust_norm)
    if k % I[0] == 0:
        attitude_compute(quat, q_sp, thrust_norm, P, conj_left, body_z, X)
    rate_and_mixer(omega, X, P, w_f, w_rp, w_y, w_i, f_rp, f_y, mix_sat, out)


class CompiledCascade:
    """The compiled twin of a `CascadedController`: same state arrays, `tick` through `cascade_tick`."""

    def __init__(self, ctl: CascadedController) -> None:
        self.ctl = ctl
        pc, ac, rc, mx = ctl.position, ctl.attitude, ctl.rate, ctl.mixer
        g = pc.gains
        P = np.zeros(N_PARAMS)
        P[P_KP:P_KP + 3], P[P_KV:P_KV + 3], P[P_KI:P_KI + 3] = pc._kp, pc._kv, pc._ki
        P[P_IMAX], P[P_VCORR], P[P_TAN] = g.i_max, g.v_corr_max, pc._tan_tilt
        P[P_FMAX_POS], P[P_FZMIN], P[P_MASS], P[P_G] = pc._f_max, pc._fz_min, ctl.vehicle.mass, GRAVITY
        P[P_KP2:P_KP2 + 3], P[P_RMAX:P_RMAX + 3], P[P_KRED:P_KRED + 2] = ac._kp2, ac._rmax, ac._k_red
        P[P_RATE_IMAX], P[P_FMAX], P[P_SHARE], P[P_POS_DT] = rc._imax, mx.f_max, mx.share, ctl._pos_dt
        self.params = P
        self.ints = np.array([ctl.att_every, ctl.pos_every], np.int64)
        # The attitude stage's outputs are views of the rate PID's X (columns 0:3 and 12): X carries them.
        assert ac.rate_sp.base is rc.X and ac.collective.base is rc.X
        self.state = (rc.X, ctl._w_f, ctl._w_rp, ctl._w_y, rc.W_I, ctl._f_rp, ctl._f_y, mx.saturated, mx.thrust,
                      pc.integral, pc.force, pc.saturated, pc.target, pc._free, pc._ev, ac.q_sp, ac.thrust_norm,
                      _CONJ_LEFT, _BODY_Z)

    def tick(self, k: int, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, setpoint_age: float = 0.0):
        cascade_tick(k, pos, vel, quat, omega, pos_sp, vel_sp, acc_sp, yaw_sp, float(setpoint_age),
                     self.params, self.ints, self.state)
        return self.ctl.mixer.thrust
