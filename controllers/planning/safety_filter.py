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

from .geometry import ObstacleGeometry, PairGeometry
from .rows import EPS
from .state import R_GUARD_COUNT, R_IN_REACH, PlanState, Slot


class SafetyFilter:
    in_reach = Slot(R_IN_REACH, bool)  # an obstacle within the stopping limits' reach this tick
    guard_count = Slot(R_GUARD_COUNT, int)  # ticks on which the guard changed the command (diagnostics)

    def __init__(self, st: PlanState, obstacles: ObstacleGeometry, pairs: PairGeometry) -> None:
        self.rec = st.rec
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
        self.body_stop = cfg.body_radius + cfg.tracking_margin
        self.guard_buf = np.zeros((n, max(st.obstacles.count, 1)))
        self.guard_count = 0
        self.guard = st.kernel(guard)
        self.obstacle_kernel = st.kernel(limit_obstacles)
        self.pair_kernel = st.kernel(limit_pairs)
        self.guard_on = cfg.safety_guard
        # the closing-acceleration term reads the references' accelerations only with the low-passed
        # feed-forward: with the slew's raw one (accel_ff_tau = 0) they jump by +-4.4 m/s^2 from tick to
        # tick and the bound with them (target_behind_obstacle seed 0 then ended in a contact)
        self.a_closing = None if cfg.accel_ff_tau > 0.0 else np.zeros((n, 3))
        self.in_reach = False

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
        """Approach speed toward every surface <= the stoppable one: the nearest command meeting every limit."""
        self.obstacle_kernel(V, st.dist, st.normal, self.obs_stop, 2.0 * self.a, self.obs_rt, self.obs_rt2,
                             self.obstacles.buf_a)

    def limit_pairs(self, st: PlanState, V: np.ndarray) -> None:
        """Every pair's closing speed <= the stoppable one, shared by each UAV's approach speed."""
        self.pair_kernel(V, st.pos, st.p_ref, st.pair_diff, st.pair_dist2, self.pair_stop, 4.0 * self.a,
                         self.pair_rt, self.pair_rt2, self.track_gain, self.pair_l, self.pair_vmax, self.w,
                         self.approach, self.closing)


@njit(cache=True)
def limit_obstacles(V, dist, normal, stop, two_a, rt, rt2, vmax):
    """SafetyFilter.limit_obstacles: approach speed to each surface <= the stoppable one.

    Each UAV's command is replaced by the nearest one that meets every surface's limit (Dykstra's
    alternating projections onto the half-spaces, at most OBSTACLE_ROUNDS rounds, then one plain
    pass): with one limit exceeded, the excess removed along that normal, as before. The two
    simultaneous passes this replaced summed every surface's correction at once, and a cruise-speed
    command among several columns came out near zero where a slower one on the same line was free
    (forest followers and leaders stalled 0.80 m from a column for the rest of the run:
    docs/RESULTS.md, "Harder maps")."""
    n, k = dist.shape
    q = np.zeros((k, 3))  # Dykstra's increments, one per surface
    for i in range(n):
        over = False
        for j in range(k):
            vmax[i, j] = math.sqrt(max(dist[i, j] - stop, 0.0) * two_a + rt2) - rt
            if V[i, 0] * normal[i, j, 0] + V[i, 1] * normal[i, j, 1] + V[i, 2] * normal[i, j, 2] + vmax[i, j] < 0.0:
                over = True
        if not over:
            continue
        q[:] = 0.0
        for r in range(OBSTACLE_ROUNDS + 1):
            change = 0.0
            for j in range(k):
                plain = r == OBSTACLE_ROUNDS  # the last pass: plain projections, each limit met in turn
                yx = V[i, 0] + (0.0 if plain else q[j, 0])
                yy = V[i, 1] + (0.0 if plain else q[j, 1])
                yz = V[i, 2] + (0.0 if plain else q[j, 2])
                e = min(yx * normal[i, j, 0] + yy * normal[i, j, 1] + yz * normal[i, j, 2] + vmax[i, j], 0.0)
                nx, ny, nz = yx - e * normal[i, j, 0], yy - e * normal[i, j, 1], yz - e * normal[i, j, 2]
                change = max(change, abs(nx - V[i, 0]), abs(ny - V[i, 1]), abs(nz - V[i, 2]))
                q[j, 0], q[j, 1], q[j, 2] = yx - nx, yy - ny, yz - nz
                V[i, 0], V[i, 1], V[i, 2] = nx, ny, nz
            if change < OBSTACLE_TOL and r < OBSTACLE_ROUNDS:
                break


OBSTACLE_ROUNDS = 24  # Dykstra rounds of limit_obstacles (the guard, after it, holds every limit at once)
OBSTACLE_TOL = 1e-6  # m/s, a round that moves the command less has converged


@njit(cache=True)
def limit_pairs(V, pos, p_ref, D, L2, stop, four_a, rt, rt2, track_gain, l, vmax, w, A, C):
    """The pair limit on V (n, 3) in place: every pair's closing speed, for the velocities flown
    w = V + track_gain (p_ref - pos), <= sqrt(4a (l - stop) + (2a t_r)^2) - 2a t_r; the excess shared in
    proportion to each UAV's own approach speed A_ij = -w_i.(x_i - x_j)/l (two passes). l, vmax, A, C
    (n, n) and w (n, 3): scratch. The diagonal (L2 + 1e9) never binds."""
    n = pos.shape[0]
    for i in range(n):
        for j in range(n):
            li = max(math.sqrt(L2[i, j]), EPS)
            l[i, j] = li
            vmax[i, j] = math.sqrt(max(li - stop, 0.0) * four_a + rt2) - rt
    for _ in range(2):
        for i in range(n):
            for c in range(3):
                w[i, c] = (p_ref[i, c] - pos[i, c]) * track_gain + V[i, c]
        for i in range(n):
            s = w[i, 0] * pos[i, 0] + w[i, 1] * pos[i, 1] + w[i, 2] * pos[i, 2]
            for j in range(n):
                A[i, j] = (w[i, 0] * pos[j, 0] + w[i, 1] * pos[j, 1] + w[i, 2] * pos[j, 2] - s) / l[i, j]
        worst = -math.inf
        for i in range(n):
            for j in range(n):
                C[i, j] = A[i, j] + A[j, i] - vmax[i, j]  # the pair's closing speed over its bound
                worst = max(worst, C[i, j])
        if worst <= 0.0:
            return
        for i in range(n):
            cx = cy = cz = 0.0
            for j in range(n):
                c = max(C[i, j], 0.0)
                a_ij = max(A[i, j], 0.0)
                a_ji = max(A[j, i], 0.0)
                c = c * (a_ij / (a_ij + a_ji + EPS)) / l[i, j]
                cx += c * D[i, j, 0]
                cy += c * D[i, j, 1]
                cz += c * D[i, j, 2]
            V[i, 0] += cx
            V[i, 1] += cy
            V[i, 2] += cz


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
