"""SwarmPlanner: APF forces -> kinematic reference -> position/velocity/acceleration/yaw setpoints.

One object plans for the whole swarm at the planner rate (50 Hz), vectorised over UAVs and
obstacles; every per-tick array is allocated in ``__init__`` and reused.

Pipeline per tick (``step``), for every UAV i at once:

1. Targets. Leader: the goal. Follower i: its slot = its parent's MEASURED position +
   R(psi)(d_i - d_parent), psi the formation heading (atan2 of goal - start in xy, held fixed).
2. Forces, evaluated at the UAV's reference point p_ref (the paper's "point mass", which the
   vehicle tracks and which is leashed to within `leash` of the measured position). Evaluating at
   the reference rather than the noisy, lagging measurement keeps the APF an internal smooth
   dynamical system (no feedback of estimator noise or tracking lag into the gradient); the leash
   ties it to reality, and since the reference leads the vehicle the repulsion acts slightly early.
   - attraction -K (X - target), saturated at `attraction_cap` (the force that commands cruise
     speed: conic beyond 6 m by default);
   - obstacle repulsion on the effective distance rho - obstacle_margin (see `controllers.apf`):
     traditional = Khatib, uncapped; improved = Ge-Cui with (rho_g / rho0)^m, rho_g the distance
     to the UAV's own goal slot (the leader's: the goal), capped at `rep_cap`;
   - UAV-UAV repulsion below `uav_influence` (1.3 m > l_safe = 1.0 m, so the 1.0 m threshold is
     defended, not merely reached), with the kappa*sgn twist in the improved planner (kappa = 0,
     plain radial, in the traditional one). This term, and the pair closing-speed limit below,
     use the MEASURED positions: the real separation is what must stay above 1.0 m, and the
     references of two UAVs may lead their vehicles by different amounts;
   - improved only: the virtual-target attraction (below).
3. Desired velocity v_des = speed_per_force * F (+ parent's measured velocity for followers:
   x_i' = -grad V_i + x_parent'), saturated at: cruise; for the leader, cruise scaled down while
   the worst follower formation error is large (the paper's leader step-size adjustment); for
   everybody, sqrt(2 brake_accel d) with d the distance to its goal slot (stops without overshoot).
   Then, per obstacle, the approach speed toward the surface is limited to
   sqrt(2 brake_accel (rho - obstacle_safe - stop_margin)): an accel-limited reference at 6 m/s
   needs ~5 m to stop, more than the repulsion's steep part, so without this a velocity-commanded
   APF overshoots into the wall. This is a stopping-distance (safety) bound for both planners; it
   only removes the velocity component into an obstacle and cannot create an escape, so the
   traditional planner still stalls in its local minima. Likewise every UAV pair's closing speed
   is limited to sqrt(4 brake_accel (l - l_safe - stop_margin)) (pairs nearer than `pair_reach`).
4. Reference: v_ref slews toward v_des with |a| <= accel_max, p_ref integrates v_ref
   (trapezoid), p_ref is leashed to |p_ref - pos| <= leash and floored at z_min.
   Setpoints: pos_sp = p_ref, vel_sp = v_ref, acc_sp = the reference acceleration, yaw_sp = psi.

Virtual targets (improved only).

- Detector: a ring buffer of the last ``trap_window_s`` of ticks per UAV. UAV i is trapped when the
  window is full, it is farther than `trap_min_dist` from its target, its distance to the target
  fell by less than `trap_progress` over the window, and the window MEAN of its commanded velocity
  vector is below `trap_speed` (a stall has a small resultant, an oscillation a small mean; a UAV
  sliding around an obstacle at speed has neither). Table 1's |F_total| < 0.1 is 1 mm/s here, far
  below any estimator's noise, hence the windowed velocity test.
- Placement: with u the horizontal unit vector to the target and p = z x u (left), candidates
  C = X - b u + s d p for sides s = +-1, lateral offsets d = vt_step .. vt_max_offset and set-backs
  b in {0, 2, 4, 6} m (set-backs only matter in concave traps). A candidate is feasible when it
  has `vt_clearance` to every surface, the straight path X -> C never comes closer to a surface
  than the UAV is now (or vt_clearance), and the straight path C -> target keeps `vt_clearance`:
  i.e. it clears the blocking obstacle's influence and sees the target. The VT is the feasible
  candidate with the least detour d + 2b; ties (a symmetric obstacle) go to the side with more
  free lateral space, then to the left. If nothing is feasible, the free lateral point farthest
  out on the side with more free space.
- While engaged the VT takes over the attraction: F_a = (1 - g) F_att(target) + g F_vir, with
  F_vir = -phi*phi_scale (X - X_v) saturated like the attraction. (The paper adds F_vir on top,
  but with Table 1's phi = 10 << K = 100 the added pull cannot move a UAV held against a wide
  obstacle; phi_scale = 10 makes the VT pull equal to the goal's.) Followers' feed-forward is
  scaled by (1 - g) as well.
- Release: when the UAV is within `vt_reach` of X_v, or (after 0.5 s) its straight path to the
  target is clear in the sense above, or after `vt_timeout_s`. Then g = exp(-(t - t_release) /
  vt_decay_tau), so the final convergence to the goal is the untouched improved APF; the detector
  window restarts.

The traditional planner has none of this and is meant to fail as the paper shows (local minima,
GNRON). The planner never reads simulator state, only what ``step`` receives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers import apf
from controllers.formation import (
    follower_slots,
    formation_heading,
    formation_slots,
    relative_offsets,
    validate_topology,
)
from controllers.obstacles import ObstacleField
from controllers.planner_config import PlannerConfig

_SETBACKS = (0.0, 2.0, 4.0, 6.0)  # m, VT candidate set-backs against the target direction
_PATH_SAMPLES = 12  # samples per straight path in the clearance checks
_LOS_MIN_ENGAGED_S = 0.5  # s, VT kept at least this long before a line-of-sight release
_VT_ACTIVE_GAIN = 1e-3  # vt_active while the (decaying) VT gain exceeds this


@dataclass(frozen=True)
class FormationSpec:
    """The swarm's mission: formation geometry, topology, start and goal."""

    offsets: np.ndarray  # (n, 3) m, formation frame (x to goal, y left, z up); row 0 = leader = 0
    parents: np.ndarray  # (n,) int, 1-based parent UAV number, 0 for the leader
    start: np.ndarray  # (3,) m, leader start
    goal: np.ndarray  # (3,) m, leader goal
    goal_tolerance: float  # m


