"""The leader's moving intermediate goal along a `Route` (pure pursuit with a line-of-sight check).

`RouteFollower.target(x)` gives the point the leader's attraction pulls toward: the route point
`lookahead` m of arc length ahead of the leader's progress along the route, so the attraction stays
saturated (cruise speed) round the corners instead of slowing at every waypoint. The progress s is
the arc length of the leader's nearest route point, searched from the current progress onwards
(it never runs backwards, so the carrot cannot oscillate). The carrot is pulled back toward s when
the straight line from the leader to it would pass nearer a surface than `need` (or than the leader
is now; see Pull-back below). Once the carrot is the goal
and in sight, the target is the goal itself: the final approach is the untouched field.

`remaining(x)` is the distance still to fly (route arc length left + distance to the route): the
trap detector's progress measure for a leader that follows a route (the distance to a carrot that
moves ahead with the leader says nothing about progress).

Pull-back: the carrot halves its lead (lookahead, 1/2, 1/4, ...) until the straight line to it keeps
min(`need`, the leader's own clearance); at worst it stays `MIN_AHEAD_M` ahead along the route, so
the leader is never given its own position as a target.

Flight software: never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math

import numpy as np

from . import compiled_route
from .obstacles import ObstacleField
from .route import Route

_LOS_SAMPLES = 10  # samples of the leader -> carrot segment in the line-of-sight check
MIN_AHEAD_M = 1.0  # m, the carrot is never nearer than this along the route


class RouteFollower:
    """Pure pursuit along a route; state: the progress s (m of arc length)."""

    def __init__(self, route: Route, field: ObstacleField, lookahead: float, need: float,
                 min_dist=None, packed=None) -> None:
        """min_dist: optional faster (m, 3) -> (m,) nearest-surface query on `field` (the planner's cache);
        packed: (kind, par, grid) of `compiled_grid.packed_field(field)` to run the compiled kernels
        (compiled_route.py) instead."""
        if not lookahead > 0.0:
            raise ValueError(f"route lookahead must be > 0, got {lookahead!r}")
        self.route = route
        self.field = field
        self.min_dist = min_dist if min_dist is not None else field.min_distance
        self.lookahead = float(lookahead)
        self.need = float(need)
        w = np.asarray(route.waypoints, dtype=float)
        self._w = w
        self._seg = np.diff(w, axis=0)  # (m-1, 3)
        self._len = np.linalg.norm(self._seg, axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(self._len)])  # (m,) arc length at each waypoint
        self.goal = w[-1].copy()
        self._frac = np.linspace(0.0, 1.0, _LOS_SAMPLES)[1:, None]
        self.packed = packed
        self._prog = np.zeros(1)  # [s]: the progress, in an array the compiled kernels advance in place
        if packed is not None:
            self._frac_flat = np.ascontiguousarray(self._frac[:, 0])
            self._carrot = np.zeros(3)
            self._buf = np.zeros(3)
        self.reset()

    @property
    def s(self) -> float:
        """The progress along the route, m of arc length."""
        return float(self._prog[0])

    @s.setter
    def s(self, value: float) -> None:
        self._prog[0] = value

    @property
    def active(self) -> bool:
        """False for a direct route: the target is always the goal."""
        return not self.route.direct

    def reset(self) -> None:
        self.s = 0.0

    def point(self, s: float) -> np.ndarray:
        """The route point at arc length s (clipped to [0, length]), (3,) m."""
        s = min(max(s, 0.0), float(self._s[-1]))
        j = min(int(np.searchsorted(self._s, s, side="right")) - 1, len(self._len) - 1)
        f = (s - self._s[j]) / max(self._len[j], 1e-12)
        return self._w[j] + f * self._seg[j]

    def _project(self, x: np.ndarray) -> float:
        """Arc length of the route point nearest x among the segments from the current progress on."""
        j0 = min(int(np.searchsorted(self._s, self.s, side="right")) - 1, len(self._len) - 1)
        a, d, ln = self._w[j0:-1], self._seg[j0:], self._len[j0:]
        f = np.einsum("kc,kc->k", x - a, d) / np.maximum(ln * ln, 1e-12)
        s_lo = np.where(np.arange(len(f)) == 0, (self.s - self._s[j0]) / np.maximum(ln, 1e-12), 0.0)
        f = np.clip(f, s_lo, 1.0)  # never behind the current progress
        q = a + f[:, None] * d
        k = int(np.argmin(np.einsum("kc,kc->k", q - x, q - x)))
        return float(self._s[j0 + k] + f[k] * ln[k])

    def _visible(self, x: np.ndarray, p: np.ndarray, need: float) -> bool:
        if self.field.count == 0:
            return True
        d = self.min_dist(x + self._frac * (p - x))
        return bool(d.min() >= need)

    def target(self, x: np.ndarray) -> np.ndarray:
        """The leader's intermediate goal (3,) m for its reference point x (3,) m; advances s."""
        x = np.asarray(x, dtype=float)
        if not self.active:
            return self.goal
        if self.packed is not None:
            compiled_route.route_target(x, self._w, self._seg, self._len, self._s, self._prog, self.lookahead,
                                        self.need, MIN_AHEAD_M, self._frac_flat, *self.packed, self._carrot)
            return self._carrot
        self.s = max(self.s, self._project(x))
        here = float(self.min_dist(x[None])[0]) if self.field.count else math.inf
        need = min(self.need, here)
        s_end = float(self._s[-1])
        ahead = self.lookahead
        while ahead > MIN_AHEAD_M:  # the farthest of lookahead, 1/2, 1/4, ... that is in sight
            s_c = min(self.s + ahead, s_end)
            p = self.point(s_c)
            if self._visible(x, p, need):
                return self.goal if s_c >= s_end else p
            ahead *= 0.5
        return self.point(self.s + MIN_AHEAD_M)  # never the leader's own projection: no stall

    def remaining(self, x: np.ndarray) -> float:
        """Distance still to fly along the route from x (3,): arc length left + distance to the route."""
        if not self.active:
            return float(np.linalg.norm(np.asarray(x, dtype=float) - self.goal))
        if self.packed is not None:
            return compiled_route.route_remaining(x, self._w, self._seg, self._len, self._s, self.s, self._buf)
        return float(self._s[-1] - self.s) + float(np.linalg.norm(np.asarray(x, dtype=float) - self.point(self.s)))
