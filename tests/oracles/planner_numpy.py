"""The planner's per-tick stages derived again, vectorised NumPy: the tests' oracle for the stage kernels.

`numpy_planner` builds a `SwarmPlanner` and replaces each stage kernel call by a NumPy function
written from the stage's definition (whole-array operations, matrix products for the parent and
predecessor selections, einsum reductions), not from the kernel's loops: the position filter, the V
slots and feed-forward, the column slots, the target distances, the obstacle surface distances
(sdf_numpy.py), the pair geometry and the reach filter's motion test, the attraction, both obstacle laws and the engineered pair law, the command and
its saturation, the goal braking and the leader's formation speed, both safety-filter limits, the
windowed trap detector, the break detector's lookahead, the uniform slew and the reference's
integration, leash and ground. What has no second derivation (the brake-first slew, the feed-forward
low-pass, the guard, the trail pursuit, the goal fit, the virtual targets, the jerk-limited shaper,
the paper's pair law) runs its one body, interpreted. tests/test_planner_compiled.py flies this
planner and the compiled one on the same inputs and holds every output to 1e-9.
"""

from __future__ import annotations

import math
from types import MethodType

import numpy as np

from swarm_mj.controllers.planning.attraction import AttractiveField
from swarm_mj.controllers.planning.geometry import ObstacleGeometry, PairGeometry
from swarm_mj.controllers.planning.leader_follower import GoalBraking, LeaderFollower
from swarm_mj.controllers.planning.obstacle_repulsion import GeCuiRepulsion, KhatibRepulsion
from swarm_mj.controllers.planning.planner import SwarmPlanner
from swarm_mj.controllers.planning.position_filter import NOISE_EST_TAU_S, S_ENGAGED, S_NOISE_VAR
from swarm_mj.controllers.planning.reference import AccelLimitedReference
from swarm_mj.controllers.planning.safety_filter import SafetyFilter
from swarm_mj.controllers.planning.single_file import SingleFile
from swarm_mj.controllers.planning.state import PlanState
from swarm_mj.controllers.planning.trap_detection import WindowedTrapDetector
from swarm_mj.controllers.planning.uav_repulsion import KhatibPairRepulsion
from swarm_mj.controllers.planning.virtual_targets import VirtualTargets

from oracles import sdf_numpy
from oracles.apf import RHO_FLOOR, saturate

EPS = 1e-9
REACH_MOVE_M = 1.0


def saturate_inplace(v: np.ndarray, limit) -> None:
    v[:] = saturate(v, limit)


# --- the planner's own arithmetic ------------------------------------------------------------------
def measure_targets(st: PlanState) -> None:
    np.subtract(st.pos, st.slot_v, out=st.slot_error)
    np.subtract(st.targets, st.p_ref, out=st.to_target)
    np.subtract(st.goal_slots, st.p_ref, out=st.to_goal_slot)
    for k, d in enumerate((st.slot_error, st.to_target, st.to_goal_slot)):
        st.norms[k] = np.sqrt(np.einsum("ij,ij->i", d, d))
    st.norms[0, 0] = 0.0  # the leader has no formation error


def command(force, speed_per_force, ff, cruise, v_des, lim) -> None:
    v_des[:] = force * speed_per_force + ff
    lim[:] = cruise


def pair_update(self: PairGeometry, st: PlanState) -> None:
    if st.n < 2:
        return
    st.pair_diff[:] = st.pos[:, None, :] - st.pos[None, :, :]
    st.pair_dist2[:] = np.einsum("ijc,ijc->ij", st.pair_diff, st.pair_diff) + np.where(st.offdiag, 0.0, 1e9)
    self.min_dist2 = float(st.pair_dist2.min())


def moved(self: ObstacleGeometry, X: np.ndarray) -> bool:
    d = X - self.x_filtered
    return float(np.einsum("ij,ij->i", d, d).max()) > REACH_MOVE_M**2


