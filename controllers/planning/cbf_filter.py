"""`CbfSafety` (``--safety cbf``): a control-barrier-function safety filter around ANY `Planner`.

The wrapped planner (built-in, ORCA or a user's object) plans as it likes; every tick its command
is read as the velocity the flight controller will fly, v_nom = vel_sp + clip(k_p (pos_sp - pos))
(the cascade's position loop: its P gains per axis and its 4 m/s correction limit), and minimally changed so that the barriers of
controllers/planning/cbf_kernel.py stay non-negative: distance to every obstacle surface and to
every neighbour, less the airframe's radius and each UAV's measured tracking error as margins.
The ground is a barrier too. Where the QP changes nothing, the planner's setpoints pass through
untouched. Where it changes a UAV's velocity by D = v_safe - v_nom, only the component along
u = D / |D| is replaced: the position correction and the velocity feed-forward lose their parts
along u, and the feed-forward gets v_safe . u along u, so the commanded velocity is v_safe exactly
while every direction the filter left alone keeps the planner's setpoint (its position anchor
included). The acceleration feed-forward of a changed UAV is dropped: it belongs to the planner's
velocity profile, not to v_safe, and passed on it drove UAVs into the surface the filter steered
them from (random_forest, moderate, paper variant, seed 4: 6-12 m/s^2 into a column, one tick of
117 m/s^2, while v_safe pointed 0.3-1 m/s away; docs/baselines.md).

The measured tracking error of UAV i is its velocity error against the velocity the controller was
last asked to fly, |v_i - v_cmd_i|, times the velocity loop's response time ``response_s`` (the
distance it runs on before the loop has corrected it), held as a decaying peak (time constant
``error_hold_s``) and capped at ``margin_cap``: the barrier grows by what the vehicle has recently
failed to follow. The barriers are evaluated at each UAV's present position and at its position
predicted ``lookahead_s`` ahead along its measured velocity, p + v lookahead_s, the smaller value
with the present gradient (cbf_kernel.py): the vehicle is not the single integrator the barrier
condition assumes (its velocity lags the command), and a barrier kept non-negative at the
predicted point keeps the real one positive while the velocity turns (a delay-compensated CBF). This is not the engineered planner's internal SafetyFilter stage (safety_filter.py, which
limits its own reference): this wrapper knows nothing of the planner it wraps.

Diagnostics for metrics.json (`extra_metrics`): the time spent on the barrier (any UAV's command
changed), the share of UAV-ticks changed, and the least barrier value met. NumPy and numba only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..flight.position import PositionGains
from .cbf_kernel import cbf_filter
from .compiled_sdf import pack
from .obstacles import ObstacleField
from ..protocols import Setpoints

SAFETY_FILTERS = ("none", "cbf")  # --safety


@dataclass(frozen=True)
class CbfParams:
    alpha: float = 1.0  # 1/s: the class-K gain, h' >= -alpha h
    obstacle_margin: float = 0.15  # m beyond the airframe radius, to an obstacle surface
    pair_margin: float = 0.1  # m beyond two airframe radii, between UAV centres
    reach: float = 8.0  # m: barriers farther than this are not constraints this tick
    position_gain: tuple[float, float, float] = PositionGains().kp  # 1/s: the cascade's position P gains
    correction_max: float = PositionGains().v_corr_max  # m/s per axis: the cascade's position-correction limit
    error_hold_s: float = 1.0  # s: decay time of the held tracking-error peak
    response_s: float = 0.28  # s: the cascade's velocity loop time constant, 1 / (velocity P 3.6 /s)
    margin_cap: float = 0.25  # m: the tracking-error margin's bound
    lookahead_s: float = 0.5  # s: the barriers are evaluated where each UAV will be, p + v lookahead_s


class CbfSafety:
    """Wrap `inner` (any planner) with the CBF filter; itself a `Planner` of the protocol."""

    def __init__(self, inner, field: ObstacleField, n: int, dt: float, airframe_radius: float,
                 params: CbfParams = CbfParams(), compiled: bool = True) -> None:
        self.inner = inner
        self.name = f"{getattr(inner, 'name', type(inner).__name__)}+cbf"
        self.n, self.dt, self.params = n, float(dt), params
        self.kind, self.par = pack(field)
        self.prm = np.array([params.alpha, airframe_radius + params.obstacle_margin,
                             2.0 * airframe_radius + params.pair_margin, params.reach])
        self._kernel = cbf_filter if compiled else cbf_filter.py_func
        self.comms = None  # a comms board: what each UAV knows of the others (else the true states)
        self.inner_view = None  # (pos, vel) the wrapped planner is given instead of the own states, if set
        self.out = Setpoints.zeros(n)
        self._v_nom = np.zeros((n, 3))
        self._v = np.zeros((n, 3))
        self._h = np.zeros(n)
        self._changed = np.zeros(n, dtype=bool)
        self._margin = np.zeros(n)
        self._v_cmd = None  # (n, 3): the velocity the controller was last asked to fly
        self._nb_pos = np.zeros((n, n, 3))
        self._nb_ahead = np.zeros((n, n, 3))
        self._nb_ok = ~np.eye(n, dtype=bool)
        self._decay = math.exp(-self.dt / params.error_hold_s)
        self.reset_stats()

    def reset_stats(self) -> None:
        self.ticks = 0
        self.active_ticks = 0  # ticks on which any UAV's command was changed
        self.changed_rows = 0
        self.h_min = math.inf

    def __getattr__(self, name):  # the wrapped planner's diagnostics (vt_events, goal_slots, ...)
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, pos: np.ndarray) -> None:
        self.inner.reset(pos)
        self._margin[:] = 0.0
        self._v_cmd = None
        self.reset_stats()

    def step(self, t: float, pos: np.ndarray, vel: np.ndarray) -> Setpoints:
        sp = self.inner.step(t, *(self.inner_view if self.inner_view is not None else (pos, vel)))
        pos = np.ascontiguousarray(pos, dtype=float)
        p = self.params
        vel = np.asarray(vel, dtype=float)
        if self._v_cmd is not None:  # the measured tracking error, held as a decaying peak
            err = np.minimum(np.linalg.norm(vel - self._v_cmd, axis=1) * p.response_s, p.margin_cap)
            np.maximum(err, self._margin * self._decay, out=self._margin)
        kp = np.asarray(p.position_gain, dtype=float)
        corr = np.clip((sp.pos_sp - pos) * kp, -p.correction_max, p.correction_max)
        np.add(sp.vel_sp, corr, out=self._v_nom)
        vel = np.asarray(vel, dtype=float)
        ahead = pos + p.lookahead_s * vel
        nb_pos, nb_ahead = self._nb_pos, self._nb_ahead
        if self.comms is not None:  # dead-reckoned messages, to the present and to the prediction's time
            nb_pos[:] = self.comms.extrapolated(t)
            nb_ahead[:] = self.comms.extrapolated(t, p.lookahead_s)
            nb_ok = self.comms.ok
        else:
            nb_ok = self._nb_ok
            nb_pos[:] = pos[None, :, :]
            nb_ahead[:] = ahead[None, :, :]
        self._kernel(pos, ahead, self._v_nom, nb_pos, nb_ahead, nb_ok, self._margin, self.kind, self.par, self.prm,
                     self._v, self._h, self._changed)
        out, ch = self.out, self._changed
        for name in ("pos_sp", "vel_sp", "acc_sp", "yaw_sp"):
            getattr(out, name)[:] = getattr(sp, name)
        for name in ("slots", "virtual_target", "vt_active", "formation_error"):
            v = getattr(sp, name, None)
            if v is not None:
                getattr(out, name)[:] = v
        if ch.any():  # replace the command's component along the change u by v_safe . u
            d = self._v[ch] - self._v_nom[ch]
            u = d / np.linalg.norm(d, axis=1, keepdims=True)
            c = corr[ch]
            c -= np.einsum("ij,ij->i", c, u)[:, None] * u
            out.pos_sp[ch] = pos[ch] + c / kp
            vf = out.vel_sp[ch]
            out.vel_sp[ch] = vf + (np.einsum("ij,ij->i", self._v[ch] - vf, u))[:, None] * u
            out.acc_sp[ch] = 0.0  # the planner's feed-forward belongs to its profile, not to v_safe
        self._v_cmd = self._v.copy()
        self.ticks += 1
        self.active_ticks += bool(ch.any())
        self.changed_rows += int(ch.sum())
        self.h_min = min(self.h_min, float(self._h.min()) if self.n else math.inf)
        return out

    def extra_metrics(self) -> dict:
        """metrics.json keys of the filter (docs/metrics.md)."""
        n = max(self.ticks, 1)
        return {"safety": "cbf",
                "cbf_time_on_barrier_s": round(self.active_ticks * self.dt, 2),
                "cbf_active_fraction": round(self.changed_rows / (n * max(self.n, 1)), 4),
                "cbf_min_barrier_m": round(self.h_min, 3) if math.isfinite(self.h_min) else None}
