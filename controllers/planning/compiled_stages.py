"""Compiled (numba) kernels of the planner's per-tick stages: the fast path of the NumPy stage code.

Each kernel computes what one stage's NumPy method computes (the method stays, as the reference and
the path of ``SwarmPlanner(compiled=False)``), in place on the same `PlanState` arrays, in one call
with no Python per UAV, pair or obstacle. tests/test_planner_compiled.py flies recorded inputs
through both paths and holds every output to 1e-9. Loop order follows the NumPy reductions where it
matters (sums over obstacles and pairs in index order).

NumPy and numba only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controllers.planning.apf import RHO_FLOOR
from controllers.planning.compiled_grid import point_min_distance

EPS = 1e-9  # = controllers.planning.state.EPS
SAT_EPS = 1e-12  # = apf._EPS (saturate_inplace)


@njit(cache=True, inline="always")
def _saturate_row(v, i, limit):
    """Scale row i of v (n, 3) to norm <= limit (as apf.saturate_inplace)."""
    nrm = math.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
    if nrm > limit:
        s = min(limit / max(nrm, SAT_EPS), 1.0)
        v[i, 0] *= s
        v[i, 1] *= s
        v[i, 2] *= s


@njit(cache=True, inline="always")
def _cap3(x, y, z, cap):
    """(x, y, z) scaled to norm <= cap, as apf.saturate_inplace scales one row."""
    nrm = math.sqrt(x * x + y * y + z * z)
    if nrm > cap:
        s = min(cap / max(nrm, SAT_EPS), 1.0)
        return x * s, y * s, z * s
    return x, y, z


@njit(cache=True)
def saturate_rows(v, limit):
    """apf.saturate_inplace with a per-row limit (n,)."""
    for i in range(v.shape[0]):
        _saturate_row(v, i, limit[i])


@njit(cache=True)
def position_filter(pf, vel_prev, e, pos, vel, dt, beta, floor, alpha, state):
    """PositionFilter.apply after priming; state = [noise_var, engaged (0/1)]."""
    n = pos.shape[0]
    var = 0.0
    for i in range(n):
        for c in range(3):
            pf[i, c] += (vel_prev[i, c] + vel[i, c]) * (0.5 * dt)
            e[i, c] = pos[i, c] - pf[i, c]
            vel_prev[i, c] = vel[i, c]
            var += e[i, c] * e[i, c]
    var /= 3 * n
    state[0] += beta * (var - state[0])
    if state[1] > 0.0:
        engaged = state[0] > (2.0 / 3.0 * floor) ** 2
    else:
        engaged = state[0] > floor * floor
    state[1] = 1.0 if engaged else 0.0
    if engaged and alpha < 1.0:
        for i in range(n):
            for c in range(3):
                pf[i, c] += alpha * e[i, c]
    else:
        pf[:] = pos


@njit(cache=True)
def leader_follower_targets(parent_idx, pos, slot_offset, acc_sp, v_ref, dt, slot_v, ff, targets):
    """LeaderFollower.targets: V slots, the parent's predicted reference velocity, targets = V slots."""
    for c in range(3):
        slot_v[0, c] = slot_offset[0, c]
        ff[0, c] = 0.0
        targets[0, c] = slot_offset[0, c]
    for i in range(1, pos.shape[0]):
        p = parent_idx[i]
        for c in range(3):
            slot_v[i, c] = pos[p, c] + slot_offset[i, c]
            ff[i, c] = v_ref[p, c] + acc_sp[p, c] * dt
            targets[i, c] = slot_v[i, c]


@njit(cache=True)
def measure_targets(pos, slot_v, targets, goal_slots, p_ref, slot_error, to_target, to_goal_slot, norms):
    """PlanState.measure_targets: the three difference rows and their norms (norms (3, n))."""
    for i in range(pos.shape[0]):
        a = b = g = 0.0
        for c in range(3):
            slot_error[i, c] = pos[i, c] - slot_v[i, c]
            to_target[i, c] = targets[i, c] - p_ref[i, c]
            to_goal_slot[i, c] = goal_slots[i, c] - p_ref[i, c]
            a += slot_error[i, c] * slot_error[i, c]
            b += to_target[i, c] * to_target[i, c]
            g += to_goal_slot[i, c] * to_goal_slot[i, c]
        norms[0, i] = math.sqrt(a) if i > 0 else 0.0
        norms[1, i] = math.sqrt(b)
        norms[2, i] = math.sqrt(g)


