"""Stage: virtual target points, the improved planner's escape from local minima (docs/apf_math.md).

When the trap detector (`swarm_mj.controllers.planning.trap_detection`) flags UAV i, a virtual target X_v is
placed (`place`) and its attraction acts with gain g. Its law (`vt_law`, a reading of the printed
"F_vir = 1/2 phi D^2"): "potential", F_vir = phi phi_scale (X_v - X), the gradient of the potential
1/2 phi d^2; or "force", the printed expression taken as the force itself, 1/2 phi phi_scale d^2
toward X_v (d = |X_v - X|; the kernel `virtual_target_force` is its one body).

- mode "add" (the paper: F_total = F_rep + F_att + F_vir): F += g F_vir;
- mode "replace" (engineered): F <- (1 - g) F_att + g F_vir (and the feed-forward x (1 - g)), F_vir
  saturated at the attraction cap: the UAV is pulled only toward X_v while engaged.

g = 1 while engaged. Released when the UAV is within `vt_reach` of X_v, or (after
`LOS_MIN_ENGAGED_S`) its straight path to its target keeps `vt_clearance`, or after `vt_timeout_s`;
then g = exp(-(t - t_release) / vt_decay_tau): the exponential decay the paper describes.

Placement rule (the paper gives none): with u the horizontal unit vector to the target and
p = z x u (left), candidates C = X - b u + s d p for sides s = +-1, lateral offsets
d = vt_step .. vt_max_offset and set-backs b in SETBACKS. Feasible: `vt_clearance` at C, the straight
path X -> C never nearer a surface than the UAV is now (or vt_clearance), and C sees the target (path
C -> target keeps vt_clearance, or 0.95 x the target's own clearance where that is less). The VT is the feasible candidate with the least detour d + 2b; a tie
(symmetric obstacle) goes to the side with more free lateral space, then to the left. If nothing is
feasible: the free lateral point farthest out on the freer side. With `vt_placement = "escape"` the
least-detour candidate C is found the same way and the VT goes `vt_distance` out along the way to it,
X + vt_distance (C - X) / |C - X|: the reading in which the virtual target is a far point of the
escape direction, not the nearest gap. On a flat wall C is beside the UAV (b = 0) and the direction is
lateral; in a concave trap (local_minimum's arc) C lies behind a set-back and the pull leads out of
the concavity instead of along the obstacle (a purely lateral pull held the leader against a column).
With nothing feasible the VT goes `vt_distance` out laterally on the freer side.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .budget import lateral_offsets
from .geometry import DistanceQueries
from .rows import EPS
from .state import R_VT_ANY, SLOW_EVERY, PlanState, Slot

SETBACKS = (0.0, 2.0, 4.0, 6.0)  # m, candidate set-backs against the target direction
PATH_SAMPLES = 12  # samples per straight path in the clearance checks
LOS_MIN_ENGAGED_S = 0.5  # s, VT kept at least this long before a line-of-sight release
ACTIVE_GAIN = 1e-3  # vt_active while the (decaying) VT gain exceeds this
PHASE = 2  # the slow tick (of SLOW_EVERY) on which the detector runs


class VirtualTargets:
    any = Slot(R_VT_ANY, bool)  # some virtual target still pulls (engaged or decaying)

    def __init__(self, st: PlanState, detector, queries: DistanceQueries, mode: str) -> None:
        self.rec = st.rec
        if mode not in ("add", "replace"):
            raise ValueError(f"virtual-target mode must be 'add' or 'replace', got {mode!r}")
        cfg = self.cfg = st.config
        self.detector = detector
        self.queries = queries
        self.replace = mode == "replace"
        self.saturate = cfg.attraction_saturation
        self.gain_k = cfg.phi * cfg.phi_scale
        self.cap = cfg.attraction_cap
        n = st.n
        self.pos = st.out.virtual_target  # alias: the output shows the VT positions
        self.engaged = st.vt_engaged
        self.t_on = np.full(n, -np.inf)
        self.t_release = np.full(n, -np.inf)
        self.gain = np.zeros(n)
        self.f_vir = np.zeros((n, 3))
        self.law_force = cfg.vt_law == "force"
        self.escape = cfg.vt_placement == "escape"
        self.events: list[tuple[float, int, str]] = []  # (t, uav index, "on"/"off")
        self.kernel = st.kernel(virtual_target_force)

    def force(self, t: float, st: PlanState) -> None:
        """The virtual targets' pull on st.force (after the attraction, before the repulsions)."""
        if self.any:
            self.any = self.kernel(t, self.engaged, self.t_release, self.cfg.vt_decay_tau, ACTIVE_GAIN, self.gain,
                                   st.out.vt_active, st.p_ref, self.pos, self.gain_k, self.law_force, self.saturate,
                                   self.cap, self.replace, self.f_vir, st.force, st.feed_forward)

    def reset(self, st: PlanState) -> None:
        self.detector.reset(st)
        self.engaged[:] = False
        self.t_on[:] = -np.inf
        self.t_release[:] = -np.inf
        self.gain[:] = 0.0
        self.any = False
        st.out.vt_active[:] = False
        self.events.clear()

    def monitor(self, t: float, st: PlanState) -> None:
        """10 Hz: the detector, placement and release (take effect from the next tick)."""
        if st.tick % SLOW_EVERY != PHASE:
            return
        self.act(t, st, self.detector.candidates(st, st.v_des))

    def act(self, t: float, st: PlanState, candidates: np.ndarray) -> None:
        """Release the virtual targets that are done, place new ones for the trapped UAVs among the
        detector's `candidates` (n,) bool (the fused tick calls this only when one is engaged or trapped)."""
        cfg, X, targets = self.cfg, st.p_ref, st.targets
        if self.engaged.any():
            for i in np.flatnonzero(self.engaged):
                on_for = t - self.t_on[i]
                reached = float(np.linalg.norm(X[i] - self.pos[i])) <= cfg.vt_reach
                clear = on_for >= LOS_MIN_ENGAGED_S and self.path_clear(X[i], targets[i])
                if reached or clear or on_for >= cfg.vt_timeout_s:
                    self.engaged[i] = False
                    self.t_release[i] = t
                    self.detector.restart(i)
                    self.events.append((t, int(i), "off"))
        trapped = candidates & ~self.engaged & (st.leader_only if st.column_blend > 0.0 else True)
        if trapped.any():
            for i in np.flatnonzero(trapped):
                self.pos[i] = self.place(st, X[i], targets[i])
                self.engaged[i] = True
                self.t_on[i] = t
                self.detector.restart(i)
                self.events.append((t, int(i), "on"))
            self.any = True

    # -- slow helpers ----------------------------------------------------------------------------
    def path_clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Straight path a -> b never nearer a surface than min(vt_clearance, clearance at a)."""
        if self.queries.field.count == 0:
            return True
        s = np.linspace(0.0, 1.0, PATH_SAMPLES)[:, None]
        d = self.queries.min_dist(a[None, :] + s * (b - a)[None, :])
        return bool(d[1:].min() >= min(self.cfg.vt_clearance, d[0]))

    def place(self, st: PlanState, x: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The placement rule (module docstring); x, target (3,) -> X_v (3,)."""
        cfg, field = self.cfg, self.queries.field
        u = target - x
        u[2] = 0.0
        nu = float(np.linalg.norm(u))
        u = u / nu if nu > 1e-9 else st.heading_u.copy()
        p = np.array([-u[1], u[0], 0.0])  # left of the target direction
        if field.count == 0:
            return x + cfg.vt_max_offset * p
        d = np.arange(1, lateral_offsets(cfg.vt_max_offset, cfg.vt_step) + 1) * cfg.vt_step  # (nd,)
        sides = np.array([1.0, -1.0])
        b = np.array(SETBACKS)
        cand = (
            x[None, None, None, :]
            - b[:, None, None, None] * u
            + sides[None, :, None, None] * d[None, None, :, None] * p
        )  # (nb, 2, nd, 3)
        flat = cand.reshape(-1, 3)
        s = np.linspace(0.0, 1.0, PATH_SAMPLES)[None, :, None]
        to_c = x[None, None, :] + s * (flat - x)[:, None, :]  # (N, S, 3)
        to_t = flat[:, None, :] + s * (target - flat)[:, None, :]
        min_distance = self.queries.min_dist if self.queries.compiled else field.min_distance
        md = min_distance(np.concatenate([to_c, to_t], axis=1).reshape(-1, 3))
        md = md.reshape(flat.shape[0], 2 * PATH_SAMPLES)
        d_here, d_goal = min_distance(np.stack([x, target])).tolist()
        path_ok = md[:, 1:PATH_SAMPLES].min(axis=1) >= min(cfg.vt_clearance, d_here) * 0.95
        cand_ok = md[:, PATH_SAMPLES - 1] >= cfg.vt_clearance
        # C sees the target: vt_clearance all the way, or near a target that lies nearer a surface (a
        # goal slot 0.9 m behind a column) the target's own clearance: none would see it otherwise
        los_ok = md[:, PATH_SAMPLES:].min(axis=1) >= min(cfg.vt_clearance, 0.95 * d_goal)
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
            if self.escape:  # the VT vt_distance out along the way to the least-detour free point
                e = cand[ib, k, idd] - x
                return x + cfg.vt_distance * e / max(float(np.linalg.norm(e)), 1e-9)
            return cand[ib, k, idd].copy()
        k = 0 if free[0] >= free[1] else 1
        return x + sides[k] * (cfg.vt_distance if self.escape else max(free[k], cfg.vt_step)) * p


@njit(cache=True)
def virtual_target_force(t, engaged, t_release, decay_tau, active_gain, gain, vt_active, p_ref, vt_pos,
                         gain_k, law_force, saturate, cap, replace, f_vir, F, ff):
    """The virtual targets' pull on F (module docstring); returns False (and clears the gains) once no
    virtual target pulls any more.

    gain g = 1 while engaged, exp(-(t - t_release) / decay_tau) after the release; law_force: the
    printed F_vir = 1/2 phi d^2 toward X_v (d = |X_v - X|), else the potential's gradient phi (X_v - X);
    gain_k = phi phi_scale; saturate: |F_vir| <= cap; replace: F <- (1 - g) F + g F_vir, ff x (1 - g),
    else F += g F_vir."""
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


def _free_length(ok: np.ndarray, d: np.ndarray) -> float:
    """Largest offset d[j] such that ok[:j+1] all hold (0 if ok[0] fails); ok, d (nd,)."""
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return float(d[-1])
    return float(d[bad[0] - 1]) if bad[0] > 0 else 0.0
