"""Reference shaping: the velocity reference tracks the field's desired velocity with bounded jerk.

The field's desired velocity v_des jumps (a repulsion switching in, a stopping limit binding, the
start from rest). A reference that only slews v_ref toward it at |a| <= accel_max changes its
acceleration instantly: the acceleration feed-forward and the attitude setpoint step, the rate
loop asks for full torque and a rotor runs into 0 N. `JerkLimitedShaper` makes the reference's
acceleration continuous as well:

    e   = v_des - v_ref                                   (velocity error, per UAV)
    e_p = e - r |r| / (2 j_max),  r = a - a_ff           (the error left once r is ramped to 0)
    a*  = a_ff + e_p / |e_p| * min(a_max, sqrt(2 j_max |e_p|), |e_p| / tau)
    a  <- a + sat(a* - a, j_max dt);   v_ref <- v_ref + a dt

sqrt(2 j |e_p|) is the braking curve of a jerk-limited double integrator (the acceleration that
can still be ramped to zero by the time the error is), so a step of v_des is followed with a ramp
of acceleration up, a plateau at a_max and a ramp down, with no overshoot beyond one tick's
rounding; the linear branch |e_p| / tau (tau = `settle_tau`) settles the last centimetres per
second without chattering between ticks. a_ff is the known acceleration of v_des (a follower's
feed-forward is its parent's reference velocity, so a_ff is the parent's reference acceleration;
the leader's is 0): without it a follower chasing an accelerating parent lags by a^2/(2 j) + a tau
in velocity, 0.2 m in position at the start. Vector form: the direction of the acceleration turns
toward the error at the jerk limit too, so a turn is a smooth arc.

The planner's reference (`swarm_mj.controllers.planning.reference.AccelLimitedReference`) uses it in place
of its slew (acceleration-limited only, infinite jerk; the paper variant and the ablation's
baseline) when `jerk_limit` is on: ``step(v_ref, v_des)`` updates v_ref in place and returns the
reference acceleration (the acceleration feed-forward); ``after_limits(v_before, v_after)`` drops
the part of that acceleration that a later velocity limit (the safety filter's backstop) has just
cut, so the feed-forward never pushes on into a surface the limit is holding the reference off.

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

    def step(self, v_ref: np.ndarray, v_des: np.ndarray, a_ff: np.ndarray | None = None) -> np.ndarray:
        """v_ref (n, 3) updated in place toward v_des (n, 3); returns the acceleration (n, 3).

        a_ff (n, 3), optional: the known acceleration of v_des itself (a follower's: its parent's
        reference acceleration, which its feed-forward carries). The shaping then acts on the
        relative motion (a - a_ff against v_des - v_ref), so a ramping v_des is followed without
        the lag of a jerk-limited chase; the total acceleration keeps both bounds.
        """
        a, ep, mag, j = self.acc, self._ep, self._mag, self.jerk_max
        rel = a if a_ff is None else a - a_ff
        np.sqrt(np.einsum("ij,ij->i", rel, rel), out=mag)
        np.subtract(v_des, v_ref, out=ep)
        ep -= rel * (mag / (2.0 * j))[:, None]  # the error left once a - a_ff is ramped to zero
        e = np.sqrt(np.einsum("ij,ij->i", ep, ep))
        # |a*| = min(a_max, sqrt(2 j |e_p|), |e_p| / tau), along e_p
        np.multiply(e, 2.0 * j, out=mag)
        np.sqrt(mag, out=mag)
        np.minimum(mag, self.accel_max, out=mag)
        np.minimum(mag, e / self.settle_tau, out=mag)
        mag /= np.maximum(e, _EPS)
        da = self._da
        np.multiply(ep, mag[:, None], out=da)  # a* (relative)
        if a_ff is not None:
            da += a_ff
        da -= a
        _saturate_rows(da, self._da_lim, self._nrm)
        a += da
        _saturate_rows(a, self.accel_max, self._nrm)
        v_ref += a * self.dt
        return a

    def after_limits(self, v_before: np.ndarray, v_after: np.ndarray) -> None:
        """Remove from the acceleration its component against a velocity cut v_after - v_before (n, 3)."""
        cut = v_after - v_before
        c2 = np.einsum("ij,ij->i", cut, cut)
        if not np.any(c2 > 0.0):
            return
        a = self.acc
        along = np.einsum("ij,ij->i", a, cut) / np.maximum(c2, _EPS * _EPS)  # a.cut / |cut|^2
        np.minimum(along, 0.0, out=along)  # only the part pushing against the cut
        a -= along[:, None] * cut