@dataclass
class PlannerOutput:
    """Setpoints and diagnostics; preallocated once and filled in place every tick."""

    pos_sp: np.ndarray  # (n, 3) m
    vel_sp: np.ndarray  # (n, 3) m/s
    acc_sp: np.ndarray  # (n, 3) m/s^2
    yaw_sp: np.ndarray  # (n,) rad
    slots: np.ndarray  # (n, 3) m, each UAV's slot in the world (leader: the goal)
    virtual_target: np.ndarray  # (n, 3) m, last virtual target placed (meaningful where vt_active)
    vt_active: np.ndarray  # (n,) bool, a virtual target is engaged or still decaying
    formation_error: np.ndarray  # (n,) m, measured distance to the slot (leader: 0)

    @classmethod
    def zeros(cls, n: int) -> "PlannerOutput":
        return cls(
            pos_sp=np.zeros((n, 3)),
            vel_sp=np.zeros((n, 3)),
            acc_sp=np.zeros((n, 3)),
            yaw_sp=np.zeros(n),
            slots=np.zeros((n, 3)),
            virtual_target=np.zeros((n, 3)),
            vt_active=np.zeros(n, dtype=bool),
            formation_error=np.zeros(n),
        )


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
        self.config = config
        self.formation = formation
        self.obstacles = obstacles
        self.dt = float(dt)
        n = offsets.shape[0]
        self.n = n
        self.start = np.asarray(formation.start, dtype=float).reshape(3)
        self.goal = np.asarray(formation.goal, dtype=float).reshape(3)
        self.yaw = formation_heading(self.start, self.goal)
        self.parent_idx = np.maximum(parents.astype(int) - 1, 0)  # (n,) 0-based, leader -> 0
        self.is_follower = np.arange(n) > 0
        self.rel_world = relative_offsets(offsets, parents, self.yaw)  # (n, 3)
        self.goal_slots = formation_slots(self.goal, offsets, self.yaw)  # (n, 3)
        self.kappa = config.kappa if config.improved else 0.0

        self.out = PlannerOutput.zeros(n)
        self.out.yaw_sp[:] = self.yaw
        self.p_ref = np.zeros((n, 3))
        self.v_ref = np.zeros((n, 3))
        self._v_des = np.zeros((n, 3))
        self._v_old = np.zeros((n, 3))
        self._ff_scale = np.zeros(n)
        # Trap detector ring buffers and virtual-target state (improved only, but always allocated).
        self.window = max(2, int(round(config.trap_window_s / self.dt)))
        self._d_hist = np.zeros((n, self.window))  # distance to target, m
        self._v_hist = np.zeros((n, self.window, 3))  # commanded velocity, m/s
        self._v_sum = np.zeros((n, 3))
        self._head = 0
        self._count = np.zeros(n, dtype=int)
        self.vt_pos = self.out.virtual_target  # alias: the output shows the VT positions
        self.vt_engaged = np.zeros(n, dtype=bool)
        self.vt_t_on = np.full(n, -np.inf)
        self.vt_t_release = np.full(n, -np.inf)
        self.vt_gain = np.zeros(n)
        self.vt_events: list[tuple[float, int, str]] = []  # (t, uav index, "on"/"off") diagnostics
        self._reset_done = False

    # ------------------------------------------------------------------------------------------
    def reset(self, pos: np.ndarray) -> None:
        """Start a flight from measured positions pos (n, 3) m, at rest."""
        pos = self._check(pos, "pos")
        self.p_ref[:] = pos
        self.v_ref[:] = 0.0
        self.out.pos_sp[:] = pos
        self.out.vel_sp[:] = 0.0
        self.out.acc_sp[:] = 0.0
        self._d_hist[:] = 0.0
        self._v_hist[:] = 0.0
        self._v_sum[:] = 0.0
        self._head = 0
        self._count[:] = 0
        self.vt_engaged[:] = False
        self.vt_t_on[:] = -np.inf
        self.vt_t_release[:] = -np.inf
        self.vt_gain[:] = 0.0
        self.out.vt_active[:] = False
        self.vt_events.clear()
        self._reset_done = True

    def goal_formation(self) -> np.ndarray:
        """(n, 3) m: the formation slots at the goal (leader: the goal)."""
        return self.goal_slots

    def goal_reached(self, pos: np.ndarray) -> bool:
        """Leader within tolerance of the goal and every follower of its slot in the goal formation."""
        pos = self._check(pos, "pos")
        err = np.linalg.norm(pos - self.goal_slots, axis=1)
        return bool(np.all(err <= self.formation.goal_tolerance))

    # ------------------------------------------------------------------------------------------
    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> PlannerOutput:
        """One planner tick from measured states pos (n, 3) m and vel (n, 3) m/s; returns `out`."""
        if not self._reset_done:
            self.reset(pos)
        cfg, out, dt = self.config, self.out, self.dt
        pos = self._check(pos, "pos")
        vel = self._check(vel, "vel")
        X = self.p_ref

        # 1. targets and formation error
        slots = follower_slots(pos, self.parent_idx, self.rel_world, self.goal, out.slots)
        out.formation_error[:] = np.linalg.norm(pos - slots, axis=1)
        out.formation_error[0] = 0.0

        # 2. forces at the reference points
        att_cap = cfg.attraction_cap
        F = apf.saturate(apf.attraction(X, slots, cfg.K), att_cap)
        if cfg.improved:
            dec = ~self.vt_engaged & np.isfinite(self.vt_t_release)
            g = self.vt_gain
            g[:] = 0.0
            g[self.vt_engaged] = 1.0
            g[dec] = np.exp(-(t - self.vt_t_release[dec]) / cfg.vt_decay_tau)
            if np.any(g > 0.0):
                f_vir = apf.saturate(
                    apf.virtual_attraction(X, self.vt_pos, cfg.phi * cfg.phi_scale), att_cap
                )
                F = (1.0 - g)[:, None] * F + g[:, None] * f_vir
            np.greater(g, _VT_ACTIVE_GAIN, out=out.vt_active)
        dist = normal = None
        if self.obstacles.count:
            dist, normal = self.obstacles.surface_distance(X)
            if cfg.improved:
                F += apf.repulsion_improved(
                    X, self.goal_slots, dist, normal, cfg.eta, cfg.rho0, cfg.m,
                    cfg.goal_weight_length, cfg.obstacle_margin, cfg.rep_cap,
                )
            else:
                F += apf.repulsion_traditional(dist, normal, cfg.eta, cfg.rho0, cfg.obstacle_margin)
        if self.n > 1:
            F += apf.inter_uav_repulsion(
                pos, cfg.eta_uav, cfg.uav_influence, cfg.uav_core, self.kappa, cfg.uav_cap
            )

        # 3. desired velocity
        v_des = self._v_des
        np.multiply(F, cfg.speed_per_force, out=v_des)
        ff = self._ff_scale
        ff[:] = self.is_follower
        if cfg.improved:
            ff *= 1.0 - self.vt_gain
        v_des += ff[:, None] * vel[self.parent_idx]
        limit = np.full(self.n, cfg.cruise_speed)
        if self.n > 1:
            e_max = float(out.formation_error[1:].max())
            frac = 1.0 - (e_max - cfg.formation_slow_start) / cfg.formation_slow_span
            limit[0] *= min(1.0, max(cfg.leader_min_speed_frac, frac))
        d_goal = np.linalg.norm(X - self.goal_slots, axis=1)
        np.minimum(limit, np.sqrt(2.0 * cfg.brake_accel * d_goal), out=limit)
        v_des[:] = apf.saturate(v_des, limit)
        self._apply_stop_limits(v_des, pos, dist, normal)

        # 4. kinematic reference
        v_old = self._v_old
        v_old[:] = self.v_ref
        self.v_ref += apf.saturate(v_des - self.v_ref, cfg.accel_max * dt)
        # Safety override: the stopping-distance limits bind on the reference velocity itself too
        # (the slew above spends its acceleration budget on the whole vector, e.g. on a turn, and
        # could leave a closing component standing); this may exceed accel_max for a few ticks.
        self._apply_stop_limits(self.v_ref, pos, dist, normal)
        np.multiply(self.v_ref - v_old, 1.0 / dt, out=out.acc_sp)
        self.p_ref += 0.5 * dt * (v_old + self.v_ref)
        lead = apf.saturate(self.p_ref - pos, cfg.leash)
        np.add(pos, lead, out=self.p_ref)
        low = self.p_ref[:, 2] < cfg.z_min
        if np.any(low):
            self.p_ref[low, 2] = cfg.z_min
            self.v_ref[low, 2] = np.maximum(self.v_ref[low, 2], 0.0)
        out.pos_sp[:] = self.p_ref
        out.vel_sp[:] = self.v_ref

        # 5. trap detector and virtual-target bookkeeping (takes effect next tick)
        if cfg.improved:
            self._update_virtual_targets(t, slots, v_des)
        return out

    def _apply_stop_limits(
        self, v: np.ndarray, pos: np.ndarray, dist: np.ndarray | None, normal: np.ndarray | None
    ) -> None:
        """Stopping-distance limits, in place on v (n, 3): UAV pairs (measured), then obstacles."""
        cfg = self.config
        if self.n > 1:
            apf.limit_pair_approach(
                v, pos, cfg.l_safe + cfg.stop_margin, cfg.brake_accel, cfg.pair_reach
            )
        if dist is not None:
            apf.limit_approach_speed(
                v, dist, normal, cfg.obstacle_safe + cfg.stop_margin, cfg.brake_accel
            )

    # ------------------------------------------------------------------------------------------
    def _update_virtual_targets(self, t: float, targets: np.ndarray, v_cmd: np.ndarray) -> None:
        cfg, X, h = self.config, self.p_ref, self._head
        d_now = np.linalg.norm(X - targets, axis=1)
        d_old = self._d_hist[:, h].copy()
        self._v_sum -= self._v_hist[:, h]
        self._d_hist[:, h] = d_now
        self._v_hist[:, h] = v_cmd
        self._v_sum += v_cmd
        self._head = (h + 1) % self.window
        full = self._count >= self.window  # the oldest slot held a sample from this window
        self._count += 1

        # release engaged virtual targets
        if np.any(self.vt_engaged):
            for i in np.flatnonzero(self.vt_engaged):
                on_for = t - self.vt_t_on[i]
                reached = np.linalg.norm(X[i] - self.vt_pos[i]) <= cfg.vt_reach
                clear = on_for >= _LOS_MIN_ENGAGED_S and self._path_clear(X[i], targets[i])
                if reached or clear or on_for >= cfg.vt_timeout_s:
                    self.vt_engaged[i] = False
                    self.vt_t_release[i] = t
                    self._count[i] = 0
                    self.vt_events.append((t, int(i), "off"))

        mean_v = np.linalg.norm(self._v_sum, axis=1) / self.window
        trapped = (
            full
            & ~self.vt_engaged
            & (d_now > cfg.trap_min_dist)
            & (d_old - d_now < cfg.trap_progress)
            & (mean_v < cfg.trap_speed)
        )
        for i in np.flatnonzero(trapped):
            self.vt_pos[i] = self._place_virtual_target(X[i], targets[i], i)
            self.vt_engaged[i] = True
            self.vt_t_on[i] = t
            self._count[i] = 0
            self.vt_events.append((t, int(i), "on"))

    def _path_clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Straight path a -> b never nearer a surface than min(vt_clearance, clearance at a)."""
        if self.obstacles.count == 0:
            return True
        s = np.linspace(0.0, 1.0, _PATH_SAMPLES)[:, None]
        d = self.obstacles.min_distance(a[None, :] + s * (b - a)[None, :])
        return bool(d[1:].min() >= min(self.config.vt_clearance, d[0]))

    def _place_virtual_target(self, x: np.ndarray, target: np.ndarray, i: int) -> np.ndarray:
        """The placement rule of the module docstring; x, target (3,) -> X_v (3,)."""
        cfg = self.config
        u = target - x
        u[2] = 0.0
        nu = np.linalg.norm(u)
        u = u / nu if nu > 1e-9 else np.array([np.cos(self.yaw), np.sin(self.yaw), 0.0])
        p = np.array([-u[1], u[0], 0.0])  # left of the target direction
        if self.obstacles.count == 0:
            return x + cfg.vt_max_offset * p
        d = np.arange(1, int(cfg.vt_max_offset / cfg.vt_step) + 1) * cfg.vt_step  # (nd,)
        sides = np.array([1.0, -1.0])
        b = np.array(_SETBACKS)
        # candidates (nb, 2, nd, 3)
        cand = (
            x[None, None, None, :]
            - b[:, None, None, None] * u
            + sides[None, :, None, None] * d[None, None, :, None] * p
        )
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
        # free lateral space per side (no set-back): the farthest offset reachable in a straight line
        lat_free = path_ok.reshape(len(b), 2, len(d))[0]
        free = np.array([_free_length(lat_free[k], d) for k in range(2)])
        if ok.any():
            cost = d[None, None, :] + 2.0 * b[:, None, None]
            cost = np.where(ok, cost, np.inf)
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