# --- stages ----------------------------------------------------------------------------------------
def position_filter_of(cfg, dt: float):
    """The position filter's step after priming, as the stage's kernel is called."""
    def step(pf, vel_prev, e, pos, vel, params, state) -> None:
        pf += 0.5 * dt * (vel_prev + vel)  # prediction (trapezoid)
        e[:] = pos - pf  # innovation
        vel_prev[:] = vel
        beta = min(1.0, dt / NOISE_EST_TAU_S)
        var = state[S_NOISE_VAR] + beta * (float(np.mean(e * e)) - state[S_NOISE_VAR])
        floor = cfg.position_noise_floor
        engaged = var > ((2.0 / 3.0 * floor) ** 2 if state[S_ENGAGED] > 0.0 else floor**2)  # hysteresis
        state[S_NOISE_VAR], state[S_ENGAGED] = var, float(engaged)
        tau = cfg.position_filter_tau
        alpha = 1.0 if tau <= 0.0 else min(1.0, dt / tau)
        if engaged and alpha < 1.0:
            pf += alpha * e
        else:
            pf[:] = pos

    return step


def leader_follower_targets(self: LeaderFollower, t: float, st: PlanState) -> None:
    st.slot_v[:] = st.select_parent @ st.pos + st.slot_offset  # row 0: the goal
    st.feed_forward[:] = st.select_parent @ (st.v_ref + st.dt * st.out.acc_sp)  # the leader: none
    st.targets[:] = st.slot_v


def leader_limit_speed(self: LeaderFollower, t: float, st: PlanState, lim: np.ndarray) -> None:
    if st.n < 2:
        return
    cfg = self.cfg
    e_max = float(self._errors(st)[1:].max())
    frac = 1.0 - (e_max - cfg.formation_slow_start) / cfg.formation_slow_span
    want = cfg.cruise_speed * float(np.clip(frac, cfg.leader_min_speed_frac, 1.0))
    self.leader_limit = max(want, self.leader_limit - cfg.brake_accel * st.dt)
    lim[0] = min(lim[0], self.leader_limit)


def goal_braking(self: GoalBraking, t: float, st: PlanState, lim: np.ndarray) -> None:
    np.minimum(lim, np.sqrt(2.0 * st.config.brake_accel * st.d_goal_slot), out=lim)


def attraction_force(self: AttractiveField, t: float, st: PlanState) -> None:
    cfg = st.config
    F = cfg.K * st.to_target
    if cfg.attraction_saturation:
        F[:, :2] = saturate(F[:, :2], cfg.attraction_cap)
        F[:, 2] = np.clip(F[:, 2], -cfg.attraction_cap, cfg.attraction_cap)
    st.force[:] = F


def obstacle_force(self: KhatibRepulsion, t: float, st: PlanState) -> None:
    if not self.geometry.near:
        return
    cfg = st.config
    rho = np.maximum(st.dist - cfg.obstacle_margin, RHO_FLOOR)
    a = np.maximum(1.0 / rho - 1.0 / cfg.rho0, 0.0)
    mag = a / rho**2 * cfg.eta
    if not isinstance(self, GeCuiRepulsion):
        st.force += np.einsum("nk,nkc->nc", mag, st.normal)
        return
    rg = st.d_goal_slot
    q = (rg / cfg.goal_weight_length) ** cfg.m
    w, slope = q, cfg.m * q / np.maximum(rg * rg, EPS)  # dw/drho_g along to_goal_slot / rho_g
    if cfg.goal_weight_bounded:
        w, slope = q / (1.0 + q), slope / (1.0 + q) ** 2
    F = np.einsum("nk,nkc->nc", mag * w[:, None], st.normal)
    F += (0.5 * cfg.eta * (a * a).sum(axis=1) * slope)[:, None] * st.to_goal_slot
    st.force += saturate(F, cfg.rep_cap)


def khatib_pair_force(self: KhatibPairRepulsion, t: float, st: PlanState) -> None:
    cfg = st.config
    if st.n < 2 or self.pairs.min_dist2 >= cfg.uav_influence**2:
        return
    L2, D = st.pair_dist2, st.pair_diff
    le = np.maximum(np.sqrt(L2) - cfg.uav_core, RHO_FLOOR)
    mag = (1.0 / le - 1.0 / (cfg.uav_influence - cfg.uav_core)) / le**2 * cfg.eta_uav * (L2 < cfg.uav_influence**2)
    kappa = cfg.kappa if cfg.improved else 0.0
    f = D.copy()
    if kappa != 0.0:
        idx = np.arange(st.n)
        tie = np.where(idx[:, None] < idx[None, :], 1.0, -1.0)[..., None]
        S = np.where(np.abs(D) <= 1e-6, tie, np.sign(D))
        f += kappa * S[..., [2, 0, 1]]  # kappa [sgn dz, sgn dx, sgn dy]
    fn = np.maximum(np.sqrt(np.einsum("ijc,ijc->ij", f, f)), EPS)
    st.force += saturate(np.einsum("ij,ijc->ic", mag / fn, f), cfg.uav_cap)


