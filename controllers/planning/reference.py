"""Stage: the kinematic reference, from the commanded velocity v_des to the setpoints.

The paper's point mass stepping on a grid becomes a reference a quadrotor can track (docs/planner.md,
section 1): v_ref slews toward v_des by at most `accel_max` dt per tick (followers x
`follower_accel_ratio`; with `reference_slew = false` it takes v_des at once, the paper's point mass); the velocity limits of later stages (the safety filter's
`limit_reference`) act on v_ref; p_ref integrates v_ref (trapezoid); with `leash_reference` it is kept
within `leash` of the measured position (engineered); it is floored at `z_min` with a ground
stopping-speed limit (the paper's world has no ground). Setpoints: p_ref, v_ref, the slew's own
acceleration, yaw = the formation heading.

With `jerk_limit` (engineered) the slew is replaced by `controllers.planning.shaping.JerkLimitedShaper`
(|a| <= accel_max, |da/dt| <= jerk_max, the feed-forward's own acceleration passed as a_ff); its
acceleration is the acceleration feed-forward, less any part a velocity limit has just cut. A
replacement of the whole reference is any object with ``reset(st)`` and
``advance(t, st, limits)`` that writes st.p_ref, st.v_ref and st.out's pos_sp, vel_sp, acc_sp,
calling each ``limits(t, st, v)`` on its velocity before integrating it.
"""

from __future__ import annotations

import numpy as np

from controllers.planning import apf
from controllers.planning import compiled_stages as K
from controllers.planning.state import PlanState


class AccelLimitedReference:
    def __init__(self, st: PlanState, shaper=None) -> None:
        """shaper: optional replacement of the slew (`controllers.planning.shaping.JerkLimitedShaper`)."""
        self.shaper = shaper
        cfg = self.cfg = st.config
        n = st.n
        acc = np.where(np.arange(n) > 0, cfg.accel_max * cfg.follower_accel_ratio, cfg.accel_max)  # m/s^2
        # m/s per tick; without `reference_slew` v_ref = v_des (the paper's point mass: no acceleration limit)
        self.dv_lim = acc * st.dt if cfg.reference_slew else np.full(n, np.inf)
        self.inv_dt = 1.0 / st.dt
        self.z_reach = cfg.cruise_speed**2 / (2.0 * cfg.brake_accel)  # m, ground stop distance
        self.leash = cfg.leash if cfg.leash_reference else None
        self.v_old = np.zeros((n, 3))
        self.v_pre = np.zeros((n, 3))  # v_ref before the limits (jerk-limited shaping)
        self.a_ff = np.zeros((n, 3))  # the feed-forward's acceleration (jerk-limited shaping)
        if st.compiled and shaper is None:
            self.advance = self._advance_compiled

    def _advance_compiled(self, t: float, st: PlanState, limits) -> None:
        cfg, V, da = self.cfg, st.v_ref, st.tmp
        K.reference_slew(V, st.v_des, self.v_old, self.dv_lim, da)
        for limit in limits:
            limit(t, st, V)
        out = st.out
        K.reference_integrate(st.p_ref, V, self.v_old, st.pos, st.dt, -1.0 if self.leash is None else self.leash,
                              cfg.z_min, self.z_reach, cfg.brake_accel, da, out.pos_sp, out.vel_sp, out.acc_sp)

    def reset(self, st: PlanState) -> None:
        if self.shaper is not None:
            self.shaper.reset()

    def advance(self, t: float, st: PlanState, limits) -> None:
        cfg, dt, out = self.cfg, st.dt, st.out
        X, V, pos, tmp, nrm = st.p_ref, st.v_ref, st.pos, st.tmp, st.nrm
        v_old = self.v_old
        v_old[:] = V
        if self.shaper is not None:  # jerk-limited: v_ref and its acceleration both continuous
            a_ff = self.a_ff  # the acceleration the feed-forward carries: parent's, or column predecessor's
            np.matmul(st.select_parent, out.acc_sp, out=a_ff)
            b = st.column_blend
            if b > 0.0:
                a_ff *= 1.0 - b
                a_ff += b * (st.select_pred @ out.acc_sp)
            self.shaper.step(V, st.v_des, a_ff)
            self.v_pre[:] = V
            for limit in limits:
                limit(t, st, V)
            self.shaper.after_limits(self.v_pre, V)
            out.acc_sp[:] = self.shaper.acc
        else:
            da = tmp  # accel-limited: v_ref moves toward v_des by at most accel_max dt per tick
            np.subtract(st.v_des, V, out=da)
            apf.saturate_inplace(da, self.dv_lim, nrm)
            V += da
            for limit in limits:
                limit(t, st, V)
            # acceleration feed-forward: the slew's own (the limits above are not fed forward: a
            # jumpy acc_sp goes straight to the attitude setpoint)
            np.multiply(da, self.inv_dt, out=out.acc_sp)
        v_old += V
        v_old *= 0.5 * dt
        X += v_old
        if self.leash is not None:
            np.subtract(X, pos, out=tmp)
            apf.saturate_inplace(tmp, self.leash, nrm)
            np.add(pos, tmp, out=X)
        if min(X[:, 2].tolist()) < cfg.z_min + self.z_reach:
            # the ground: descent speed <= sqrt(2 a (z - z_min)) for the next tick, floor at z_min
            vz = np.maximum(X[:, 2] - cfg.z_min, 0.0)
            vz *= 2.0 * cfg.brake_accel
            np.sqrt(vz, out=vz)
            np.maximum(V[:, 2], -vz, out=V[:, 2])
            np.maximum(X[:, 2], cfg.z_min, out=X[:, 2])
        out.pos_sp[:] = X
        out.vel_sp[:] = V
