"""SwarmPlanner: APF forces -> kinematic reference -> position/velocity/acceleration/yaw setpoints.

One object plans for the whole swarm at the planner rate (50 Hz), vectorised over UAVs and
obstacles, with every per-tick array allocated in ``__init__`` and reused (the hot path has no
Python loop over UAVs or obstacles; only the rare virtual-target placement and release are slower).
The design, every scaling and every deviation from the paper are in ``docs/planner.md``.

Pipeline per tick (``step``), for every UAV i at once:

1. Targets. V slot of follower i: its parent's MEASURED position + R(psi)(d_i - d_parent), psi the
   formation heading (start -> goal, held fixed); the leader's target is the goal. In a passage
   narrower than the V (below) the followers' targets blend to a single-file column on the
   leader's recorded path. ``formation_error`` is always the distance to the V slot.
2. Forces, evaluated at each UAV's reference point p_ref (the paper's point mass; leashed to within
   `leash` of the measured position):
   - attraction -K (X - target), saturated at `attraction_cap` (commands cruise speed);
   - obstacle repulsion on the effective distance rho - obstacle_margin: traditional = Khatib,
     uncapped; improved = Ge-Cui with (rho_g / L)^m, rho_g the distance to the UAV's own goal
     slot, capped at `rep_cap`. Surface distances are computed once per tick (`DistanceKernel`)
     and reused by the stopping-distance limit;
   - UAV-UAV repulsion below `uav_influence` on MEASURED positions, with the kappa*sgn twist
     (improved; ties broken by UAV index);
   - improved only: a virtual target's attraction while engaged or decaying.
3. v_des = speed_per_force * F + feed-forward of the parent's reference velocity (followers),
   saturated at cruise (the leader: scaled down while its followers are far from their targets)
   and at sqrt(2 brake_accel d_goal_slot).
4. Reference: v_ref slews toward v_des (|a| <= accel_max; followers x follower_accel_ratio); then
   the stopping-distance limits (obstacles: approach speed <= sqrt(2 a (rho - 0.5 - margin));
   UAV pairs: closing speed <= sqrt(4 a (l - 1.0 - margin))) cut v_ref itself; p_ref integrates
   v_ref, is leashed and floored at z_min. Setpoints: p_ref, v_ref, the reference acceleration,
   yaw = psi.
5. Every `_SLOW_EVERY` ticks (10 Hz): the formation-break detector and, improved only, the trap
   detector / virtual-target release.

Every measured position above is first passed through a noise-gated complementary filter
(measured-velocity prediction + 1/`position_filter_tau` correction, engaged while the online noise
estimate exceeds `position_noise_floor`; ``_filter_positions``) so that centimetre
state-estimate noise does not drive the slots, the pair limits or the detectors (docs/planner.md,
section 9).

The planner never reads simulator state, only what ``step`` receives.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from controllers.planning import apf
from controllers.planning.formation import (
    column_order,
    formation_heading,
    formation_slots,
    relative_offsets,
    validate_topology,
)
from controllers.planning.obstacles import ObstacleField
from controllers.planning.planner_config import PlannerConfig
from controllers.protocols import Setpoints

_SETBACKS = (0.0, 2.0, 4.0, 6.0)  # m, VT candidate set-backs against the target direction
_PATH_SAMPLES = 12  # samples per straight path in the clearance checks
_LOS_MIN_ENGAGED_S = 0.5  # s, VT kept at least this long before a line-of-sight release
_VT_ACTIVE_GAIN = 1e-3  # vt_active while the (decaying) VT gain exceeds this
_SLOW_EVERY = 5  # ticks between runs of the break detector and the trap detector (10 Hz at 50 Hz)
_LOOKAHEAD_SAMPLES = 4  # points per follower in the break detector: slot + (0, 1/3, 2/3, 1) x lookahead
_CRUMBS = 8192  # breadcrumb capacity (the oldest half is dropped when full)
_EPS = 1e-9
_NOISE_EST_TAU_S = 1.0  # s, time constant of the online position-noise estimate (filter gate)
_TWIST = [2, 0, 1]  # f = d + kappa [sgn dz, sgn dx, sgn dy] (paper section 3.1)


@dataclass(frozen=True)
class FormationSpec:
    """The swarm's mission: formation geometry, topology, start and goal."""

    offsets: np.ndarray  # (n, 3) m, formation frame (x to goal, y left, z up); row 0 = leader = 0
    parents: np.ndarray  # (n,) int, 1-based parent UAV number, 0 for the leader
    start: np.ndarray  # (3,) m, leader start
    goal: np.ndarray  # (3,) m, leader goal
    goal_tolerance: float  # m