def limit_obstacles(self: SafetyFilter, st: PlanState, V: np.ndarray, rounds: int = 24, tol: float = 1e-6) -> None:
    """Each UAV's command -> the nearest one in the intersection of its half-spaces n_j . v >= -vmax_j:
    Dykstra's projections (an increment per half-space), `rounds` at most (until no projection moves
    it by `tol`), then one plain pass."""
    cfg = st.config
    a, rt = cfg.brake_accel, cfg.brake_accel * cfg.reaction_time
    vmax = np.sqrt(2.0 * a * np.maximum(st.dist - (cfg.obstacle_safe + cfg.stop_margin), 0.0) + rt**2) - rt
    for i in np.flatnonzero((np.einsum("nc,nkc->nk", V, st.normal) + vmax < 0.0).any(axis=1)):
        normals, v, q = st.normal[i], V[i].copy(), np.zeros_like(st.normal[i])
        for r in range(rounds + 1):
            moved = 0.0  # the largest move of one projection this round
            for j, nj in enumerate(normals):
                y = v + (q[j] if r < rounds else 0.0)
                new = y - min(float(y @ nj) + vmax[i, j], 0.0) * nj  # projection onto half-space j
                moved, q[j], v = max(moved, float(np.abs(new - v).max())), y - new, new
            if r < rounds and moved < tol:
                break
        V[i] = v


def limit_pairs(self: SafetyFilter, st: PlanState, V: np.ndarray) -> None:
    cfg = st.config
    pos, D = st.pos, st.pair_diff
    a, rt = cfg.brake_accel, 2.0 * cfg.brake_accel * cfg.reaction_time
    l = np.maximum(np.sqrt(st.pair_dist2), EPS)
    vmax = np.sqrt(4.0 * a * np.maximum(l - (cfg.l_safe + cfg.pair_margin), 0.0) + rt**2) - rt
    lag = cfg.track_gain * (st.p_ref - pos)
    for _ in range(2):
        w = lag + V
        A = (w @ pos.T - np.einsum("ic,ic->i", w, pos)[:, None]) / l  # UAV i's approach speed toward j
        C = A + A.T - vmax  # the pair's closing speed over its bound
        if float(C.max()) <= 0.0:
            return
        Ap = np.maximum(A, 0.0)
        share = np.maximum(C, 0.0) * Ap / (Ap + Ap.T + EPS) / l
        V += np.einsum("ij,ijc->ic", share, D)


def windowed_candidates(self: WindowedTrapDetector, st: PlanState, v_cmd: np.ndarray) -> np.ndarray:
    cfg, h = self.cfg, self.head
    d_now = st.d_target
    d_old = self.d_hist[:, h].copy()
    self.v_sum += v_cmd - self.v_hist[:, h]
    self.d_hist[:, h] = d_now
    self.v_hist[:, h] = v_cmd
    self.head = (h + 1) % self.window
    full = self.count >= self.window
    self.count += 1
    if st.column_blend > 0.0:  # in single file the followers' windows restart (they hold samples of the V only)
        self.count[1:] = 0
    mean_v = np.linalg.norm(self.v_sum, axis=1) / self.window
    return full & (d_now > cfg.trap_min_dist) & (d_old - d_now < cfg.trap_progress) & (mean_v < cfg.trap_speed)


def single_file_targets(crumb, crumb_s, m, s_leader, rank, trail, heading_u, goal, slot_v, pred, v_ref, b,
                        col, targets, ff) -> None:
    """The column slots col: the leader's recorded path at arc length s_leader - rank * trail (np.interp
    per axis), extended backwards along the heading; targets and feed-forward blended toward the column."""
    cs, cr = crumb_s[:m], crumb[:m]
    s = s_leader - rank * trail
    col[:] = np.stack([np.interp(s, cs, cr[:, c]) for c in range(3)], axis=1) if m >= 2 else cr[0]
    behind = s < cs[0]  # behind the recorded path
    col[behind] = cr[0] + (s[behind] - cs[0])[:, None] * heading_u
    col[0] = goal
    targets[:] = slot_v + b * (col - slot_v)
    v_pred = v_ref[pred]
    v_pred[0] = 0.0  # the leader has no predecessor
    ff += b * (v_pred - ff)


