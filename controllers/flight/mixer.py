"""Allocation of (collective thrust, body torques) to four rotor thrusts, with saturation priority.

f = allocation_inv @ [T, Mx, My, Mz]. When the rotors cannot give everything, the priority is:
roll/pitch first (scaled down only when their spread alone exceeds the rotor range), then collective
thrust (shifted into the range that keeps roll/pitch), yaw last (scaled into the headroom left).
The result is always finite and within [0, thrust_max].

`combine` is the one body of the priority rule (numba, in place); the cascade's fused tick
(`swarm_mj.controllers.flight.cascade.cascade_tick`, through `swarm_mj.controllers.flight.rate.rate_step`) calls it too. Its independent derivation, vectorised
NumPy, is in tests/oracles/cascade_numpy.py.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .vehicle import VehicleParams


@njit(cache=True, inline="always")
def mn(a, b):
    """np.minimum for scalars: NaN wins."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a < b else b


@njit(cache=True, inline="always")
def mx(a, b):
    """np.maximum for scalars: NaN wins."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a > b else b


@njit(cache=True)
def prioritise(share, rp, y, fmax, out):
    """One UAV: collective share per rotor, roll/pitch shares rp (4,), yaw shares y (4,) -> out (4,)."""
    lo, hi = rp[0], rp[0]
    for j in range(1, 4):
        lo = mn(lo, rp[j])
        hi = mx(hi, rp[j])
    s = mn(1.0, fmax / mx(hi - lo, 1e-12))  # roll/pitch scaled down only where their spread exceeds the range
    lo *= s
    hi *= s
    base = mn(mx(share, -lo), fmax - hi)  # collective shifted into range
    ratio_min = np.inf
    for j in range(4):
        out[j] = rp[j] * s + base
    for j in range(4):  # yaw into the headroom left, in the direction each rotor's yaw share pushes it
        room = fmax - out[j] if y[j] > 0.0 else out[j]
        ratio = mx(room, 0.0) / mx(abs(y[j]), 1e-12)
        ratio_min = mn(ratio_min, ratio) if j else ratio
    k = mn(ratio_min, 1.0)
    for j in range(4):
        f = out[j] + y[j] * k
        out[j] = mn(mx(f, 0.0), fmax)


@njit(cache=True)
def combine(collective, f_rpc, f_y, share, fmax, saturated, out):
    """Per-rotor shares (n, 4) of roll/pitch + collective and of yaw -> thrusts `out` (n, 4) within limits.

    When any rotor of any UAV leaves [0, fmax] (or a share is NaN) `saturated` (n,) is set for all UAVs
    and the UAVs out of range are prioritised; otherwise `saturated` keeps its last value.
    """
    n = out.shape[0]
    lo, hi = np.inf, -np.inf
    nan = False
    for i in range(n):
        for c in range(4):
            a = f_rpc[i, c] + f_y[i, c]
            out[i, c] = a
            if a != a:
                nan = True
            lo = min(lo, a)
            hi = max(hi, a)
    if not (nan or lo < 0.0 or hi > fmax):
        return
    rp = np.empty(4)
    pr = np.empty(4)
    for i in range(n):
        rmin, rmax = out[i, 0], out[i, 0]
        for c in range(1, 4):
            rmin = mn(rmin, out[i, c])
            rmax = mx(rmax, out[i, c])
        bad = rmin < 0.0 or rmax > fmax
        saturated[i] = bad
        if bad:
            sh = collective[i] * share
            for c in range(4):
                rp[c] = f_rpc[i, c] - sh
            prioritise(sh, rp, f_y[i], fmax, pr)
            for c in range(4):
                out[i, c] = pr[c]


class Mixer:
    def __init__(self, vehicle: VehicleParams, n: int, out: np.ndarray | None = None) -> None:
        self.f_max = vehicle.thrust_max
        inv = vehicle.allocation_inv  # (4, 4)
        self.share = float(inv[0, 0])  # per-rotor share of collective thrust (1/4)
        self.rp = inv[:, 1:3].T.copy()  # (2, 4): roll/pitch torque -> rotor thrusts
        self.yaw = inv[:, 3:4].T.copy()  # (1, 4): yaw torque -> rotor thrusts
        self.thrust = np.zeros((n, 4)) if out is None else out  # N: the output (may be the simulation's rotor commands)
        self.f_rp = np.zeros((n, 4))  # the last roll/pitch + collective shares
        self.f_y = np.zeros((n, 4))  # the last yaw shares
        self.saturated = np.zeros(n, dtype=bool)  # (n,) which UAVs hit a rotor limit in the last combine

    def allocate(self, collective: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """collective (n,) N, torque (n, 3) N m body -> rotor thrusts (n, 4) N (a view of `self.thrust`)."""
        np.matmul(torque[:, 0:2], self.rp, out=self.f_rp)
        self.f_rp += (collective * self.share)[:, None]
        np.matmul(torque[:, 2:3], self.yaw, out=self.f_y)
        return self.combine(collective, self.f_rp, self.f_y)

    def combine(self, collective: np.ndarray, f_rpc: np.ndarray, f_y: np.ndarray) -> np.ndarray:
        """Per-rotor shares (n, 4) of roll/pitch + collective and of yaw -> thrusts within limits."""
        combine(np.ascontiguousarray(collective, float), f_rpc, f_y, self.share, self.f_max, self.saturated, self.thrust)
        return self.thrust