@njit(cache=True)
def single_file_targets(crumb, crumb_s, m, s_leader, rank, trail, heading_u, goal, slot_v, pred, v_ref, b,
                        col, targets, ff):
    """SingleFile.targets: the column slots on the leader's recorded path, blended in by b."""
    s_lo = crumb_s[0]
    for i in range(1, slot_v.shape[0]):
        s = s_leader - rank[i] * trail
        j = min(max(np.searchsorted(crumb_s[:m], s), 1), max(m - 1, 1))
        if m >= 2:
            s0 = crumb_s[j - 1]
            f = min(max((s - s0) / max(crumb_s[j] - s0, EPS), 0.0), 1.0)
            for c in range(3):
                col[i, c] = (crumb[j, c] - crumb[j - 1, c]) * f + crumb[j - 1, c]
        else:
            for c in range(3):
                col[i, c] = crumb[0, c]
        if s < s_lo:
            for c in range(3):
                col[i, c] = crumb[0, c] + (s - s_lo) * heading_u[c]
    for c in range(3):
        col[0, c] = goal[c]
    for i in range(slot_v.shape[0]):
        for c in range(3):
            targets[i, c] = (col[i, c] - slot_v[i, c]) * b + slot_v[i, c]
            v_pred = v_ref[pred[i], c] if i > 0 else 0.0
            ff[i, c] += (v_pred - ff[i, c]) * b


@njit(cache=True)
def virtual_target_force(t, engaged, t_release, decay_tau, active_gain, gain, vt_active, p_ref, vt_pos,
                         gain_k, law_force, saturate, cap, replace, f_vir, F, ff):
    """VirtualTargets.force; returns False (and clears the gains) once no virtual target pulls any more.

    law_force: the printed F_vir = 1/2 phi d^2 toward X_v (d = |X_v - X|); else the potential's gradient
    phi (X_v - X). gain_k = phi phi_scale."""
    n = F.shape[0]
    any_active = False
    for i in range(n):
        if engaged[i]:
            g = 1.0
        elif math.isfinite(t_release[i]):
            g = math.exp(-(t - t_release[i]) / decay_tau)
        else:
            g = 0.0
        gain[i] = g
        vt_active[i] = g > active_gain
        any_active = any_active or vt_active[i]
    if not any_active:
        gain[:] = 0.0
        t_release[:] = -math.inf
        return False
    for i in range(n):
        dx, dy, dz = vt_pos[i, 0] - p_ref[i, 0], vt_pos[i, 1] - p_ref[i, 1], vt_pos[i, 2] - p_ref[i, 2]
        k = gain_k * 0.5 * math.sqrt(dx * dx + dy * dy + dz * dz) if law_force else gain_k
        fx, fy, fz = dx * k, dy * k, dz * k
        if saturate:
            s = min(cap / max(math.sqrt(fx * fx + fy * fy + fz * fz), EPS), 1.0)
            fx, fy, fz = fx * s, fy * s, fz * s
        g = gain[i]
        f_vir[i, 0], f_vir[i, 1], f_vir[i, 2] = fx * g, fy * g, fz * g
        if replace:
            for c in range(3):
                F[i, c] = F[i, c] * (1.0 - g) + f_vir[i, c]
                ff[i, c] *= 1.0 - g
        else:
            for c in range(3):
                F[i, c] += f_vir[i, c]
    return True


@njit(cache=True)
def leader_speed(d_target, slow_start, slow_span, min_frac, cruise, brake_dv, leader_limit, lim):
    """LeaderFollower.limit_speed: the leader's rate-limited formation speed; returns it."""
    e_max = -math.inf
    for i in range(1, d_target.shape[0]):
        e_max = max(e_max, d_target[i])
    frac = 1.0 - (e_max - slow_start) / slow_span
    want = cruise * min(1.0, max(min_frac, frac))
    leader_limit = max(want, leader_limit - brake_dv)
    if leader_limit < lim[0]:
        lim[0] = leader_limit
    return leader_limit