def surface_distance_of(field):
    def surface_distance(X, kind, par, cols, dist, normal) -> float:
        d, n = sdf_numpy.surface_distance(field, X)
        dist[:] = d[:, cols]
        normal[:] = n[:, cols]
        return float(dist.min()) if dist.size else math.inf

    return surface_distance


def narrow_ahead_of(field):
    def narrow_ahead(v0, hu, slot_v, goal_slots, look, clearance, kind, par, grid) -> bool:
        sp = math.hypot(v0[0], v0[1])
        u_v = np.array([v0[0], v0[1], 0.0]) / sp if sp > 1.0 else np.array([hu[0], hu[1], 0.0])
        fol = slot_v[1:]
        to_goal = goal_slots[1:] - fol
        to_goal[:, 2] = 0.0
        gd = np.linalg.norm(to_goal, axis=1)
        u_g = to_goal / np.maximum(gd, EPS)[:, None]
        look_v = np.minimum(look[None, :], np.maximum(to_goal @ u_v, 0.0)[:, None])  # never beyond the goal slot
        look_g = np.minimum(look[None, :], gd[:, None])
        pts = np.concatenate([fol[:, None, :] + look_v[..., None] * u_v,
                              fol[:, None, :] + look_g[..., None] * u_g[:, None, :]], axis=1)
        return bool(field.min_distance(pts.reshape(-1, 3)).min() < clearance)

    return narrow_ahead


def uniform_slew(V, v_des, v_old, dv_lim, da) -> None:
    v_old[:] = V
    da[:] = saturate(v_des - V, dv_lim)
    V += da


def reference_integrate(X, V, v_old, pos, dt, leash, z_min, z_reach, brake_accel, slew_accel, da, pos_sp, vel_sp,
                        acc_sp) -> None:
    if slew_accel:
        acc_sp[:] = da * (1.0 / dt)
    X += 0.5 * dt * (v_old + V)
    if leash >= 0.0:
        X[:] = pos + saturate(X - pos, leash)
    if X[:, 2].min() < z_min + z_reach:  # the ground: a stoppable descent, the floor
        V[:, 2] = np.maximum(V[:, 2], -np.sqrt(2.0 * brake_accel * np.maximum(X[:, 2] - z_min, 0.0)))
        X[:, 2] = np.maximum(X[:, 2], z_min)
    pos_sp[:] = X
    vel_sp[:] = V


ORACLES = {
    LeaderFollower: {"targets": leader_follower_targets, "limit_speed": leader_limit_speed},
    GoalBraking: {"limit_speed": goal_braking},
    AttractiveField: {"force": attraction_force},
    KhatibRepulsion: {"force": obstacle_force},
    GeCuiRepulsion: {"force": obstacle_force},
    KhatibPairRepulsion: {"force": khatib_pair_force},
    SafetyFilter: {"limit_obstacles": limit_obstacles, "limit_pairs": limit_pairs},
}


def numpy_planner(config, formation, obstacles, dt: float) -> SwarmPlanner:
    """A `SwarmPlanner` whose stage kernels are replaced by the NumPy derivations above."""
    p = SwarmPlanner(config, formation, obstacles, dt, compiled=False)
    st = p.st
    st.measure_targets = lambda: measure_targets(st)
    p._command = command
    p._saturate = saturate_inplace
    p.pair_geometry.update = MethodType(pair_update, p.pair_geometry)
    p.obstacle_geometry._moved = MethodType(moved, p.obstacle_geometry)
    p.obstacle_geometry.surface_distance = surface_distance_of(obstacles)
    if p.position_filter is not None:
        p.position_filter.kernel = position_filter_of(config, st.dt)
    for stage in p.stages:
        for name, fn in ORACLES.get(type(stage), {}).items():
            setattr(stage, name, MethodType(fn, stage))
        if isinstance(stage, SingleFile):
            stage.column_targets = single_file_targets
            stage.narrow_ahead = narrow_ahead_of(obstacles)
        if isinstance(stage, VirtualTargets) and isinstance(stage.detector, WindowedTrapDetector):
            stage.detector.candidates = MethodType(windowed_candidates, stage.detector)
    ref: AccelLimitedReference = p.reference
    if not config.brake_first:
        ref.slew = uniform_slew
    ref.integrate = reference_integrate
    p._bind()
    p.reset(st.start_slots)
    p._reset_done = False
    return p
