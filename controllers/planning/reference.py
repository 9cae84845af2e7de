"""Stage: the kinematic reference, from the commanded velocity v_des to the setpoints.

The paper's point mass stepping on a grid becomes a reference a quadrotor can track (docs/planner.md,
section 1): v_ref slews toward v_des by at most `accel_max` dt per tick (followers x
`follower_accel_ratio`; with `reference_slew = false` it takes v_des at once, the paper's point mass); the velocity limits of later stages (the safety filter's
`limit_reference`) act on v_ref; p_ref integrates v_ref (trapezoid); with `leash_reference` it is kept
within `leash` of the measured position (engineered); it is floored at `z_min` with a ground
stopping-speed limit (the paper's world has no ground). Setpoints: p_ref, v_ref, the slew's own
acceleration, yaw = the formation heading.

With `jerk_limit` (engineered) the slew is replaced by `swarm_mj.controllers.planning.shaping.JerkLimitedShaper`
(|a| <= accel_max, |da/dt| <= jerk_max, the feed-forward's own acceleration passed as a_ff); its
acceleration is the acceleration feed-forward, less any part a velocity limit has just cut. A
replacement of the whole reference is any object with ``reset(st)`` and
``advance(t, st, limits)`` that writes st.p_ref, st.v_ref and st.out's pos_sp, vel_sp, acc_sp,
calling each ``limits(t, st, v)`` on its velocity before integrating it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .rows import cap3, saturate_row
from .state import PlanState


class AccelLimitedReference:
    def __init__(self, st: PlanState, shaper=None) -> None:
        """shaper: optional replacement of the slew (`swarm_mj.controllers.planning.shaping.JerkLimitedShaper`)."""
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
        self.v_slew = np.zeros((n, 3))  # v_ref as the slew left it, before the limits and the ground
        self.accel = st.kernel(reference_accel)
        # the slew braking first, or (the paper variants) every change scaled alike
        self.slew = st.kernel(reference_slew if cfg.brake_first else uniform_slew)
        self.integrate = st.kernel(reference_integrate)
        tau = cfg.accel_ff_tau  # s, the feed-forward's low-pass (0: the slew's raw acceleration)
        self.ff_alpha = st.dt / (tau + st.dt) if tau > 0.0 else 0.0
        self.acc_f = np.zeros((n, 3))  # m/s^2, the low-passed acceleration feed-forward

    def reset(self, st: PlanState) -> None:
        self.acc_f.fill(0.0)
        if self.shaper is not None:
            self.shaper.reset()

    def advance(self, t: float, st: PlanState, limits) -> None:
        cfg, out, V, da = self.cfg, st.out, st.v_ref, st.tmp
        shaped = self.shaper is not None
        if shaped:  # jerk-limited: v_ref and its acceleration both continuous
            self.v_old[:] = V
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
        else:  # accel-limited: v_ref moves toward v_des by at most accel_max dt per tick
            self.slew(V, st.v_des, self.v_old, self.dv_lim, da)
            self.v_slew[:] = V
            for limit in limits:
                limit(t, st, V)
        self.integrate(st.p_ref, V, self.v_old, st.pos, st.dt, -1.0 if self.leash is None else self.leash,
                       cfg.z_min, self.z_reach, cfg.brake_accel, not shaped, da, out.pos_sp, out.vel_sp, out.acc_sp)
        if not shaped:
            self.accel(V, self.v_slew, self.v_old, self.dv_lim, self.inv_dt, self.ff_alpha, self.acc_f, out.acc_sp,
                       st.a_ref)


@njit(cache=True)
def uniform_slew(V, v_des, v_old, dv_lim, da):
    """The slew without braking priority: v_old = V; da = v_des - V scaled to norm <= dv_lim; V += da."""
    for i in range(V.shape[0]):
        for c in range(3):
            v_old[i, c] = V[i, c]
            da[i, c] = v_des[i, c] - V[i, c]
        saturate_row(da, i, dv_lim[i])
        for c in range(3):
            V[i, c] += da[i, c]


@njit(cache=True)
def reference_integrate(X, V, v_old, pos, dt, leash, z_min, z_reach, brake_accel, slew_accel, da, pos_sp, vel_sp,
                        acc_sp):
    """After the limits: acc_sp = the slew's acceleration da / dt (if slew_accel), p_ref by the trapezoid,
    the leash (|p_ref - pos| <= leash; < 0: none), the ground (descent speed <= sqrt(2 a (z - z_min)) for
    the next tick, p_ref floored at z_min), and the setpoints pos_sp = p_ref, vel_sp = v_ref."""
    n = X.shape[0]
    if slew_accel:
        inv_dt = 1.0 / dt
        for i in range(n):
            for c in range(3):
                acc_sp[i, c] = da[i, c] * inv_dt
    zlow = math.inf
    for i in range(n):
        for c in range(3):
            X[i, c] += (v_old[i, c] + V[i, c]) * (0.5 * dt)
        if leash >= 0.0:
            dx, dy, dz = cap3(X[i, 0] - pos[i, 0], X[i, 1] - pos[i, 1], X[i, 2] - pos[i, 2], leash)
            X[i, 0], X[i, 1], X[i, 2] = pos[i, 0] + dx, pos[i, 1] + dy, pos[i, 2] + dz
        zlow = min(zlow, X[i, 2])
    if zlow < z_min + z_reach:
        for i in range(n):
            vz = math.sqrt(max(X[i, 2] - z_min, 0.0) * (2.0 * brake_accel))
            V[i, 2] = max(V[i, 2], -vz)
            X[i, 2] = max(X[i, 2], z_min)
    for i in range(n):
        for c in range(3):
            pos_sp[i, c] = X[i, c]
            vel_sp[i, c] = V[i, c]


@njit(cache=True)
def reference_slew(V, v_des, v_old, dv_lim, da):
    """The slew, braking first: v_old = V; da = v_des - V within dv_lim (m/s per tick); V += da.

    Where the change is within dv_lim it is taken whole. Otherwise, if it slows the reference (its
    component along V is negative), that component is taken first (up to dv_lim) and the turn gets
    what is left of dv_lim; any other change is scaled to dv_lim. A uniform scaling spent the budget
    on the turn: on forest_denser seed 4 UAV5 at 5.3 m/s behind a braking UAV4 was commanded 2.6 m/s
    slower, but its reference, turning at the same time, braked at 1-2 m/s^2 of its 4.4 and its
    rotors touched UAV4's (the safety filter's limits assume the reference follows v_des).
    """
    for i in range(V.shape[0]):
        dx, dy, dz = v_des[i, 0] - V[i, 0], v_des[i, 1] - V[i, 1], v_des[i, 2] - V[i, 2]
        lim = dv_lim[i]
        n2 = dx * dx + dy * dy + dz * dz
        if n2 > lim * lim:
            sp = math.sqrt(V[i, 0] * V[i, 0] + V[i, 1] * V[i, 1] + V[i, 2] * V[i, 2])
            b = (dx * V[i, 0] + dy * V[i, 1] + dz * V[i, 2]) / sp if sp > 1e-9 else 0.0
            if b < 0.0:  # slowing down: that first
                ux, uy, uz = V[i, 0] / sp, V[i, 1] / sp, V[i, 2] / sp
                bp = max(b, -lim)
                px, py, pz = dx - b * ux, dy - b * uy, dz - b * uz
                pn = math.sqrt(px * px + py * py + pz * pz)
                room = math.sqrt(max(lim * lim - bp * bp, 0.0))
                k = min(room / pn, 1.0) if pn > 1e-12 else 0.0
                dx, dy, dz = bp * ux + k * px, bp * uy + k * py, bp * uz + k * pz
            else:
                k = lim / math.sqrt(n2)
                dx, dy, dz = dx * k, dy * k, dz * k
        for c in range(3):
            v_old[i, c] = V[i, c]
        da[i, 0], da[i, 1], da[i, 2] = dx, dy, dz
        V[i, 0] += dx
        V[i, 1] += dy
        V[i, 2] += dz


@njit(cache=True)
def reference_accel(V, v_slew, v_old, dv_lim, inv_dt, alpha, acc_f, acc_sp, a_ref):
    """The acceleration feed-forward: the reference's own acceleration, low-passed (`accel_ff_tau`).

    acc_sp holds the slew's acceleration. With alpha = 0 (`accel_ff_tau` = 0, the paper variants) it
    is left as it is. Otherwise, two changes, each for a contact it caused (docs/planner.md, section 5):

    - where a later limit (the safety filter's backstop, the ground's descent limit) changed v_ref
      after the slew, the slew's value is not what the reference does: at the altitude floor the
      slew asked for -4.3 m/s^2 every tick while the ground held v_ref at 0, the feed-forward held
      the vehicle 0.27 m below its reference with the velocity integrator wound up against it, and
      when the floor released it the vehicle climbed at 1.5 m/s into the UAV above (forest_denser
      seed 26). Those rows take (V - v_old) / dt, scaled to the slew's bound (dv_lim / dt);
    - the result is low-passed, acc_f += alpha (a - acc_f), alpha = dt / (tau + dt). The slew's
      acceleration jumps by up to +-4.4 m/s^2 from one 20 ms tick to the next wherever v_des moves
      (a limit engaging, a neighbour's noise), far faster than the attitude loop follows; fed
      straight to the attitude setpoint it drove the rotors between 0 and 13 N and the mixer's
      roll/pitch priority raised the collective thrust: the vehicle climbed at 2 m/s with its
      reference level, and the safety filter's assumption (it follows v + lag) no longer held
      (forest_denser seed 61, slalom_channel seed 8).

    a_ref (n, 3) gets the unfiltered value (the safety filter's guard reads it: SafetyFilter).
    """
    if alpha <= 0.0:
        a_ref[:] = acc_sp
        return
    for i in range(V.shape[0]):
        if V[i, 0] != v_slew[i, 0] or V[i, 1] != v_slew[i, 1] or V[i, 2] != v_slew[i, 2]:
            ax, ay, az = V[i, 0] - v_old[i, 0], V[i, 1] - v_old[i, 1], V[i, 2] - v_old[i, 2]
            nrm = math.sqrt(ax * ax + ay * ay + az * az)
            s = inv_dt if nrm <= dv_lim[i] else inv_dt * dv_lim[i] / nrm
            acc_sp[i, 0], acc_sp[i, 1], acc_sp[i, 2] = ax * s, ay * s, az * s
        for c in range(3):
            a_ref[i, c] = acc_sp[i, c]
            acc_f[i, c] += alpha * (acc_sp[i, c] - acc_f[i, c])
            acc_sp[i, c] = acc_f[i, c]