@njit(cache=True)
def narrow_ahead(v0, heading_u, slot_v, goal_slots, look, clearance, kind, par, grid):
    """SingleFile.update_break's test: is any follower's V slot, or the way ahead of it, narrow?"""
    sp = math.hypot(v0[0], v0[1])
    if sp > 1.0:
        ux, uy = v0[0] / sp, v0[1] / sp
    else:
        ux, uy = heading_u[0], heading_u[1]
    for i in range(1, slot_v.shape[0]):
        fx, fy, fz = slot_v[i, 0], slot_v[i, 1], slot_v[i, 2]
        tx, ty = goal_slots[i, 0] - fx, goal_slots[i, 1] - fy
        gd = math.sqrt(tx * tx + ty * ty)
        gx, gy = tx / max(gd, EPS), ty / max(gd, EPS)
        ahead = max(tx * ux + ty * uy, 0.0)
        for s in range(look.shape[0]):
            lv = min(look[s], ahead)
            lg = min(look[s], gd)
            for px, py in ((fx + lv * ux, fy + lv * uy), (fx + lg * gx, fy + lg * gy)):
                if point_min_distance(px, py, fz, kind, par, grid) < clearance:
                    return True
    return False


@njit(cache=True)
def windowed_trap(d_now, v_cmd, d_hist, v_hist, v_sum, head, count, min_dist, progress, speed, out):
    """WindowedTrapDetector.candidates: push the sample into the ring; out = the trapped mask."""
    n, window = d_hist.shape
    for i in range(n):
        d_old = d_hist[i, head]
        for c in range(3):
            v_sum[i, c] -= v_hist[i, head, c]
        d_hist[i, head] = d_now[i]
        for c in range(3):
            v_hist[i, head, c] = v_cmd[i, c]
            v_sum[i, c] += v_cmd[i, c]
        full = count[i] >= window
        count[i] += 1
        mean_v = math.sqrt(v_sum[i, 0] ** 2 + v_sum[i, 1] ** 2 + v_sum[i, 2] ** 2) / window
        out[i] = full and d_now[i] > min_dist and d_old - d_now[i] < progress and mean_v < speed


@njit(cache=True)
def goal_braking(d_goal_slot, two_a, lim):
    """GoalBraking.limit_speed: lim <= sqrt(2 brake_accel d_goal_slot)."""
    for i in range(lim.shape[0]):
        lim[i] = min(lim[i], math.sqrt(d_goal_slot[i] * two_a))


@njit(cache=True)
def command(force, speed_per_force, ff, cruise, v_des, lim):
    """SwarmPlanner.step: v_des = speed_per_force F + feed-forward; lim = cruise speed."""
    for i in range(force.shape[0]):
        lim[i] = cruise
        for c in range(3):
            v_des[i, c] = force[i, c] * speed_per_force + ff[i, c]


@njit(cache=True)
def attraction(to_target, K, saturate, cap, F):
    """AttractiveField.force: F = K to_target; xy saturated at cap, z clipped at +-cap."""
    for i in range(F.shape[0]):
        fx, fy, fz = to_target[i, 0] * K, to_target[i, 1] * K, to_target[i, 2] * K
        if saturate:
            s = min(cap / max(math.sqrt(fx * fx + fy * fy), EPS), 1.0)
            fx *= s
            fy *= s
            fz = min(max(fz, -cap), cap)
        F[i, 0], F[i, 1], F[i, 2] = fx, fy, fz


@njit(cache=True)
def pair_geometry(pos, D, L2):
    """PairGeometry.update: D = x_i - x_j, L2 = |D|^2 (diagonal + 1e9); returns min L2."""
    n = pos.shape[0]
    best = math.inf
    for i in range(n):
        for j in range(n):
            s = 0.0
            for c in range(3):
                d = pos[i, c] - pos[j, c]
                D[i, j, c] = d
                s += d * d
            if i == j:
                s += 1e9
            L2[i, j] = s
            if s < best:
                best = s
    return best


@njit(cache=True)
def moved_sq(X, x_filtered):
    """Largest squared distance any row of X moved from x_filtered (ObstacleGeometry._moved)."""
    best = 0.0
    for i in range(X.shape[0]):
        s = 0.0
        for c in range(3):
            d = X[i, c] - x_filtered[i, c]
            s += d * d
        best = max(best, s)
    return best


