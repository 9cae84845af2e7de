"""Which logged samples each video frame shows: frame times, interpolation weights, interpolated qpos.

A video frame j is at t0 + j / fps; it shows the log interpolated between the two samples around that
time (`frame_samples`), quaternions re-normalised (`interp_qpos`). The replay video (`render.py`) and
the live replay viewer (`swarm_mj/viewer.py`) read the log the same way through these.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from swarm_mj.loop.log import RunLog


def frame_count(log: RunLog, fps: int) -> int:
    """Frames in the video of `log`: round((t[-1] - t[0]) * fps), at least 1 if there is a sample."""
    n = log.samples
    if n == 0:
        return 0
    duration = float(log.t[n - 1] - log.t[0])
    return max(1, int(round(duration * fps)))


@dataclass(frozen=True)
class FrameSamples:
    times: np.ndarray  # (F,) s
    lo: np.ndarray  # (F,) int, sample at or before each frame time
    w: np.ndarray  # (F,) weight of sample lo + 1
    nearest: np.ndarray  # (F,) int, nearest sample (for overlays)


def frame_samples(log: RunLog, fps: int) -> FrameSamples:
    """Frame j at t0 + j / fps: the sample at or before it, the weight of the next, the nearest."""
    n = log.samples
    t = log.t[:n]
    f = frame_count(log, fps)
    times = t[0] + np.arange(f) / fps
    if n == 1:
        zeros = np.zeros(f, dtype=int)
        return FrameSamples(times, zeros, np.zeros(f), zeros)
    lo = np.clip(np.searchsorted(t, times, side="right") - 1, 0, n - 2)
    span = np.maximum(t[lo + 1] - t[lo], 1e-12)
    w = np.clip((times - t[lo]) / span, 0.0, 1.0)
    nearest = lo + (w >= 0.5)
    return FrameSamples(times, lo, w, nearest)


def quat_slices(model: mujoco.MjModel) -> list[slice]:
    """qpos slices that hold unit quaternions (free and ball joints)."""
    out = []
    for j in range(model.njnt):
        adr = int(model.jnt_qposadr[j])
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            out.append(slice(adr + 3, adr + 7))
        elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            out.append(slice(adr, adr + 4))
    return out


def interp_qpos(qpos: np.ndarray, lo: int, w: float, quats: list[slice], out: np.ndarray) -> None:
    """out = qpos between samples lo and lo + 1 at weight w; each quaternion the short way round, re-normalised."""
    a = qpos[lo]
    if w <= 0.0 or lo + 1 >= len(qpos):
        out[:] = a
        return
    b = qpos[lo + 1]
    np.multiply(a, 1.0 - w, out=out)
    out += w * b
    for s in quats:
        qa, qb = a[s], b[s]
        q = (1.0 - w) * qa + (w if np.dot(qa, qb) >= 0 else -w) * qb  # shortest way round
        norm = np.linalg.norm(q)
        out[s] = q / norm if norm > 1e-9 else qa


def interp_rows(x: np.ndarray, fs: FrameSamples) -> np.ndarray:
    """x (T, ...) sampled at frame times: (F, ...)."""
    if len(x) == 1:
        return np.repeat(x[:1], len(fs.times), axis=0)
    w = fs.w.reshape((-1,) + (1,) * (x.ndim - 1))
    return (1.0 - w) * x[fs.lo] + w * x[np.minimum(fs.lo + 1, len(x) - 1)]
