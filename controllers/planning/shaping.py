"""Reference shaping: the velocity reference tracks the field's desired velocity with bounded jerk.

The field's desired velocity v_des jumps (a repulsion switching in, a stopping limit binding, the
start from rest). A reference that only slews v_ref toward it at |a| <= accel_max changes its
acceleration instantly: the acceleration feed-forward and the attitude setpoint step, the rate
loop asks for full torque and a rotor runs into 0 N. `JerkLimitedShaper` makes the reference's
acceleration continuous as well:

    e   = v_des - v_ref                                   (velocity error, per UAV)
    e_p = e - a |a| / (2 j_max)                           (the error left once a is ramped to 0)
    a*  = e_p / |e_p| * min(a_max, sqrt(2 j_max |e_p|), |e_p| / tau)
    a  <- a + sat(a* - a, j_max dt);   v_ref <- v_ref + a dt

sqrt(2 j |e_p|) is the braking curve of a jerk-limited double integrator (the acceleration that
can still be ramped to zero by the time the error is), so a step of v_des is followed with a ramp
of acceleration up, a plateau at a_max and a ramp down, with no overshoot beyond one tick's
rounding; the linear branch |e_p| / tau (tau = `settle_tau`) settles the last centimetres per
second without chattering between ticks. Vector form: the direction of the acceleration turns
toward the error at the jerk limit too, so a turn is a smooth arc.

`SlewShaper` is the earlier reference (acceleration-limited only, infinite jerk), kept as the
paper-variant and as the ablation's baseline. Both shape in place: ``step(v_ref, v_des)`` updates
v_ref and returns the reference acceleration (the acceleration feed-forward).

NumPy only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-9


def _saturate_rows(vec: np.ndarray, limit: np.ndarray, nrm: np.ndarray) -> None:
    """Scale each row of vec (n, 3) in place to norm <= limit (n,); nrm (n,) is scratch."""
    np.sqrt(np.einsum("ij,ij->i", vec, vec), out=nrm)
    np.maximum(nrm, _EPS, out=nrm)
    np.divide(limit, nrm, out=nrm)
    np.minimum(nrm, 1.0, out=nrm)
    vec *= nrm[:, None]


class SlewShaper:
    """v_ref moves toward v_des by at most accel_max dt per tick (acceleration limit, no jerk limit)."""

    def __init__(self, n: int, dt: float, accel_max: np.ndarray | float) -> None:
        if not dt > 0.0:
            raise ValueError(f"shaper dt must be > 0, got {dt!r}")
        self.dt = float(dt)
        self.accel_max = np.broadcast_to(np.asarray(accel_max, dtype=float), (n,)).copy()
        if np.any(self.accel_max <= 0.0):
            raise ValueError("shaper accel_max must be > 0")
        self.acc = np.zeros((n, 3))
        self._dv_lim = self.accel_max * self.dt
        self._nrm = np.zeros(n)

    def reset(self) -> None:
        self.acc[:] = 0.0

    def step(self, v_ref: np.ndarray, v_des: np.ndarray) -> np.ndarray:
        da = self.acc
        np.subtract(v_des, v_ref, out=da)
        _saturate_rows(da, self._dv_lim, self._nrm)
        v_ref += da
        da /= self.dt
        return self.acc


class JerkLimitedShaper:
    """v_ref tracks v_des with |a| <= accel_max (per UAV) and |da/dt| <= jerk_max; see the module docstring."""

    def __init__(self, n: int, dt: float, accel_max: np.ndarray | float, jerk_max: float,
                 settle_tau: float = 0.1) -> None:
        if not dt > 0.0:
            raise ValueError(f"shaper dt must be > 0, got {dt!r}")
        if not jerk_max > 0.0:
            raise ValueError(f"shaper jerk_max must be > 0, got {jerk_max!r}")
        if not settle_tau >= dt:
            raise ValueError(f"shaper settle_tau must be >= dt ({dt}), got {settle_tau!r}")
        self.dt = float(dt)
        self.accel_max = np.broadcast_to(np.asarray(accel_max, dtype=float), (n,)).copy()
        if np.any(self.accel_max <= 0.0):
            raise ValueError("shaper accel_max must be > 0")
        self.jerk_max = float(jerk_max)
        self.settle_tau = float(settle_tau)
        self.acc = np.zeros((n, 3))
        self._ep = np.zeros((n, 3))
        self._da = np.zeros((n, 3))
        self._mag = np.zeros(n)
        self._nrm = np.zeros(n)
        self._da_lim = np.full(n, self.jerk_max * self.dt)

    def reset(self) -> None:
        self.acc[:] = 0.0

    def step(self, v_ref: np.ndarray, v_des: np.ndarray) -> np.ndarray:
        a, ep, mag, j = self.acc, self._ep, self._mag, self.jerk_max
        np.sqrt(np.einsum("ij,ij->i", a, a), out=mag)
        np.subtract(v_des, v_ref, out=ep)
        ep -= a * (mag / (2.0 * j))[:, None]  # the error left once a is ramped to zero
        e = np.sqrt(np.einsum("ij,ij->i", ep, ep))
        # |a*| = min(a_max, sqrt(2 j |e_p|), |e_p| / tau), along e_p
        np.multiply(e, 2.0 * j, out=mag)
        np.sqrt(mag, out=mag)
        np.minimum(mag, self.accel_max, out=mag)
        np.minimum(mag, e / self.settle_tau, out=mag)
        mag /= np.maximum(e, _EPS)
        da = self._da
        np.multiply(ep, mag[:, None], out=da)  # a*
        da -= a
        _saturate_rows(da, self._da_lim, self._nrm)
        a += da
        _saturate_rows(a, self.accel_max, self._nrm)
        v_ref += a * self.dt
        return a