class SwarmPlanner:
    """Leader-follower APF planner (traditional or improved) producing trackable setpoints."""

    def __init__(
        self, config: PlannerConfig, formation: FormationSpec, obstacles: ObstacleField, dt: float
    ) -> None:
        if not dt > 0.0:
            raise ValueError(f"planner dt must be > 0, got {dt!r}")
        offsets = np.asarray(formation.offsets, dtype=float)
        parents = np.asarray(formation.parents)
        validate_topology(offsets, parents)
        self.config = cfg = config
        self.formation = formation
        self.obstacles = obstacles
        self.dt = float(dt)
        n = offsets.shape[0]
        self.n = n
        self.start = np.asarray(formation.start, dtype=float).reshape(3)
        self.goal = np.asarray(formation.goal, dtype=float).reshape(3)
        self.yaw = formation_heading(self.start, self.goal)
        self.heading_u = np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])
        self.parent_idx = np.maximum(parents.astype(int) - 1, 0)  # (n,) 0-based, leader -> 0
        self.follower = (np.arange(n) > 0).astype(float)  # (n,) 1 for followers
        self.rel_world = relative_offsets(offsets, parents, self.yaw)  # (n, 3)
        self.goal_slots = formation_slots(self.goal, offsets, self.yaw)  # (n, 3)
        self.kappa = config.kappa if config.improved else 0.0
        self.kernel = apf.DistanceKernel(obstacles, n)
        self._kernels: dict[int, apf.DistanceKernel] = {}  # detector queries, by point count
        # column (single-file) order and each UAV's predecessor in it
        order = column_order(offsets)
        self.col_rank = np.empty(n)
        self.col_rank[order] = np.arange(n)
        self.col_pred = np.zeros(n, dtype=int)
        self.col_pred[order[1:]] = order[:-1]

        # per-tick scalars precomputed from the config
        self._att_cap = cfg.attraction_cap
        self._inv_rho0 = 1.0 / cfg.rho0
        self._inv_L = 1.0 / cfg.goal_weight_length
        self._bounded = cfg.goal_weight_bounded > 0.5
        self._infl2 = cfg.uav_influence**2
        self._pair_stop = cfg.l_safe + cfg.pair_margin
        self._pair_rt = 2.0 * cfg.brake_accel * cfg.reaction_time
        self._pair_rt2 = self._pair_rt**2
        self._obs_rt = cfg.brake_accel * cfg.reaction_time
        self._obs_rt2 = self._obs_rt**2
        self._obs_stop = cfg.obstacle_safe + cfg.stop_margin
        self._rep_reach = cfg.rho0 + cfg.obstacle_margin
        self._acc_lim = np.where(np.arange(n) > 0, cfg.accel_max * cfg.follower_accel_ratio, cfg.accel_max)  # m/s^2
        self._offdiag = ~np.eye(n, dtype=bool)
        self._z_reach = cfg.cruise_speed**2 / (2.0 * cfg.brake_accel)  # m, ground stop distance
        self._override = cfg.limit_override > 0.5
        self._dv_lim = self._acc_lim * dt  # m/s per tick
        self._inv_dt = 1.0 / dt
        self._leader_only = np.arange(n) == 0
        idx = np.arange(n)
        # position filter: alpha per tick (0 < alpha <= 1; 1 = raw measurements)
        tau_f = cfg.position_filter_tau
        self._pf_alpha = 1.0 if tau_f <= 0.0 else min(1.0, dt / tau_f)
        self._noise_beta = min(1.0, dt / _NOISE_EST_TAU_S)
        self._lower = idx[:, None] < idx[None, :]
        self._tie = np.where(self._lower, 1.0, -1.0)  # sgn(0) of the twist: +1 for the lower index
        self._inv_l0e = 1.0 / (cfg.uav_influence - cfg.uav_core)
        # 0/1 selection matrices (a matmul with them copies rows exactly; row 0, the leader, is 0)
        self._Ppar = np.zeros((n, n))
        self._Ppar[idx[1:], self.parent_idx[1:]] = 1.0  # follower i <- its parent
        self._Pcol = np.zeros((n, n))
        self._Pcol[idx[1:], self.col_pred[1:]] = 1.0  # follower i <- its predecessor in the column
        self._diag_big = np.where(self._offdiag, 0.0, 1e9)  # added to the squared pair distances
        self._twist_P = np.zeros((3, 3))  # S @ twist_P = kappa [sgn dz, sgn dx, sgn dy]
        for c, src in enumerate(_TWIST):
            self._twist_P[src, c] = self.kappa
        self._tie3 = np.repeat(self._tie[..., None], 3, axis=2)
        # obstacle reach pre-filter (10 Hz): the per-tick kernel only sees obstacles that can matter.
        # An obstacle farther than `_reach_keep` from every reference point neither repels
        # (rho_e > rho0) nor binds the stopping limit for an approach speed up to 1.25 x cruise;
        # a margin `_reach_move` covers the motion until the next filter (re-filtered at once if any
        # reference point moved farther: distances are 1-Lipschitz, so the filter stays exact).
        vcap = 1.25 * cfg.cruise_speed + self._obs_rt
        self._reach_keep = max(self._rep_reach,
                               self._obs_stop + (vcap * vcap - self._obs_rt2) / (2.0 * cfg.brake_accel))
        self._reach_move = 1.0
        self._kernel_all = apf.DistanceKernel(obstacles, n)  # the 10 Hz filter's exact distances
        self._X_f = np.zeros((n, 3))  # reference points at the last filter
        self._small_k = n * obstacles.count <= 64
        self._rel_goal = self.rel_world.copy()
        self._rel_goal[0] = self.goal
        self._small = n * n <= 64  # small arrays: Python min/max over tolist() beats ndarray.max()

        # preallocated buffers
        self.out = Setpoints.zeros(n)
        self.out.yaw_sp[:] = self.yaw
        self.p_ref = np.zeros((n, 3))
        self.v_ref = np.zeros((n, 3))
        self._v_old = np.zeros((n, 3))
        self._pos_f = np.zeros((n, 3))  # filtered measured positions
        self._vel_f = np.zeros((n, 3))  # the measured velocities of the previous tick
        self._v_des = np.zeros((n, 3))
        self._F = np.zeros((n, 3))
        self._Fr = np.zeros((n, 3))
        self._wv = np.zeros((n, 3))
        self._tmp2 = np.zeros((n, 3))
        self._nrm2 = np.zeros(n)
        self._M = np.zeros((n, n))
        self._C = np.zeros((n, n))
        self._Lw = np.zeros((n, n))
        self._Vm = np.zeros((n, n))
        self._far = np.where(self._offdiag, 0.0, 1e9)  # diagonal never binds
        self._tmp = np.zeros((n, 3))
        self._ff = np.zeros((n, 3))
        self._slot_v = np.zeros((n, 3))  # V slots
        self._col = np.zeros((n, 3))  # column slots
        self._nrm = np.zeros(n)
        # E (pos - V slot), A (target - X), G (own goal slot - X) share one buffer so that one
        # einsum + sqrt gives the three norms (formation error, target distance, goal distance)
        self._EAG = np.zeros((3, n, 3))
        self._N3 = np.zeros((3, n))
        self._E, self._A, self._G = self._EAG
        self._d_tgt, self._rg = self._N3[1], self._N3[2]
        self._TG = np.zeros((2, n, 3))  # [targets, goal slots]: A and G from one subtraction
        self.out.formation_error = self._N3[0]  # a view: filled by the stacked norm
        self.out.slots = self._TG[0]  # a view: the targets
        self._TG[1] = self.goal_slots
        self._lim = np.zeros(n)
        self._w = np.zeros(n)
        self._w2 = np.zeros(n)
        self._k1 = np.zeros((n, obstacles.count))
        self._k2 = np.zeros((n, obstacles.count))
        self._D = np.zeros((n, n, 3))
        self._L2 = np.zeros((n, n))
        # trap detector (10 Hz ring buffer) and virtual targets (improved only, always allocated)
        self.window = max(2, int(round(config.trap_window_s / (self.dt * _SLOW_EVERY))))
        self._d_hist = np.zeros((n, self.window))
        self._v_hist = np.zeros((n, self.window, 3))
        self._v_sum = np.zeros((n, 3))
        self.vt_pos = self.out.virtual_target  # alias: the output shows the VT positions
        self.vt_engaged = np.zeros(n, dtype=bool)
        self.vt_t_on = np.full(n, -np.inf)
        self.vt_t_release = np.full(n, -np.inf)
        self.vt_gain = np.zeros(n)
        self.vt_events: list[tuple[float, int, str]] = []  # (t, uav index, "on"/"off")
        # formation break (column mode) state and the leader's breadcrumbs
        self._crumb = np.zeros((_CRUMBS, 3))
        self._crumb_s = np.zeros(_CRUMBS)
        self.break_events: list[tuple[float, str]] = []  # (t, "break"/"reform")
        self._col_rank_list = self.col_rank.tolist()
        self._heading_list = self.heading_u.tolist()
        self._look = np.linspace(0.0, 1.0, _LOOKAHEAD_SAMPLES) * cfg.break_lookahead
        self.reset(formation_slots(self.start, offsets, self.yaw))  # at rest on the start slots
        self._reset_done = False

    # ------------------------------------------------------------------------------------------
    def reset(self, pos: np.ndarray) -> None:
        """Start a flight from measured positions pos (n, 3) m, at rest."""
        pos = self._check(pos, "pos")
        self.p_ref[:] = pos
        self.v_ref[:] = 0.0
        self._pos_f[:] = pos
        self._vel_f[:] = 0.0
        self._pf_primed = False
        self._pf_on = False  # the filter is engaged (noise estimate above position_noise_floor)
        self._noise_var = 0.0  # m^2, online estimate of the position noise variance per axis
        self.out.pos_sp[:] = pos
        self.out.vel_sp[:] = 0.0
        self.out.acc_sp[:] = 0.0
        self._d_hist[:] = 0.0
        self._v_hist[:] = 0.0
        self._v_sum[:] = 0.0
        self._head = 0
        self._count = np.zeros(self.n, dtype=int)
        self.vt_engaged[:] = False
        self.vt_t_on[:] = -np.inf
        self.vt_t_release[:] = -np.inf
        self.vt_gain[:] = 0.0
        self._vt_any = False
        self.out.vt_active[:] = False
        self.vt_events.clear()
        self.break_events.clear()
        self.col_b = 0.0  # 0 = V formation, 1 = column
        self.broken = False
        self._t_blocked = -np.inf
        self._crumb[0] = pos[0]
        self._crumb_s[0] = 0.0
        self._crumb_list = [self._crumb[0].tolist()]  # the same path as Python floats (column slots)
        self._crumb_s_list = [0.0]
        self._n_crumb = 1
        self._s_leader = 0.0
        self._tick = 0
        self._refilter = True  # obstacle reach pre-filter at the first tick
        self._dmin = np.inf
        self._lead_lim = self.config.cruise_speed
        self._reset_done = True

    def goal_formation(self) -> np.ndarray:
        """(n, 3) m: the formation slots at the goal (leader: the goal)."""
        return self.goal_slots

    def goal_reached(self, pos: np.ndarray) -> bool:
        """Leader within tolerance of the goal and every follower of its slot in the goal formation."""
        d = np.asarray(pos, dtype=float) - self.goal_slots
        return bool(apf.einsum("ij,ij->i", d, d).max() <= self.formation.goal_tolerance**2)

    # ------------------------------------------------------------------------------------------
    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> Setpoints:
        """One planner tick from measured states pos (n, 3) m and vel (n, 3) m/s; returns `out`."""
        if pos.shape != (self.n, 3) or vel.shape != (self.n, 3):
            self._check(pos, "pos")
            self._check(vel, "vel")
        if not self._reset_done:
            self.reset(pos)
        cfg, out, dt = self.config, self.out, self.dt
        X, V, F, A, nrm = self.p_ref, self.v_ref, self._F, self._A, self._nrm
        improved = cfg.improved
        tmp = self._tmp
        _max = _pymax if self._small else _npmax
        pos = self._filter_positions(pos, vel)

        # 1. targets: V slots from the parents' measured positions; formation error against them
        slot_v = self._slot_v
        np.matmul(self._Ppar, pos, out=slot_v)  # parents' positions (row 0: 0)
        slot_v += self._rel_goal  # + R(psi)(d_i - d_parent); row 0: the goal
        # parent's reference velocity, predicted to this tick with its reference acceleration
        ff = self._ff
        np.multiply(out.acc_sp, dt, out=tmp)
        tmp += V
        np.matmul(self._Ppar, tmp, out=ff)  # row 0 (the leader): no feed-forward
        b = self.col_b
        tgt = out.slots
        if b > 0.0:
            col = self._column_slots()
            np.subtract(col, slot_v, out=tgt)
            tgt *= b
            tgt += slot_v
            np.matmul(self._Pcol, V, out=tmp)
            tmp -= ff
            tmp *= b
            ff += tmp
        else:
            tgt[:] = slot_v
        # formation error (to the V slot), distance to the current target (trap detector) and to
        # the own goal slot, from one stacked norm
        np.subtract(pos, slot_v, out=self._E)
        np.subtract(self._TG, X, out=self._EAG[1:])
        apf.einsum("kij,kij->ki", self._EAG, self._EAG, out=self._N3)
        np.sqrt(self._N3, out=self._N3)
        out.formation_error[0] = 0.0
        rg = self._rg

        # 2. forces at the reference points
        np.multiply(A, cfg.K, out=F)
        # horizontal and vertical parts saturated separately (altitude hold: a conic attraction
        # toward a far goal would leave almost nothing to correct a vertical offset)
        Fh = F[:, :2]
        apf.einsum("ij,ij->i", Fh, Fh, out=nrm)
        np.sqrt(nrm, out=nrm)
        np.maximum(nrm, _EPS, out=nrm)
        np.divide(self._att_cap, nrm, out=nrm)
        np.minimum(nrm, 1.0, out=nrm)
        Fh *= nrm[:, None]
        Fz = F[:, 2]
        np.maximum(Fz, -self._att_cap, out=Fz)  # = np.clip, without its Python wrapper
        np.minimum(Fz, self._att_cap, out=Fz)
        if improved and self._vt_any:
            self._blend_virtual_targets(t, F)
        G = self._G
        dist = normal = None
        near_obstacles = False
        if self.obstacles.count:
            if self._refilter or self._tick % _SLOW_EVERY == 0 or self._moved(X):
                self._filter_obstacles(X)
            if self.kernel.k:
                dist, normal = self.kernel(X)
                self._dmin = _min(dist) if self._small_k else float(dist.min())
                near_obstacles = self._dmin < self._rep_reach
        if near_obstacles:
            self._repulsion(dist, normal, G, rg, F)
        D, L2 = self._D, self._L2
        if self.n > 1:
            np.subtract(pos[:, None, :], pos[None, :, :], out=D)  # x_i - x_j, measured
            apf.einsum("ijc,ijc->ij", D, D, out=L2)
            L2 += self._diag_big  # the diagonal never binds (no self-pair)
            if (_min(L2) if self._small else float(L2.min())) < self._infl2:
                F += self._uav_repulsion(D, L2, L2 < self._infl2)

        # 3. desired velocity
        v_des = self._v_des
        np.multiply(F, cfg.speed_per_force, out=v_des)
        v_des += ff
        lim = self._lim
        np.multiply(rg, 2.0 * cfg.brake_accel, out=lim)
        np.sqrt(lim, out=lim)
        np.minimum(lim, cfg.cruise_speed, out=lim)
        if self.n > 1:
            e_max = _max(self._d_tgt[1:])
            frac = 1.0 - (e_max - cfg.formation_slow_start) / cfg.formation_slow_span
            want = cfg.cruise_speed * min(1.0, max(cfg.leader_min_speed_frac, frac))
            # the leader's formation slow-down is rate limited (brake_accel): a column behind it
            # must not be asked to stop faster than it can
            self._lead_lim = max(want, self._lead_lim - cfg.brake_accel * dt)
            if self._lead_lim < lim[0]:
                lim[0] = self._lead_lim
        apf.saturate_inplace(v_des, lim, nrm)
        # stopping-distance limits: obstacles first, then UAV pairs (last, so that an obstacle
        # limit cannot re-open a closing speed the pair limit removed)
        in_reach = dist is not None and (near_obstacles or self._obstacle_in_reach(dist))
        if in_reach:
            self._limit_obstacles(v_des, dist, normal)
        if self.n > 1:
            self._limit_pairs(v_des, D, L2, pos)

        # 4. kinematic reference, stopping-distance limits on the reference velocity itself
        v_old = self._v_old
        v_old[:] = V
        # accel-limited reference: v_ref moves toward v_des by at most accel_max dt per tick
        da = tmp
        np.subtract(v_des, V, out=da)
        apf.saturate_inplace(da, self._dv_lim, nrm)
        V += da
        if self._override:
            if self.n > 1:
                self._limit_pairs(V, D, L2, pos)
            if in_reach:
                self._limit_obstacles(V, dist, normal)
        elif in_reach and self._dmin < self._obs_stop:
            # backstop: a reference already inside the stopping margin (e.g. pulled by a virtual
            # target while its v_ref still carried an approach component) gets no approach speed
            self._limit_obstacles(V, dist, normal)
        # acceleration feed-forward: the slew's own acceleration (the optional overrides above are
        # not fed forward: a jumpy acc_sp goes straight to the attitude setpoint)
        np.multiply(da, self._inv_dt, out=out.acc_sp)
        v_old += V
        v_old *= 0.5 * dt
        X += v_old
        np.subtract(X, pos, out=tmp)
        apf.saturate_inplace(tmp, cfg.leash, nrm)
        np.add(pos, tmp, out=X)
        if min(X[:, 2].tolist()) < cfg.z_min + self._z_reach:
            # the ground: descent speed <= sqrt(2 a (z - z_min)) for the next tick, floor at z_min
            vz = np.maximum(X[:, 2] - cfg.z_min, 0.0)
            vz *= 2.0 * cfg.brake_accel
            np.sqrt(vz, out=vz)
            np.maximum(V[:, 2], -vz, out=V[:, 2])
            np.maximum(X[:, 2], cfg.z_min, out=X[:, 2])
        out.pos_sp[:] = X
        out.vel_sp[:] = V
        self._record_crumb()

        # 5. slow detectors (take effect from the next tick)
        self._tick += 1
        phase = self._tick % _SLOW_EVERY
        if phase == 0 and self.n > 1:
            self._update_break(t, slot_v)
        elif phase == 2 and improved:
            self._update_virtual_targets(t, tgt, v_des)
        return out

    def _filter_positions(self, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """Noise-gated complementary filter of the measured positions (docs/planner.md, section 9).

        Prediction x_p = x_f + (v_prev + v) dt / 2 (the measured velocities, trapezoid: no lag for a
        constant acceleration); innovation e = pos - x_p. The position noise is estimated online:
        s^2 = EMA of mean(e^2) over UAVs and axes, time constant `_NOISE_EST_TAU_S`. While
        s > `position_noise_floor` (engage; release below 2/3 of it: hysteresis) x_f = x_p + alpha e,
        alpha = dt / position_filter_tau, which cuts white noise sigma to
        sigma sqrt(alpha / (2 - alpha)) (0.33 sigma at tau = 0.1 s, 50 Hz). Otherwise x_f = pos
        exactly: a clean estimate (noise-free simulation, innovations ~0.1 mm) is used raw, bit for
        bit as before the filter. Returns the (n, 3) positions the planner uses.
        """
        pf, e = self._pos_f, self._tmp2
        if not self._pf_primed:
            pf[:] = pos
            self._vel_f[:] = vel
            self._pf_primed = True
            return pf
        np.add(self._vel_f, vel, out=e)
        e *= 0.5 * self.dt
        pf += e  # prediction
        np.subtract(pos, pf, out=e)  # innovation
        self._vel_f[:] = vel
        var = float(apf.einsum("ij,ij->", e, e)) / e.size
        self._noise_var += self._noise_beta * (var - self._noise_var)
        floor = self.config.position_noise_floor
        if self._pf_on:
            self._pf_on = self._noise_var > (2.0 / 3.0 * floor) ** 2
        else:
            self._pf_on = self._noise_var > floor * floor
        if self._pf_on and self._pf_alpha < 1.0:
            e *= self._pf_alpha
            pf += e
        else:
            pf[:] = pos
        return pf

    def _moved(self, X: np.ndarray) -> bool:
        """Has any reference point moved more than `_reach_move` since the last obstacle filter?"""
        d = self._tmp2
        np.subtract(X, self._X_f, out=d)
        apf.einsum("ij,ij->i", d, d, out=self._nrm2)
        return max(self._nrm2.tolist()) > self._reach_move**2

    def _filter_obstacles(self, X: np.ndarray) -> None:
        """10 Hz: restrict the per-tick kernel to obstacles within reach_keep + reach_move of some X."""
        dist = self._kernel_all(X)[0]
        keep = np.flatnonzero(dist.min(axis=0) < self._reach_keep + self._reach_move)
        if keep.shape != self.kernel.cols.shape or not np.array_equal(keep, self.kernel.cols):
            self.kernel.select(keep)
            k = len(keep)
            self._k1 = np.zeros((self.n, k))
            self._k2 = np.zeros((self.n, k))
            self._small_k = self.n * k <= 64
        self._X_f[:] = X
        self._refilter = False

    # ------------------------------------------------------------------------------------------
    def _repulsion(self, dist: np.ndarray, normal: np.ndarray, G: np.ndarray, rg: np.ndarray,
                   F: np.ndarray) -> None:
        """Add the obstacle repulsion (traditional or improved) to F in place (fused apf terms)."""
        cfg = self.config
        rho, a = self._k1, self._k2
        np.subtract(dist, cfg.obstacle_margin, out=rho)
        np.maximum(rho, apf.RHO_FLOOR, out=rho)  # effective distance rho_e
        np.divide(1.0, rho, out=a)
        a -= self._inv_rho0
        np.maximum(a, 0.0, out=a)  # 1/rho_e - 1/rho0 inside the influence region, else 0
        rho *= rho
        np.divide(a, rho, out=rho)  # a / rho_e^2
        Fr = self._Fr
        if not cfg.improved:
            rho *= cfg.eta
            apf.einsum("nk,nkc->nc", rho, normal, out=Fr)
            F += Fr
            return
        w = self._w  # q = (rho_g / L)^m, then w = q / (1 + q) (bounded) or q (Ge-Cui literal)
        np.multiply(rg, self._inv_L, out=w)
        np.power(w, cfg.m, out=w)
        # F_rep2 = 1/2 eta sum(a^2) dw/drho_g along n_RG = G / rho_g; dw/drho_g = m q / rho_g [/(1+q)^2]
        slope = cfg.m * w
        if self._bounded:
            qp1 = w + 1.0
            w /= qp1
            slope /= qp1 * qp1
        slope /= np.maximum(rg * rg, _EPS)
        rho *= (cfg.eta * w)[:, None]
        apf.einsum("nk,nkc->nc", rho, normal, out=Fr)  # F_rep1 along n_OR
        a *= a
        s = a.sum(axis=1)
        s *= 0.5 * cfg.eta
        s *= slope
        Fr += s[:, None] * G
        apf.saturate_inplace(Fr, cfg.rep_cap, self._nrm)
        F += Fr

    def _uav_repulsion(self, D: np.ndarray, L2: np.ndarray, near: np.ndarray) -> np.ndarray:
        """`apf.inter_uav_repulsion` on the tick's precomputed pair geometry (same numbers, fewer calls).

        D (n, n, 3) = x_i - x_j measured, L2 (n, n) squared distances, near (n, n) pairs inside the
        influence distance -> (n, 3) force, capped per UAV; ties of the twist's signs broken by UAV
        index (antisymmetric), as `apf.tie_sign`.
        """
        cfg = self.config
        le = np.sqrt(L2)
        le -= cfg.uav_core
        np.maximum(le, apf.RHO_FLOOR, out=le)
        mag = 1.0 / le
        mag -= self._inv_l0e
        mag /= le * le
        mag *= cfg.eta_uav * near
        if self.kappa != 0.0:
            S = np.sign(D)
            tie = np.abs(D) <= 1e-6
            np.copyto(S, self._tie3, where=tie)  # ties: the sign of the UAV index order
            f = np.matmul(S, self._twist_P)  # kappa [sgn dz, sgn dx, sgn dy]
            f += D
        else:
            f = D
        fn = np.sqrt(apf.einsum("ijc,ijc->ij", f, f))
        np.maximum(fn, _EPS, out=fn)
        mag /= fn
        out = apf.einsum("ij,ijc->ic", mag, f)
        return apf.saturate_inplace(out, cfg.uav_cap, self._nrm2)

    def _obstacle_in_reach(self, dist: np.ndarray) -> bool:
        vmax = float(self.config.cruise_speed)
        return self._dmin < self._obs_stop + vmax * vmax / (2.0 * self.config.brake_accel)

    def _limit_obstacles(self, V: np.ndarray, dist: np.ndarray, normal: np.ndarray) -> None:
        """Approach speed toward every surface <= sqrt(2 a (rho - stop)); two simultaneous passes."""
        a = self.config.brake_accel
        vmax = self._k1
        np.subtract(dist, self._obs_stop, out=vmax)
        np.maximum(vmax, 0.0, out=vmax)
        vmax *= 2.0 * a
        vmax += self._obs_rt2  # with a reaction delay, as in _limit_pairs
        np.sqrt(vmax, out=vmax)
        vmax -= self._obs_rt
        ex = self._k2
        for _ in range(2):  # two passes: a velocity squeezed between two surfaces meets both
            apf.einsum("nc,nkc->nk", V, normal, out=ex)  # -approach
            ex += vmax
            np.minimum(ex, 0.0, out=ex)  # -(excess)
            if not ex.any():
                return
            V -= apf.einsum("nk,nkc->nc", ex, normal)

    def _limit_pairs(self, V: np.ndarray, D: np.ndarray, L2: np.ndarray, pos: np.ndarray) -> None:
        """Every pair's closing speed <= sqrt(4 a (l - stop)), each UAV taking half the excess.

        l and the direction are MEASURED; the closing speed is that of the velocities the vehicles
        will actually fly, w = v + track_gain (p_ref - pos) (the position loop adds its correction
        toward the reference), so a vehicle catching up a lag is limited too; the excess is taken
        off v.
        """
        cfg = self.config
        l = np.sqrt(L2, out=self._Lw)
        np.maximum(l, _EPS, out=l)
        # stoppable closing speed with a reaction delay t_r (the vehicles lag their references):
        # v <= sqrt((a2 t_r)^2 + 2 a2 (l - stop)) - a2 t_r, a2 = 2 brake_accel (both brake)
        vmax = self._Vm
        np.subtract(l, self._pair_stop, out=vmax)
        np.maximum(vmax, 0.0, out=vmax)
        vmax *= 4.0 * cfg.brake_accel
        vmax += self._pair_rt2
        np.sqrt(vmax, out=vmax)
        vmax -= self._pair_rt  # the diagonal (L2 + 1e9) never binds
        w, A, C, s = self._wv, self._M, self._C, self._nrm2
        for _ in range(2):  # two passes: a correction of one pair may tighten a neighbouring one
            np.subtract(self.p_ref, pos, out=w)
            w *= cfg.track_gain
            w += V
            # A_ij = UAV i's approach speed toward j = -w_i.(x_i - x_j)/l = (w_i.x_j - w_i.x_i)/l
            np.matmul(w, pos.T, out=A)
            apf.einsum("ic,ic->i", w, pos, out=s)
            A -= s[:, None]
            A /= l
            np.add(A, A.T, out=C)  # closing speed of the pair
            C -= vmax  # excess
            if (max(C.ravel().tolist()) if self._small else float(C.max())) <= 0.0:
                return
            np.maximum(C, 0.0, out=C)
            # the excess is shared by how fast each UAV approaches the other: one that is moving
            # away (a front UAV) is never pushed into its own front neighbour
            np.maximum(A, 0.0, out=A)
            den = A + A.T
            den += _EPS
            A /= den
            C *= A
            C /= l
            V += apf.einsum("ij,ijc->ic", C, D)

    # ------------------------------------------------------------------------------------------
    def _record_crumb(self) -> None:
        """Append the leader's reference position to its path every `crumb_step` of arc length."""
        k = self._n_crumb - 1
        x = self.p_ref[0].tolist()
        c = self._crumb_list[-1]
        dx, dy, dz = x[0] - c[0], x[1] - c[1], x[2] - c[2]
        ds = math.sqrt(dx * dx + dy * dy + dz * dz)
        if ds < self.config.crumb_step:
            return
        if self._n_crumb == _CRUMBS:  # drop the oldest half (keeps arc lengths)
            h = _CRUMBS // 2
            self._crumb[:h] = self._crumb[h:]
            self._crumb_s[:h] = self._crumb_s[h:]
            del self._crumb_list[:h]
            del self._crumb_s_list[:h]
            self._n_crumb = h
            k = h - 1
        s_new = self._crumb_s_list[k] + ds
        self._crumb[k + 1] = x
        self._crumb_s[k + 1] = s_new
        self._crumb_list.append(x)
        self._crumb_s_list.append(s_new)
        self._n_crumb += 1
        self._s_leader = s_new

    def _column_slots(self) -> np.ndarray:
        """(n, 3) column targets: the leader's path at arc length s_leader - rank * column_trail."""
        if self.n > 16:
            return self._column_slots_np()
        # small swarms: the same arithmetic on Python floats (bit for bit: IEEE doubles either way),
        # ~5 us instead of ~25 NumPy calls
        m = self._n_crumb
        cs, cr = self._crumb_s_list, self._crumb_list
        s_lo, c0 = cs[0], cr[0]
        trail, s_l, hu = self.config.column_trail, self._s_leader, self._heading_list
        hi_j = max(m - 1, 1)
        rows = []
        for r in self._col_rank_list[1:]:
            s = s_l - r * trail
            j = min(max(bisect.bisect_left(cs, s, 0, m), 1), hi_j)
            if m >= 2:
                s0 = cs[j - 1]
                f = (s - s0) / max(cs[j] - s0, _EPS)
                f = 0.0 if f < 0.0 else (1.0 if f > 1.0 else f)
                p0, p1 = cr[j - 1], cr[j]
                row = [(p1[0] - p0[0]) * f + p0[0], (p1[1] - p0[1]) * f + p0[1], (p1[2] - p0[2]) * f + p0[2]]
            else:
                row = list(c0)
            if s < s_lo:  # behind the recorded path: extend it backwards along the heading
                e = s - s_lo
                row = [c0[0] + e * hu[0], c0[1] + e * hu[1], c0[2] + e * hu[2]]
            rows.append(row)
        col = self._col
        col[1:] = rows
        col[0] = self.goal
        return col

    def _column_slots_np(self) -> np.ndarray:
        m = self._n_crumb
        cs = self._crumb_s[:m]
        s = self._s_leader - self.col_rank * self.config.column_trail  # (n,)
        s_lo = cs[0]
        j = np.clip(np.searchsorted(cs, s), 1, max(m - 1, 1))
        col = self._col
        if m >= 2:
            s0, s1 = cs[j - 1], cs[j]
            f = np.clip((s - s0) / np.maximum(s1 - s0, _EPS), 0.0, 1.0)
            p0, p1 = self._crumb[j - 1], self._crumb[j]
            np.subtract(p1, p0, out=col)
            col *= f[:, None]
            col += p0
        else:
            col[:] = self._crumb[0]
        before = s < s_lo  # behind the recorded path: extend it backwards along the heading
        if before.any():
            col[before] = self._crumb[0] + (s[before] - s_lo)[:, None] * self.heading_u
        col[0] = self.goal
        return col

    def _update_break(self, t: float, slot_v: np.ndarray) -> None:
        """Break the V into a column when a follower's slot, or the way ahead of it, is narrow.

        Checked points: each follower's V slot plus (0 .. break_lookahead) along the leader's
        reference velocity direction (the heading when slow), never beyond the follower's goal
        slot. Blocked: any point nearer than `break_clearance` to a surface. The V re-forms
        `break_hold_s` after the last blocked check; the targets blend over `break_blend_s`.
        """
        cfg = self.config
        blocked = False
        if self.obstacles.count:
            v0 = self.v_ref[0]
            sp = math.hypot(v0[0], v0[1])
            u_v = np.array([v0[0], v0[1], 0.0]) / sp if sp > 1.0 else self.heading_u
            fol = slot_v[1:]
            to_goal = self.goal_slots[1:] - fol  # (n-1, 3)
            to_goal[:, 2] = 0.0
            gd = np.sqrt(apf.einsum("nc,nc->n", to_goal, to_goal))
            u_g = to_goal / np.maximum(gd, _EPS)[:, None]
            # along the leader's velocity (clipped at the goal slot's distance) and toward the goal slot
            ahead = np.maximum(to_goal @ u_v, 0.0)
            look_v = np.minimum(self._look[None, :], ahead[:, None])  # (n-1, S)
            look_g = np.minimum(self._look[None, :], gd[:, None])
            pts = np.concatenate(
                [fol[:, None, :] + look_v[..., None] * u_v, fol[:, None, :] + look_g[..., None] * u_g[:, None, :]],
                axis=1,
            )
            d = self._min_dist(pts.reshape(-1, 3))
            blocked = bool(d.min() < cfg.break_clearance)
        blocked = blocked or bool(self.vt_engaged.any())  # escaping a trap: stay in single file
        if blocked:
            self._t_blocked = t
        want = blocked or (t - self._t_blocked < cfg.break_hold_s)
        if want != self.broken:
            self.broken = want
            self.break_events.append((t, "break" if want else "reform"))
        step = _SLOW_EVERY * self.dt / cfg.break_blend_s
        self.col_b = min(1.0, self.col_b + step) if want else max(0.0, self.col_b - step)

    # ------------------------------------------------------------------------------------------
    def _blend_virtual_targets(self, t: float, F: np.ndarray) -> None:
        """F <- (1 - g) F + g F_vir for UAVs with an engaged (g = 1) or decaying VT."""
        cfg = self.config
        g = self.vt_gain
        eng = self.vt_engaged.tolist()
        rel = self.vt_t_release.tolist()
        dec = [i for i in range(self.n) if not eng[i] and math.isfinite(rel[i])]
        gl = [1.0 if e else 0.0 for e in eng]
        if dec:  # np.exp on the decaying UAVs, as before (same values)
            ex = np.exp(-(t - np.array([rel[i] for i in dec])) / cfg.vt_decay_tau).tolist()
            for i, v in zip(dec, ex):
                gl[i] = v
        g[:] = gl
        np.greater(g, _VT_ACTIVE_GAIN, out=self.out.vt_active)
        if not any(v > _VT_ACTIVE_GAIN for v in gl):
            g[:] = 0.0
            self.vt_t_release[:] = -np.inf
            self._vt_any = False
            return
        # F_vir = -phi phi_scale (X - X_v), saturated at the attraction cap (apf.saturate's arithmetic)
        fv = self._wv
        np.subtract(self.p_ref, self.vt_pos, out=fv)
        fv *= -(cfg.phi * cfg.phi_scale)
        sq = self._tmp2
        np.multiply(fv, fv, out=sq)
        nv = np.sqrt(np.add.reduce(sq, axis=-1))
        np.maximum(nv, _EPS, out=nv)
        np.divide(self._att_cap, nv, out=nv)
        np.minimum(nv, 1.0, out=nv)
        fv *= nv[:, None]
        fv *= g[:, None]
        omg = 1.0 - g
        omg = omg[:, None]
        F *= omg
        F += fv
        self._ff *= omg

    def _update_virtual_targets(self, t: float, targets: np.ndarray, v_cmd: np.ndarray) -> None:
        """Trap detector (10 Hz ring buffer), VT placement and release; the rule in docs/planner.md."""
        cfg, X, h = self.config, self.p_ref, self._head
        d_now = self._d_tgt
        d_old = self._d_hist[:, h].copy()
        self._v_sum -= self._v_hist[:, h]
        self._d_hist[:, h] = d_now
        self._v_hist[:, h] = v_cmd
        self._v_sum += v_cmd
        self._head = (h + 1) % self.window
        full = self._count >= self.window
        self._count += 1

        if self.vt_engaged.any():
            for i in np.flatnonzero(self.vt_engaged):
                on_for = t - self.vt_t_on[i]
                reached = float(np.linalg.norm(X[i] - self.vt_pos[i])) <= cfg.vt_reach
                clear = on_for >= _LOS_MIN_ENGAGED_S and self._path_clear(X[i], targets[i])
                if reached or clear or on_for >= cfg.vt_timeout_s:
                    self.vt_engaged[i] = False
                    self.vt_t_release[i] = t
                    self._count[i] = 0
                    self.vt_events.append((t, int(i), "off"))

        mean_v = np.sqrt(apf.einsum("ij,ij->i", self._v_sum, self._v_sum)) / self.window
        trapped = (
            full
            & ~self.vt_engaged
            & (d_now > cfg.trap_min_dist)
            & (d_old - d_now < cfg.trap_progress)
            & (mean_v < cfg.trap_speed)
            & (self._leader_only if self.col_b > 0.0 else True)  # a column follows a free path
        )
        if trapped.any():
            for i in np.flatnonzero(trapped):
                self.vt_pos[i] = self._place_virtual_target(X[i], targets[i], i)
                self.vt_engaged[i] = True
                self.vt_t_on[i] = t
                self._count[i] = 0
                self.vt_events.append((t, int(i), "on"))
            self._vt_any = True

    def _min_dist(self, pts: np.ndarray) -> np.ndarray:
        """(m, 3) -> (m,) nearest-surface distance via a cached `DistanceKernel` per point count."""
        m = pts.shape[0]
        ker = self._kernels.get(m)
        if ker is None:
            ker = self._kernels[m] = apf.DistanceKernel(self.obstacles, m)
        return ker.min_distance(pts)

    def _path_clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Straight path a -> b never nearer a surface than min(vt_clearance, clearance at a)."""
        if self.obstacles.count == 0:
            return True
        s = np.linspace(0.0, 1.0, _PATH_SAMPLES)[:, None]
        d = self._min_dist(a[None, :] + s * (b - a)[None, :])
        return bool(d[1:].min() >= min(self.config.vt_clearance, d[0]))

    def _place_virtual_target(self, x: np.ndarray, target: np.ndarray, i: int) -> np.ndarray:
        """The placement rule (docs/planner.md); x, target (3,) -> X_v (3,).

        With u the horizontal unit vector to the target and p = z x u (left), candidates
        C = X - b u + s d p for sides s = +-1, lateral offsets d = vt_step .. vt_max_offset and
        set-backs b in {0, 2, 4, 6} m. Feasible: `vt_clearance` at C, the straight path X -> C never
        nearer a surface than the UAV is now (or vt_clearance), and C sees the target (path
        C -> target keeps vt_clearance). The VT is the feasible candidate with the least detour
        d + 2b; a tie (symmetric obstacle) goes to the side with more free lateral space, then to
        the left. If nothing is feasible: the free lateral point farthest out on the freer side.
        """
        cfg = self.config
        u = target - x
        u[2] = 0.0
        nu = float(np.linalg.norm(u))
        u = u / nu if nu > 1e-9 else self.heading_u.copy()
        p = np.array([-u[1], u[0], 0.0])  # left of the target direction
        if self.obstacles.count == 0:
            return x + cfg.vt_max_offset * p
        d = np.arange(1, int(cfg.vt_max_offset / cfg.vt_step) + 1) * cfg.vt_step  # (nd,)
        sides = np.array([1.0, -1.0])
        b = np.array(_SETBACKS)
        cand = (
            x[None, None, None, :]
            - b[:, None, None, None] * u
            + sides[None, :, None, None] * d[None, None, :, None] * p
        )  # (nb, 2, nd, 3)
        flat = cand.reshape(-1, 3)
        s = np.linspace(0.0, 1.0, _PATH_SAMPLES)[None, :, None]
        to_c = x[None, None, :] + s * (flat - x)[:, None, :]  # (N, S, 3)
        to_t = flat[:, None, :] + s * (target - flat)[:, None, :]
        md = self.obstacles.min_distance(np.concatenate([to_c, to_t], axis=1).reshape(-1, 3))
        md = md.reshape(flat.shape[0], 2 * _PATH_SAMPLES)
        d_here = float(self.obstacles.min_distance(x[None, :])[0])
        path_ok = md[:, 1:_PATH_SAMPLES].min(axis=1) >= min(cfg.vt_clearance, d_here) * 0.95
        cand_ok = md[:, _PATH_SAMPLES - 1] >= cfg.vt_clearance
        los_ok = md[:, _PATH_SAMPLES:].min(axis=1) >= cfg.vt_clearance
        ok = (path_ok & cand_ok & los_ok).reshape(len(b), 2, len(d))
        lat_free = path_ok.reshape(len(b), 2, len(d))[0]
        free = np.array([_free_length(lat_free[k], d) for k in range(2)])
        if ok.any():
            cost = np.where(ok, d[None, None, :] + 2.0 * b[:, None, None], np.inf)
            best = cost.min(axis=(0, 2))  # per side
            if abs(best[0] - best[1]) < 0.5 * cfg.vt_step:
                k = 0 if free[0] >= free[1] else 1  # symmetric: more free space, then left
            else:
                k = int(np.argmin(best))
            ib, idd = np.unravel_index(np.argmin(cost[:, k, :]), cost[:, k, :].shape)
            return cand[ib, k, idd].copy()
        k = 0 if free[0] >= free[1] else 1
        return x + sides[k] * max(free[k], cfg.vt_step) * p

    def _check(self, arr: np.ndarray, name: str) -> np.ndarray:
        a = np.asarray(arr, dtype=float)
        if a.shape != (self.n, 3):
            raise ValueError(f"SwarmPlanner: {name} must have shape ({self.n}, 3), got {a.shape}")
        return a


def _free_length(ok: np.ndarray, d: np.ndarray) -> float:
    """Largest offset d[j] such that ok[:j+1] all hold (0 if ok[0] fails); ok, d (nd,)."""
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return float(d[-1])
    return float(d[bad[0] - 1]) if bad[0] > 0 else 0.0


def _min(a: np.ndarray) -> float:
    """Minimum of a small array: Python's min over tolist() (~3x faster than ndarray.min at n ~ 25)."""
    return min(a.ravel().tolist())


def _pymax(a: np.ndarray) -> float:
    return max(a.tolist())


def _npmax(a: np.ndarray) -> float:
    return float(a.max())
