"""Compiled (numba) pure pursuit along a route: the fast path of `RouteFollower.target` and `remaining`.

Same steps as route_follower.py (the reference; tests/test_planner_compiled.py holds the two to
1e-12): project the leader on the route from its current progress on, then the farthest carrot of
lookahead, 1/2, 1/4, ... whose straight line from the leader keeps the clearance, with the exact
surface distances of compiled_sdf.py found through the obstacle grid (compiled_grid.py).

NumPy and numba only: flight software, never imports MuJoCo or the simulator.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .compiled_grid import point_min_distance


@njit(cache=True)
def _point(w, seg, ln, S, s, out):
    s = min(max(s, 0.0), S[-1])
    j = min(np.searchsorted(S, s, side="right") - 1, ln.shape[0] - 1)
    f = (s - S[j]) / max(ln[j], 1e-12)
    for c in range(3):
        out[c] = w[j, c] + f * seg[j, c]


@njit(cache=True)
def _project(w, seg, ln, S, s, x):
    j0 = min(np.searchsorted(S, s, side="right") - 1, ln.shape[0] - 1)
    best, best_s = math.inf, 0.0
    for j in range(j0, ln.shape[0]):
        dot = 0.0
        for c in range(3):
            dot += (x[c] - w[j, c]) * seg[j, c]
        f = dot / max(ln[j] * ln[j], 1e-12)
        lo = (s - S[j0]) / max(ln[j], 1e-12) if j == j0 else 0.0
        f = min(max(f, lo), 1.0)
        d2 = 0.0
        for c in range(3):
            e = w[j, c] + f * seg[j, c] - x[c]
            d2 += e * e
        if d2 < best:
            best, best_s = d2, S[j] + f * ln[j]
    return best_s


@njit(cache=True)
def _visible(x, p, need, frac, kind, par, grid):
    for f in frac:
        d = point_min_distance(x[0] + f * (p[0] - x[0]), x[1] + f * (p[1] - x[1]), x[2] + f * (p[2] - x[2]),
                               kind, par, grid)
        if not d >= need:
            return False
    return True


@njit(cache=True)
def route_target(x, w, seg, ln, S, prog, lookahead, need, min_ahead, frac, kind, par, grid, out):
    """RouteFollower.target: the carrot into out (3,); prog[0] is the progress s, advanced in place."""
    prog[0] = max(prog[0], _project(w, seg, ln, S, prog[0], x))
    s = prog[0]
    if kind.shape[0]:
        need = min(need, point_min_distance(x[0], x[1], x[2], kind, par, grid))
    s_end = S[-1]
    ahead = lookahead
    while ahead > min_ahead:
        s_c = min(s + ahead, s_end)
        _point(w, seg, ln, S, s_c, out)
        if _visible(x, out, need, frac, kind, par, grid):
            if s_c >= s_end:
                for c in range(3):
                    out[c] = w[-1, c]
            return
        ahead *= 0.5
    _point(w, seg, ln, S, s + min_ahead, out)


@njit(cache=True)
def route_remaining(x, w, seg, ln, S, s, buf):
    """RouteFollower.remaining: arc length left + the distance from x to the route point at s."""
    _point(w, seg, ln, S, s, buf)
    d2 = 0.0
    for c in range(3):
        d2 += (x[c] - buf[c]) ** 2
    return S[-1] - s + math.sqrt(d2)
