"""Stage: the velocity-level safety filter (engineered addition; the paper's point masses need none).

It removes only velocity *into* a surface or a neighbour, never creates an escape, so a planner that
stalls in a local minimum still stalls (safely). With a = `brake_accel` and the vehicle's reaction
time t_r (it lags its reference):

- obstacles: the approach speed toward each surface <= sqrt((a t_r)^2 + 2 a (rho - stop)) - a t_r,
  stop = obstacle_safe + stop_margin, the excess removed along the surface normal (two passes: a
  velocity squeezed between two surfaces meets both);
- UAV pairs: the closing speed <= sqrt((2a t_r)^2 + 4a (l - stop)) - 2a t_r, stop = l_safe +
  pair_margin, for the velocities the vehicles will actually fly, w = v + track_gain (p_ref - pos);
  the excess shared in proportion to each UAV's own approach speed toward the other (two passes), so
  a front UAV that brakes or moves away is never pushed into its own front neighbour.

Applied to the commanded velocity v_des (obstacles first, pairs last, so that an obstacle limit
cannot re-open a closing speed the pair limit removed). After the reference's acceleration slew:
with `limit_override` both limits cut v_ref itself again; otherwise only the obstacle limit, and
only for a reference already inside the stopping margin (the backstop).
"""

from __future__ import annotations

import numpy as np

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
        self.in_reach = False
        if st.compiled:
            self.limit_obstacles = self._limit_obstacles_compiled
            self.limit_pairs = self._limit_pairs_compiled

    def _limit_obstacles_compiled(self, st: PlanState, V: np.ndarray) -> None:
        g = self.obstacles
        K.limit_obstacles(V, st.dist, st.normal, self.obs_stop, 2.0 * self.a, self.obs_rt, self.obs_rt2,
                          g.buf_a, g.buf_b)

    def _limit_pairs_compiled(self, st: PlanState, V: np.ndarray) -> None:
        K.limit_pairs(V, st.pos, st.p_ref, st.pair_diff, st.pair_dist2, self.pair_stop, 4.0 * self.a,
                      self.pair_rt, self.pair_rt2, self.track_gain, self.pair_l, self.pair_vmax, self.w,
                      self.approach, self.closing)

    def reset(self, st: PlanState) -> None:
        self.in_reach = False

    def limit_command(self, t: float, st: PlanState, v: np.ndarray) -> None:
        """Both stopping limits on the commanded velocity v (n, 3), in place."""
        self.in_reach = st.dist is not None and (self.obstacles.near or st.dmin < self.obs_reach)
        if self.in_reach:
            self.limit_obstacles(st, v)
        if st.n > 1:
            self.limit_pairs(st, v)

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
        """Approach speed toward every surface <= the stoppable one; two simultaneous passes."""
        g = self.obstacles
        vmax, ex, normal = g.buf_a, g.buf_b, st.normal
        np.subtract(st.dist, self.obs_stop, out=vmax)
        np.maximum(vmax, 0.0, out=vmax)
        vmax *= 2.0 * self.a
        vmax += self.obs_rt2
        np.sqrt(vmax, out=vmax)
        vmax -= self.obs_rt
        for _ in range(2):
            einsum("nc,nkc->nk", V, normal, out=ex)  # -approach
            ex += vmax
            np.minimum(ex, 0.0, out=ex)  # -(excess)
            if not ex.any():
                return
            V -= einsum("nk,nkc->nc", ex, normal)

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
