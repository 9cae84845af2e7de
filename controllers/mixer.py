"""Allocation of (collective thrust, body torques) to four rotor thrusts, with saturation priority.

f = allocation_inv @ [T, Mx, My, Mz]. When the rotors cannot give everything, the priority is:
roll/pitch first (scaled down only when their spread alone exceeds the rotor range), then collective
thrust (shifted into the range that keeps roll/pitch), yaw last (scaled into the headroom left).
The result is always finite and within [0, thrust_max].

The common case (nothing saturates) costs two small matrix products and a range check; the
priority logic runs only for the UAVs that need it.
"""

from __future__ import annotations

import numpy as np

from controllers.vehicle import VehicleParams


class Mixer:
    def __init__(self, vehicle: VehicleParams, n: int, out: np.ndarray | None = None) -> None:
        self.f_max = vehicle.thrust_max
        inv = vehicle.allocation_inv  # (4, 4)
        self.share = float(inv[0, 0])  # per-rotor share of collective thrust (1/4)
        self.rp = inv[:, 1:3].T.copy()  # (2, 4): roll/pitch torque -> rotor thrusts
        self.yaw = inv[:, 3:4].T.copy()  # (1, 4): yaw torque -> rotor thrusts
        self.thrust = np.zeros((n, 4)) if out is None else out  # N: the output (may be MjData.ctrl)
        self._f_rp = np.zeros((n, 4))
        self._f_y = np.zeros((n, 4))
        self.saturated = np.zeros(n, dtype=bool)  # (n,) which UAVs hit a rotor limit in the last combine

    def allocate(self, collective: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """collective (n,) N, torque (n, 3) N m body -> rotor thrusts (n, 4) N (a view of `self.thrust`)."""
        np.matmul(torque[:, 0:2], self.rp, out=self._f_rp)
        self._f_rp += (collective * self.share)[:, None]
        np.matmul(torque[:, 2:3], self.yaw, out=self._f_y)
        return self.combine(collective, self._f_rp, self._f_y)

    def combine(self, collective: np.ndarray, f_rpc: np.ndarray, f_y: np.ndarray) -> np.ndarray:
        """Per-rotor shares (n, 4) of roll/pitch + collective and of yaw -> thrusts within limits."""
        f = self.thrust
        np.add(f_rpc, f_y, out=f)
        if f.min() >= 0.0 and f.max() <= self.f_max:
            return f
        bad = (f.min(axis=1) < 0.0) | (f.max(axis=1) > self.f_max)
        self.saturated[:] = bad
        c = collective[bad]
        f[bad] = self._prioritise(c, f_rpc[bad] - (c * self.share)[:, None], f_y[bad])
        return f

    def _prioritise(self, collective: np.ndarray, rp: np.ndarray, y: np.ndarray) -> np.ndarray:
        fmax = self.f_max
        rp = rp.copy()
        y = y.copy()
        lo, hi = rp.min(axis=1), rp.max(axis=1)
        spread = hi - lo
        wide = spread > fmax
        if wide.any():
            s = fmax / spread[wide]
            rp[wide] *= s[:, None]
            lo[wide] *= s
            hi[wide] *= s
        base = np.clip(collective * self.share, -lo, fmax - hi)
        f = rp + base[:, None]
        room = np.where(y > 0.0, fmax - f, f)
        mag = np.abs(y)
        ratio = np.full_like(y, np.inf)
        np.divide(room, mag, out=ratio, where=mag > 1e-12)
        f += y * np.clip(ratio.min(axis=1), 0.0, 1.0)[:, None]
        return np.clip(f, 0.0, fmax)
