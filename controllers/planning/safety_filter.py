"""Stage: the velocity-level safety filter (engineered addition; the paper's point masses need none).

It removes only velocity *into* a surface or a neighbour, never creates an escape, so a planner that
stalls in a local minimum still stalls (safely). With a = `brake_accel` and the vehicle's reaction
time t_r (it lags its reference):

- obstacles: the approach speed toward each surface <= sqrt((a t_r)^2 + 2 a (rho - stop)) - a t_r,
  stop = obstacle_safe + stop_margin: the nearest command that meets every surface's limit
  (Dykstra's alternating projections; one limit exceeded: its excess removed along that normal),
  so a velocity squeezed between two surfaces meets both, and a fast command among several keeps
  the part every one of them allows;
- UAV pairs: the closing speed <= sqrt((2a t_r)^2 + 4a (l - stop)) - 2a t_r, stop = l_safe +
  pair_margin, for the velocities the vehicles will actually fly, w = v + track_gain (p_ref - pos);
  the excess shared in proportion to each UAV's own approach speed toward the other (two passes), so
  a front UAV that brakes or moves away is never pushed into its own front neighbour.

Applied to the commanded velocity v_des (obstacles first, pairs last, so that an obstacle limit
cannot re-open a closing speed the pair limit removed). After the reference's acceleration slew:
with `limit_override` both limits cut v_ref itself again; otherwise only the obstacle limit, and
only for a reference already inside the stopping margin (the backstop).

The guard (`guard`, one kernel, last on v_des): the two limits above are sequential, so the pair
limit, pushing a UAV away from a closing neighbour, could push it into a surface (a follower struck
a slalom gate that way). The guard holds *every* limit at once. The constraints, all linear in the
stacked commands V with non-negative bounds once the vehicles' own lag is accounted for:

- each surface, at the reference: -n.v_i <= b(rho - stop);
- each surface, at the vehicle: -n.(v_i + lag_i) <= b(rho + n.(pos_i - p_ref_i) - body_stop), with
  body_stop = `body_radius` + `tracking_margin` (the airframe and the measured tracking error) and
  lag_i = track_gain (p_ref_i - pos_i) the position loop's correction;
- each pair: the closing speed of w = v + lag <= the stoppable one (as the pair limit);

b the stoppable approach speed sqrt((a t_r)^2 + 2 a d) - a t_r >= 0. If the limits' result already
meets them all, nothing changes (bit for bit). Otherwise a few rounds of projections onto each
violated constraint (obstacles, then pairs), and last one common scaling of every v_i toward 0, to
the largest factor that meets all constraints whose bound is >= 0 (V = 0 meets them: the swarm's
references stop). So the command that leaves the filter always satisfies every obstacle limit, and
every pair limit the vehicles' lags alone do not already break.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controllers.planning import compiled_stages as K
from controllers.planning.apf import einsum
from controllers.planning.geometry import ObstacleGeometry, PairGeometry
from controllers.planning.state import EPS, PlanState, small_max


class SafetyFilter:
    def __init__(self, st: PlanState, obstacles: ObstacleGeometry, pairs: PairGeometry) -> None:
        cfg = self.cfg = st.config
        n = st.n
        self.obstacles, self.pairs = obstacles, pairs
        self.a = cfg.brake_accel
        self.obs_stop = cfg.obstacle_safe + cfg.stop_margin
        self.obs_rt = cfg.brake_accel * cfg.reaction_time
        self.obs_rt2 = self.obs_rt**2
        self.obs_reach = self.obs_stop + cfg.cruise_speed * cfg.cruise_speed / (2.0 * cfg.brake_accel)
        self.pair_stop = cfg.l_safe + cfg.pair_margin
        self.pair_rt = 2.0 * cfg.brake_accel * cfg.reaction_time
        self.pair_rt2 = self.pair_rt**2
        self.override = cfg.limit_override
        self.track_gain = cfg.track_gain
        self.pair_l = np.zeros((n, n))
        self.pair_vmax = np.zeros((n, n))
        self.approach = np.zeros((n, n))
        self.closing = np.zeros((n, n))
        self.w = np.zeros((n, 3))
        self.lag = np.zeros((n, 3))
        self.s = np.zeros(n)
        self.body_stop = cfg.body_radius + cfg.tracking_margin
        self.guard_buf = np.zeros((n, max(st.obstacles.count, 1)))
        self.guard_count = 0  # ticks on which the guard changed the command (diagnostics)
        self.guard = guard if st.compiled else guard.py_func
        self.guard_on = cfg.safety_guard
        # the closing-acceleration term reads the references' accelerations only with the low-passed
        # feed-forward: with the slew's raw one (accel_ff_tau = 0) they jump by +-4.4 m/s^2 from tick to
        # tick and the bound with them (target_behind_obstacle seed 0 then ended in a contact)
        self.a_closing = None if cfg.accel_ff_tau > 0.0 else np.zeros((n, 3))
        self.in_reach = False
        if st.compiled:
            self.limit_obstacles = self._limit_obstacles_compiled
            self.limit_pairs = self._limit_pairs_compiled

    def _limit_obstacles_compiled(self, st: PlanState, V: np.ndarray) -> None:
        g = self.obstacles
        K.limit_obstacles(V, st.dist, st.normal, self.obs_stop, 2.0 * self.a, self.obs_rt, self.obs_rt2, g.buf_a)

    def _limit_pairs_compiled(self, st: PlanState, V: np.ndarray) -> None:
        K.limit_pairs(V, st.pos, st.p_ref, st.pair_diff, st.pair_dist2, self.pair_stop, 4.0 * self.a,
                      self.pair_rt, self.pair_rt2, self.track_gain, self.pair_l, self.pair_vmax, self.w,
                      self.approach, self.closing)

    def reset(self, st: PlanState) -> None:
        self.in_reach = False
        self.guard_count = 0

    def limit_command(self, t: float, st: PlanState, v: np.ndarray) -> None:
        """Both stopping limits on the commanded velocity v (n, 3), in place."""
        self.in_reach = st.dist is not None and (self.obstacles.near or st.dmin < self.obs_reach)
        if self.in_reach:
            self.limit_obstacles(st, v)
        if st.n > 1:
            self.limit_pairs(st, v)
        if self.guard_on:
            self.apply_guard(st, v)

    def apply_guard(self, st: PlanState, v: np.ndarray) -> None:
        """Every obstacle and pair limit at once on v (n, 3), in place (module docstring)."""
        if self.in_reach:
            dist, normal = st.dist, st.normal
        else:
            dist, normal = _NO_DIST, _NO_NORMAL
        if self.guard(v, st.pos, st.p_ref, dist, normal, self.obs_stop, self.body_stop, 2.0 * self.a,
                      self.obs_rt, self.obs_rt2, st.pair_diff, st.pair_dist2, self.pair_stop, 4.0 * self.a,
                      self.pair_rt, self.pair_rt2, self.track_gain, self.lag, self.guard_buf, self.pair_vmax,
                      self.a_closing if self.a_closing is not None else st.a_ref):
            self.guard_count += 1

    def limit_reference(self, t: float, st: PlanState, v: np.ndarray) -> None:
        """After the slew, on v_ref: the override (both limits) or the obstacle backstop."""
        if self.override:
            if st.n > 1:
                self.limit_pairs(st, v)
            if self.in_reach:
                self.limit_obstacles(st, v)
        elif self.in_reach and st.dmin < self.obs_stop:
            # a reference already inside the stopping margin (e.g. pulled by a virtual target while
            # its v_ref still carried an approach component) gets no approach speed
            self.limit_obstacles(st, v)

    def limit_obstacles(self, st: PlanState, V: np.ndarray) -> None:
        """Approach speed toward every surface <= the stoppable one (the kernel's body, interpreted)."""
        K.limit_obstacles.py_func(V, st.dist, st.normal, self.obs_stop, 2.0 * self.a, self.obs_rt, self.obs_rt2,
                                  self.obstacles.buf_a)

    def limit_pairs(self, st: PlanState, V: np.ndarray) -> None:
        """Every pair's closing speed <= the stoppable one, shared by each UAV's approach speed."""
        pos, D = st.pos, st.pair_diff
        l = np.sqrt(st.pair_dist2, out=self.pair_l)
        np.maximum(l, EPS, out=l)
        vmax = self.pair_vmax
        np.subtract(l, self.pair_stop, out=vmax)
        np.maximum(vmax, 0.0, out=vmax)
        vmax *= 4.0 * self.a
        vmax += self.pair_rt2
        np.sqrt(vmax, out=vmax)
        vmax -= self.pair_rt  # the diagonal (L2 + 1e9) never binds
        w, A, C, s, lag = self.w, self.approach, self.closing, self.s, self.lag
        np.subtract(st.p_ref, pos, out=lag)
        lag *= self.track_gain  # the position loop's correction toward the reference
        for _ in range(2):  # two passes: a correction of one pair may tighten a neighbouring one
            np.add(lag, V, out=w)
            # A_ij = UAV i's approach speed toward j = -w_i.(x_i - x_j)/l = (w_i.x_j - w_i.x_i)/l
            np.matmul(w, pos.T, out=A)
            einsum("ic,ic->i", w, pos, out=s)
            A -= s[:, None]
            A /= l
            np.add(A, A.T, out=C)  # closing speed of the pair
            C -= vmax  # excess
            if (small_max(C) if st.small else float(C.max())) <= 0.0:
                return
            np.maximum(C, 0.0, out=C)
            np.maximum(A, 0.0, out=A)
            den = A + A.T
            den += EPS
            A /= den
            C *= A
            C /= l
            V += einsum("ij,ijc->ic", C, D)


_NO_DIST = np.zeros((0, 0))
_NO_NORMAL = np.zeros((0, 0, 3))
GUARD_ROUNDS = 8  # projection rounds before the final common scaling
GUARD_TOL = 1e-9  # m/s, an obstacle constraint counts as violated above this
PAIR_TOL = 0.05  # m/s, a pair constraint above this (the pair limit's two passes leave less, by design)


@njit(cache=True, inline="always")
def _stoppable(d, two_a, rt, rt2):
    """The approach speed from which a vehicle reacting after t_r and braking at a stops within d."""
    return math.sqrt(max(d, 0.0) * two_a + rt2) - rt


@njit(cache=True)
def guard(V, pos, p_ref, dist, normal, obs_stop, body_stop, two_a, rt, rt2, D, L2, pair_stop, four_a,
          prt, prt2, track_gain, lag, cob, cpair, a_ref):
    """SafetyFilter's guard: every obstacle and pair limit at once on V (n, 3); True if V changed.

    cob (n, k) and cpair (n, n) are scratch: the obstacle and pair bounds on V. a_ref (n, 3): the
    references' own accelerations last tick. A pair's stoppable closing speed assumes the two can
    cut it at 2a (four_a / 2); a pair whose references are already closing at kappa m/s^2 (a front
    UAV braking harder than the one behind it) has only 2a - kappa left, at least a / 2: so the
    bound is that of the deceleration left (module docstring, "the closing acceleration").
    """
    n = V.shape[0]
    k = dist.shape[1] if dist.shape[0] == n else 0
    for i in range(n):
        for c in range(3):
            lag[i, c] = (p_ref[i, c] - pos[i, c]) * track_gain
    # bounds: -n.V_i <= cob[i, j] (obstacles); -u.V_i + u.V_j <= cpair[i, j] (pairs, i < j)
    worst = 0.0
    for i in range(n):
        for j in range(k):
            nx, ny, nz = normal[i, j, 0], normal[i, j, 1], normal[i, j, 2]
            off = nx * (pos[i, 0] - p_ref[i, 0]) + ny * (pos[i, 1] - p_ref[i, 1]) + nz * (pos[i, 2] - p_ref[i, 2])
            b_ref = _stoppable(dist[i, j] - obs_stop, two_a, rt, rt2)
            b_pos = _stoppable(dist[i, j] + off - body_stop, two_a, rt, rt2)
            b_pos += nx * lag[i, 0] + ny * lag[i, 1] + nz * lag[i, 2]
            b = min(b_ref, b_pos)
            cob[i, j] = b
            worst = max(worst, -(nx * V[i, 0] + ny * V[i, 1] + nz * V[i, 2]) - b)
    for i in range(n):
        for j in range(i + 1, n):
            l = max(math.sqrt(L2[i, j]), 1e-9)
            ux, uy, uz = D[i, j, 0] / l, D[i, j, 1] / l, D[i, j, 2] / l
            kappa = -(ux * (a_ref[i, 0] - a_ref[j, 0]) + uy * (a_ref[i, 1] - a_ref[j, 1])
                      + uz * (a_ref[i, 2] - a_ref[j, 2]))
            if kappa > 0.0:
                a_rel = max(0.5 * four_a - kappa, 0.125 * four_a)  # the pair's deceleration left, m/s^2
                b = _stoppable(l - pair_stop, 2.0 * a_rel, a_rel * prt / (0.5 * four_a),
                               (a_rel * prt / (0.5 * four_a)) ** 2)
            else:
                b = _stoppable(l - pair_stop, four_a, prt, prt2)
            b += ux * (lag[i, 0] - lag[j, 0]) + uy * (lag[i, 1] - lag[j, 1]) + uz * (lag[i, 2] - lag[j, 2])
            cpair[i, j] = b
            a = -(ux * (V[i, 0] - V[j, 0]) + uy * (V[i, 1] - V[j, 1]) + uz * (V[i, 2] - V[j, 2]))
            worst = max(worst, a - b - PAIR_TOL)
    if worst <= GUARD_TOL:
        return False
    for _ in range(GUARD_ROUNDS):  # projections onto each violated constraint
        for i in range(n):
            for j in range(k):
                e = -(normal[i, j, 0] * V[i, 0] + normal[i, j, 1] * V[i, 1] + normal[i, j, 2] * V[i, 2]) - cob[i, j]
                if e > 0.0:
                    for c in range(3):
                        V[i, c] += e * normal[i, j, c]
        for i in range(n):
            for j in range(i + 1, n):
                l = max(math.sqrt(L2[i, j]), 1e-9)
                ux, uy, uz = D[i, j, 0] / l, D[i, j, 1] / l, D[i, j, 2] / l
                e = -(ux * (V[i, 0] - V[j, 0]) + uy * (V[i, 1] - V[j, 1]) + uz * (V[i, 2] - V[j, 2])) - cpair[i, j]
                if e > 0.0:  # half each: V_i away from j, V_j away from i
                    h = 0.5 * e
                    V[i, 0] += h * ux
                    V[i, 1] += h * uy
                    V[i, 2] += h * uz
                    V[j, 0] -= h * ux
                    V[j, 1] -= h * uy
                    V[j, 2] -= h * uz
    # the common scaling toward V = 0, which meets every constraint with a bound >= 0
    s = 1.0
    for i in range(n):
        for j in range(k):
            a = -(normal[i, j, 0] * V[i, 0] + normal[i, j, 1] * V[i, 1] + normal[i, j, 2] * V[i, 2])
            b = max(cob[i, j], 0.0)
            if a > b + GUARD_TOL:
                s = min(s, b / a)
    for i in range(n):
        for j in range(i + 1, n):
            if cpair[i, j] < 0.0:
                continue  # the lags alone break it: no command of the planner's can meet it
            l = max(math.sqrt(L2[i, j]), 1e-9)
            a = -((V[i, 0] - V[j, 0]) * D[i, j, 0] + (V[i, 1] - V[j, 1]) * D[i, j, 1]
                  + (V[i, 2] - V[j, 2]) * D[i, j, 2]) / l
            if a > cpair[i, j] + GUARD_TOL:
                s = min(s, cpair[i, j] / a)
    if s < 1.0:
        for i in range(n):
            for c in range(3):
                V[i, c] *= s
    return True