@njit(cache=True)
def obstacle_repulsion(dist, normal, margin, inv_rho0, eta, improved, d_goal_slot, to_goal_slot,
                       inv_L, m, bounded, cap, F):
    """KhatibRepulsion.force (improved=False) or GeCuiRepulsion.force, added to F."""
    n, k = dist.shape
    for i in range(n):
        fx = fy = fz = 0.0
        s2 = 0.0
        for j in range(k):
            rho = max(dist[i, j] - margin, RHO_FLOOR)
            a = max(1.0 / rho - inv_rho0, 0.0)
            mag = a / (rho * rho) * eta
            fx += mag * normal[i, j, 0]
            fy += mag * normal[i, j, 1]
            fz += mag * normal[i, j, 2]
            s2 += a * a
        if improved:
            rg = d_goal_slot[i]
            w = (rg * inv_L) ** m
            slope = m * w
            if bounded:
                qp1 = w + 1.0
                w /= qp1
                slope /= qp1 * qp1
            slope /= max(rg * rg, EPS)
            fx *= w
            fy *= w
            fz *= w
            s = s2 * (0.5 * eta) * slope
            fx += s * to_goal_slot[i, 0]
            fy += s * to_goal_slot[i, 1]
            fz += s * to_goal_slot[i, 2]
            fx, fy, fz = _cap3(fx, fy, fz, cap)
        F[i, 0] += fx
        F[i, 1] += fy
        F[i, 2] += fz


@njit(cache=True, inline="always")
def _sgn_twist(d, tie):
    if abs(d) <= 1e-6:
        return tie
    return 1.0 if d > 0.0 else -1.0


@njit(cache=True)
def khatib_pair_repulsion(D, L2, influence2, core, inv_l0e, eta, kappa, cap, F):
    """KhatibPairRepulsion.force: the capped Khatib law along the twisted direction, added to F."""
    n = L2.shape[0]
    for i in range(n):
        ox = oy = oz = 0.0
        for j in range(n):
            if i == j or not L2[i, j] < influence2:
                continue
            le = max(math.sqrt(L2[i, j]) - core, RHO_FLOOR)
            mag = (1.0 / le - inv_l0e) / (le * le) * eta
            dx, dy, dz = D[i, j, 0], D[i, j, 1], D[i, j, 2]
            if kappa != 0.0:
                tie = 1.0 if i < j else -1.0
                fx = dx + kappa * _sgn_twist(dz, tie)
                fy = dy + kappa * _sgn_twist(dx, tie)
                fz = dz + kappa * _sgn_twist(dy, tie)
            else:
                fx, fy, fz = dx, dy, dz
            fn = max(math.sqrt(fx * fx + fy * fy + fz * fz), EPS)
            mag /= fn
            ox += mag * fx
            oy += mag * fy
            oz += mag * fz
        ox, oy, oz = _cap3(ox, oy, oz, cap)
        F[i, 0] += ox
        F[i, 1] += oy
        F[i, 2] += oz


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
    """SafetyFilter.limit_pairs: every pair's closing speed <= the stoppable one (two passes)."""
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
                C[i, j] = A[i, j] + A[j, i] - vmax[i, j]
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


@njit(cache=True)
def reference_slew(V, v_des, v_old, dv_lim, da):
    """AccelLimitedReference (slew): v_old = V; da = v_des - V saturated at dv_lim; V += da."""
    for i in range(V.shape[0]):
        for c in range(3):
            v_old[i, c] = V[i, c]
            da[i, c] = v_des[i, c] - V[i, c]
        _saturate_row(da, i, dv_lim[i])
        for c in range(3):
            V[i, c] += da[i, c]


@njit(cache=True)
def reference_integrate(X, V, v_old, pos, dt, leash, z_min, z_reach, brake_accel, da, pos_sp, vel_sp,
                        acc_sp):
    """AccelLimitedReference after the limits: trapezoid, leash (< 0: none), ground, the setpoints."""
    n = X.shape[0]
    inv_dt = 1.0 / dt
    for i in range(n):
        for c in range(3):
            acc_sp[i, c] = da[i, c] * inv_dt
    zlow = math.inf
    for i in range(n):
        for c in range(3):
            X[i, c] += (v_old[i, c] + V[i, c]) * (0.5 * dt)
        if leash >= 0.0:
            dx, dy, dz = _cap3(X[i, 0] - pos[i, 0], X[i, 1] - pos[i, 1], X[i, 2] - pos[i, 2], leash)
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
