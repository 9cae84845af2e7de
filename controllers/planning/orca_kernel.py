"""ORCA's per-tick kernel: optimal reciprocal collision avoidance in the plane (numba).

van den Berg, Guy, Lin and Manocha, "Reciprocal n-body collision avoidance", Robotics Research
(ISRR 2009), Springer Tracts in Advanced Robotics 70, 2011, pp. 3-19. For every UAV i:

1. one ORCA half-plane per neighbour j within ``neighbour_dist``: u is the smallest change of the
   relative velocity v_i - v_j that takes it out of the truncated velocity obstacle VO^tau_ij
   (the disc of radius r_i + r_j around p_j - p_i scaled by 1/tau, and the cone of its tangents);
   ORCA_ij = {v : (v - (v_i + u/2)) . n >= 0}, n the outward normal of the VO at v_i - v_j + u.
   Already overlapping agents take the disc scaled by 1/dt (the paper's "one time step") instead.
2. one half-plane per obstacle within reach, from its exact surface distance d and outward normal n
   (swarm_mj.controllers.planning.compiled_sdf): the agent alone is responsible (no 1/2) and may not reach
   the obstacle's supporting plane within ``tau_obstacle``: n . v >= -(d - r_obstacle) / tau_obstacle.
   The supporting plane contains the convex obstacle, so this half-plane lies inside the exact
   velocity obstacle's complement: conservative for cylinders, exact for a flat wall face.
3. the new velocity: the point of the intersection of the half-planes and the disc |v| <= v_max
   closest to the preferred velocity, by the paper's randomisable incremental 2D linear program
   (section 5.2: linearProgram1 on one line, linearProgram2 adding the lines one by one); when the
   constraints are infeasible (dense crowds), linearProgram3 gives the velocity that minimises the
   largest violation of the agents' half-planes while keeping the obstacles' hard (section 5.3).

The half-plane representation is the paper's: a point and a unit direction; the permitted side is
to the left of the direction, det(direction, point - v) <= 0. The planar geometry is the UAVs'
horizontal plane; heights are handled by the planner (controllers/planning/orca.py).
NumPy and numba only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .compiled_sdf import sdf_one

RVO_EPS = 1e-5  # the paper's epsilon for parallel lines


@njit(cache=True, inline="always")
def _det(ax, ay, bx, by):
    return ax * by - ay * bx


@njit(cache=True)
def linear_program1(lp, ld, line_no, radius, opt_x, opt_y, direction_opt, res):
    """Optimise on line `line_no` subject to lines 0..line_no-1 and |v| <= radius; res (2,) in place.
    False when infeasible (the previous res is then to be kept by the caller)."""
    px, py, dx, dy = lp[line_no, 0], lp[line_no, 1], ld[line_no, 0], ld[line_no, 1]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < 0.0:  # the speed disc invalidates this line entirely
        return False
    s = math.sqrt(disc)
    t_left = -dot - s
    t_right = -dot + s
    for i in range(line_no):
        den = _det(dx, dy, ld[i, 0], ld[i, 1])
        num = _det(ld[i, 0], ld[i, 1], px - lp[i, 0], py - lp[i, 1])
        if abs(den) <= RVO_EPS:  # parallel lines
            if num < 0.0:
                return False
            continue
        t = num / den
        if den >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False
    if direction_opt:
        t = t_right if opt_x * dx + opt_y * dy > 0.0 else t_left
    else:
        t = dx * (opt_x - px) + dy * (opt_y - py)
        t = t_left if t < t_left else (t_right if t > t_right else t)
    res[0] = px + t * dx
    res[1] = py + t * dy
    return True


@njit(cache=True)
def linear_program2(lp, ld, m, radius, opt_x, opt_y, direction_opt, res):
    """The closest point to opt (or the furthest along the unit direction opt) in the intersection of
    lines 0..m-1 and the disc; returns m on success, else the index of the first line that failed."""
    if direction_opt:
        res[0], res[1] = opt_x * radius, opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        r = math.hypot(opt_x, opt_y)
        res[0], res[1] = opt_x / r * radius, opt_y / r * radius
    else:
        res[0], res[1] = opt_x, opt_y
    for i in range(m):
        if _det(ld[i, 0], ld[i, 1], lp[i, 0] - res[0], lp[i, 1] - res[1]) > 0.0:
            keep_x, keep_y = res[0], res[1]
            if not linear_program1(lp, ld, i, radius, opt_x, opt_y, direction_opt, res):
                res[0], res[1] = keep_x, keep_y
                return i
    return m


@njit(cache=True)
def linear_program3(lp, ld, m, n_obst, begin, radius, res, pp, pd):
    """Minimise the largest violation of lines n_obst..m-1 (the agents') keeping 0..n_obst-1 (the
    obstacles') hard; res (2,) holds the LP2 result on entry. pp, pd: scratch (m, 2)."""
    distance = 0.0
    tmp = np.empty(2)
    for i in range(begin, m):
        if _det(ld[i, 0], ld[i, 1], lp[i, 0] - res[0], lp[i, 1] - res[1]) > distance:
            k = 0
            for j in range(n_obst):
                pp[k, 0], pp[k, 1], pd[k, 0], pd[k, 1] = lp[j, 0], lp[j, 1], ld[j, 0], ld[j, 1]
                k += 1
            for j in range(n_obst, i):
                den = _det(ld[i, 0], ld[i, 1], ld[j, 0], ld[j, 1])
                if abs(den) <= RVO_EPS:
                    if ld[i, 0] * ld[j, 0] + ld[i, 1] * ld[j, 1] > 0.0:
                        continue  # same direction
                    pp[k, 0] = 0.5 * (lp[i, 0] + lp[j, 0])
                    pp[k, 1] = 0.5 * (lp[i, 1] + lp[j, 1])
                else:
                    t = _det(ld[j, 0], ld[j, 1], lp[i, 0] - lp[j, 0], lp[i, 1] - lp[j, 1]) / den
                    pp[k, 0] = lp[i, 0] + t * ld[i, 0]
                    pp[k, 1] = lp[i, 1] + t * ld[i, 1]
                ex, ey = ld[j, 0] - ld[i, 0], ld[j, 1] - ld[i, 1]
                en = math.hypot(ex, ey)
                pd[k, 0], pd[k, 1] = ex / en, ey / en
                k += 1
            tmp[0], tmp[1] = res[0], res[1]
            if linear_program2(pp, pd, k, radius, -ld[i, 1], ld[i, 0], True, res) < k:
                res[0], res[1] = tmp[0], tmp[1]  # cannot happen in exact arithmetic (the paper's note)
            distance = _det(ld[i, 0], ld[i, 1], lp[i, 0] - res[0], lp[i, 1] - res[1])


@njit(cache=True, inline="always")
def agent_line(rpx, rpy, vx, vy, ovx, ovy, combined, inv_tau, inv_dt, out):
    """The ORCA half-plane of an agent at relative position rp = p_j - p_i, own velocity v, the other's
    velocity ov, combined radius r_i + r_j: out = (point x, y, direction x, y)."""
    rvx, rvy = vx - ovx, vy - ovy
    dist2 = rpx * rpx + rpy * rpy
    r2 = combined * combined
    if dist2 > r2:
        wx, wy = rvx - inv_tau * rpx, rvy - inv_tau * rpy
        w2 = wx * wx + wy * wy
        dot1 = wx * rpx + wy * rpy
        if dot1 < 0.0 and dot1 * dot1 > r2 * w2:  # project on the cut-off circle
            wl = math.sqrt(w2)
            ux, uy = wx / wl, wy / wl
            dx, dy = uy, -ux
            sc = combined * inv_tau - wl
            ux, uy = sc * ux, sc * uy
        else:  # project on a leg
            leg = math.sqrt(dist2 - r2)
            if _det(rpx, rpy, wx, wy) > 0.0:  # left leg
                dx = (rpx * leg - rpy * combined) / dist2
                dy = (rpx * combined + rpy * leg) / dist2
            else:  # right leg
                dx = -(rpx * leg + rpy * combined) / dist2
                dy = -(-rpx * combined + rpy * leg) / dist2
            dot2 = rvx * dx + rvy * dy
            ux, uy = dot2 * dx - rvx, dot2 * dy - rvy
    else:  # already closer than the combined radius: leave the disc within one time step
        wx, wy = rvx - inv_dt * rpx, rvy - inv_dt * rpy
        wl = math.hypot(wx, wy)
        if wl < 1e-12:
            wx, wy, wl = -rpx, -rpy, math.hypot(rpx, rpy) + 1e-12
        ux, uy = wx / wl, wy / wl
        dx, dy = uy, -ux
        sc = combined * inv_dt - wl
        ux, uy = sc * ux, sc * uy
    out[0] = vx + 0.5 * ux
    out[1] = vy + 0.5 * uy
    out[2] = dx
    out[3] = dy


@njit(cache=True)
def orca_velocities(pos, vel, nb_pos, nb_vel, nb_ok, v_pref, kind, par, prm, out, n_active):
    """New horizontal velocities out (n, 2) for every UAV.

    pos (n, 3), vel (n, 3): each UAV's own state; nb_pos, nb_vel (n, n, 3): what UAV i knows of UAV j
    (its last message), nb_ok (n, n): i has a message of j; v_pref (n, 2); kind, par: the packed
    obstacle field (compiled_sdf.pack); prm = [agent radius, obstacle radius, tau, tau_obstacle,
    dt, v_max, neighbour_dist, obstacle reach]. n_active (n,) int64 out: lines that bound each UAV.
    """
    n = pos.shape[0]
    ra, ro, tau, tau_o, dt, vmax, nbd, reach = prm[0], prm[1], prm[2], prm[3], prm[4], prm[5], prm[6], prm[7]
    k = kind.shape[0]
    m_max = n + k
    lp = np.empty((m_max, 2))
    ld = np.empty((m_max, 2))
    pp = np.empty((m_max, 2))
    pd = np.empty((m_max, 2))
    line = np.empty(4)
    res = np.empty(2)
    for i in range(n):
        m = 0
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        for c in range(k):  # obstacle half-planes first: linearProgram3 keeps them hard
            d, nx, ny, nz = sdf_one(px, py, pz, kind[c], par[c])
            if d > reach:
                continue
            h = math.hypot(nx, ny)
            if h < 0.5:  # the surface is above or below: the planar agent flies over or under it
                continue
            nx, ny = nx / h, ny / h
            need = (d - ro) / tau_o  # allowed approach speed toward the supporting plane
            if need < -0.5 * vmax:
                need = -0.5 * vmax  # deep inside the margin: leave at half the speed limit at most
            lp[m, 0], lp[m, 1] = -need * nx, -need * ny
            ld[m, 0], ld[m, 1] = ny, -nx
            m += 1
        n_obst = m
        for j in range(n):
            if j == i or not nb_ok[i, j]:
                continue
            rpx, rpy = nb_pos[i, j, 0] - px, nb_pos[i, j, 1] - py
            if rpx * rpx + rpy * rpy > nbd * nbd:
                continue
            agent_line(rpx, rpy, vel[i, 0], vel[i, 1], nb_vel[i, j, 0], nb_vel[i, j, 1], 2.0 * ra,
                       1.0 / tau, 1.0 / dt, line)
            lp[m, 0], lp[m, 1], ld[m, 0], ld[m, 1] = line[0], line[1], line[2], line[3]
            m += 1
        n_active[i] = m
        fail = linear_program2(lp, ld, m, vmax, v_pref[i, 0], v_pref[i, 1], False, res)
        if fail < m:
            if fail < n_obst:  # the obstacles' own half-planes conflict: all become soft
                linear_program3(lp, ld, m, 0, 0, vmax, res, pp, pd)
            else:
                linear_program3(lp, ld, m, n_obst, fail, vmax, res, pp, pd)
        out[i, 0], out[i, 1] = res[0], res[1]
