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

from controllers.flight.vehicle import VehicleParams


class Mixer:
    def __init__(self, vehicle: VehicleParams, n: int, out: np.ndarray | None = None) -> None:
        self.f_max = vehicle.thrust_max
        inv = vehicle.allocation_inv  # (4, 4)
        self.share = float(inv[0, 0])  # per-rotor share of collective thrust (1/4)
        self.rp = inv[:, 1:3].T.copy()  # (2, 4): roll/pitch torque -> rotor thrusts
        self.yaw = inv[:, 3:4].T.copy()  # (1, 4): yaw torque -> rotor thrusts
        self.thrust = np.zeros((n, 4)) if out is None else out  # N: the output (may be the simulation's rotor commands)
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
        # Some UAV hit a limit: prioritise for all (no per-UAV indexing), keep it where needed.
        bad = (f.min(axis=1) < 0.0) | (f.max(axis=1) > self.f_max)
        self.saturated[:] = bad
        share = collective * self.share
        np.copyto(f, self._prioritise(share, f_rpc - share[:, None], f_y), where=bad[:, None])
        return f

    def _prioritise(self, share: np.ndarray, rp: np.ndarray, y: np.ndarray) -> np.ndarray:
        """share (n,) collective per rotor, rp (n, 4) roll/pitch shares, y (n, 4) yaw shares -> (n, 4)."""
        fmax = self.f_max
        lo, hi = rp.min(axis=1), rp.max(axis=1)
        # roll/pitch scaled down only where their spread alone exceeds the rotor range
        s = np.minimum(1.0, fmax / np.maximum(hi - lo, 1e-12))
        rp *= s[:, None]
        lo *= s
        hi *= s
        base = np.minimum(np.maximum(share, -lo), fmax - hi)  # collective shifted into range
        f = rp + base[:, None]
        # yaw into the headroom left, in the direction each rotor's yaw share pushes it
        room = np.where(y > 0.0, fmax - f, f)
        ratio = np.maximum(room, 0.0) / np.maximum(np.abs(y), 1e-12)
        f += y * np.minimum(ratio.min(axis=1), 1.0)[:, None]
        return np.clip(f, 0.0, fmax, out=f)
