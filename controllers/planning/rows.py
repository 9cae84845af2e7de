"""Row helpers the planner's stage kernels share (numba, inlined into their callers): one row's norm
cap, per-row saturation, and the command v_des = speed_per_force F + feed-forward.

Every stage's kernel is the one body of its formula; ``PlanState.kernel(fn)`` picks the compiled
function or, on the engine "numpy", its interpreted ``fn.py_func`` (the same code, for a debugger).
"""

from __future__ import annotations

import math

from numba import njit

EPS = 1e-9  # the planner's divide-by-zero floor (norms, spans)
SAT_EPS = 1e-12  # the saturation's norm floor (a row this short is never scaled: its norm is below any cap)
RHO_FLOOR = 0.02  # m: effective distances (obstacle, pair) never below this, so forces stay finite inside the margin


@njit(cache=True, inline="always")
def saturate_row(v, i, limit):
    """Scale row i of v (n, 3) in place to norm <= limit, direction kept."""
    nrm = math.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
    if nrm > limit:
        s = min(limit / max(nrm, SAT_EPS), 1.0)
        v[i, 0] *= s
        v[i, 1] *= s
        v[i, 2] *= s


@njit(cache=True, inline="always")
def cap3(x, y, z, cap):
    """(x, y, z) scaled to norm <= cap, direction kept."""
    nrm = math.sqrt(x * x + y * y + z * z)
    if nrm > cap:
        s = min(cap / max(nrm, SAT_EPS), 1.0)
        return x * s, y * s, z * s
    return x, y, z


@njit(cache=True)
def saturate_rows(v, limit):
    """Every row i of v (n, 3) scaled to norm <= limit[i]."""
    for i in range(v.shape[0]):
        saturate_row(v, i, limit[i])


@njit(cache=True)
def command(force, speed_per_force, ff, cruise, v_des, lim):
    """v_des = speed_per_force F + feed-forward; lim = the cruise speed (the limit_speed stages lower it)."""
    for i in range(force.shape[0]):
        lim[i] = cruise
        for c in range(3):
            v_des[i, c] = force[i, c] * speed_per_force + ff[i, c]
