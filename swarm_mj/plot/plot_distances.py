"""The two safety plots: inter-UAV distances (distances.png) and obstacle clearance (clearance.png).

Both scale with the swarm: distances over all n(n-1)/2 pairs are reduced in time chunks (never a
(T, pairs, 3) array); distances.png draws the `MAX_LINES` pairs that came closest (closest first,
with their minimum in the legend) and the closest pair at each instant; clearance.png draws each
UAV up to `MAX_LINES` UAVs, else one thin LineCollection and the closest UAV. Pair lines use the
cividis colour map (dark blue to yellow: no red, green or tab10 colour) with solid, dash-dot and
dotted styles, so a pair line is never mistaken for a UAV or for the safety lines (black dashed,
red solid).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from swarm_mj.loop.log import RunLog
from swarm_mj.plot.plot_marks import Contact, clip_top, contact_uavs, mark_contacts, sample_of
from swarm_mj.plot.plot_style import MAX_LINES, color, label, n_samples, new_axes, place_axes, thin, times

PAIR_CMAP = "cividis"
PAIR_STYLES = ("-", "-.", ":")  # cycled with the shades; "--" is the safe line's
CLEARANCE_TOP_M = 3.0  # clearance.png shows 0..3 m at most (6x the safe distance): the near misses are what matters
CHUNK_ELEMENTS = 4_000_000  # samples x pairs per chunk of the pair-distance reduction (~100 MB of float64 x 3)


def _pair_index(n_uav: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n_uav, k=1)


def pair_minima(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """pos (T, n, 3) -> (i, j, per-pair minimum over time (P,), closest-pair distance per sample (T,)).

    Squared distances from Gram matrices, (chunk, n, n) at a time, positions taken relative to
    each sample's centroid (so the subtraction loses no precision).
    """
    t, n = pos.shape[:2]
    i, j = _pair_index(n)
    pair2 = np.full((n, n), np.inf)
    per_time = np.full(t, np.inf)
    diag = np.arange(n)
    step = max(1, CHUNK_ELEMENTS // max(1, n * n))
    for a in range(0, t, step):
        p = pos[a:a + step] - pos[a:a + step].mean(axis=1, keepdims=True)
        sq = np.einsum("tnk,tnk->tn", p, p)
        d2 = sq[:, :, None] + sq[:, None, :] - 2.0 * (p @ p.transpose(0, 2, 1))  # (chunk, n, n)
        d2[:, diag, diag] = np.inf
        per_time[a:a + step] = d2.min(axis=(1, 2))
        np.minimum(pair2, d2.min(axis=0), out=pair2)
    return i, j, np.sqrt(np.maximum(pair2[i, j], 0.0)), np.sqrt(np.maximum(per_time, 0.0))


def pair_distances(log: RunLog) -> tuple[list[tuple[int, int]], np.ndarray]:
    """All UAV pairs (i < j, 0-based) and their centre distances (T, n_pairs) [m] (small swarms only)."""
    n = n_samples(log)
    i, j = _pair_index(log.n_uav)
    return list(zip(i.tolist(), j.tolist())), np.linalg.norm(log.pos[:n, i] - log.pos[:n, j], axis=2)


def _limits(ax, t: np.ndarray, top: float) -> None:
    ax.set_ylim(0, top)
    if len(t):
        ax.set_xlim(t[0], max(t[-1], t[0] + 1e-3))
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)


def distances_figure(log: RunLog, *, l_safe: float = 1.0, d_collision: float = 0.72, title: str = "",
                     contacts: Sequence[Contact] = ()) -> Figure:
    """Inter-UAV centre distances [m] over time [s] with the safe and collision thresholds.

    Up to MAX_LINES pairs: every pair. More: the MAX_LINES pairs that came closest, and the closest
    pair at each instant over all pairs. A contact is crossed at its pair's distance (two UAVs) or
    at its UAV's distance to the nearest other UAV (an obstacle or the ground).
    """
    n = n_samples(log)
    fig, ax = new_axes()
    t = times(log)
    pos = log.pos[:n]
    top = l_safe
    if log.n_uav > 1 and n:
        i, j, per_pair, per_time = pair_minima(pos)
        every = len(i) <= MAX_LINES
        chosen = np.argsort(per_pair, kind="stable")[:MAX_LINES]  # closest first (legend order too)
        cmap = matplotlib.colormaps[PAIR_CMAP]
        for rank, k in enumerate(chosen):
            d = np.linalg.norm(pos[:, i[k]] - pos[:, j[k]], axis=1)
            top = max(top, float(d.max()))
            shade = cmap(0.1 + 0.8 * rank / max(1, len(chosen) - 1))  # dark blue (closest) to yellow
            ax.plot(t, d, color=shade, lw=1.3, ls=PAIR_STYLES[rank % len(PAIR_STYLES)],
                    label=f"UAV{i[k] + 1}–UAV{j[k] + 1} (min {per_pair[k]:.2f} m)")
        if len(i) > 1:
            what = "closest pair" if every else f"closest of all {len(i)} pairs"
            ax.plot(t, per_time, color="black", lw=6, alpha=0.15, label=what, zorder=1, solid_capstyle="butt")
    if contacts and n and log.n_uav > 1:
        pts = []
        for c in contacts:
            k, who = sample_of(t, c[0]), contact_uavs(c) or [0]
            d = np.linalg.norm(pos[k] - pos[k, who[0]], axis=1)
            d[who[0]] = np.inf
            pts.append((t[k], d[who[1]] if len(who) > 1 else d.min()))
        mark_contacts(ax, contacts, pts)
    ax.axhline(l_safe, color="black", ls="--", lw=2.0, label=f"safe distance {l_safe:.1f} m", gid="l_safe")
    ax.axhline(d_collision, color="red", ls="-", lw=2.0, label=f"collision distance {d_collision:.2f} m",
               gid="d_collision")
    _limits(ax, t, top * 1.1 + 0.1)
    ax.set_ylabel("centre-to-centre distance [m]")
    many = log.n_uav > 1 and len(_pair_index(log.n_uav)[0]) > MAX_LINES
    ax.set_title((title or "Inter-UAV distances") + (f" ({MAX_LINES} closest pairs)" if many else ""))
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    place_axes(fig)
    return fig


def as_field(obstacles: Any):
    """An ObstacleField for `obstacles` (one already, or anything with cylinders/boxes/spheres arrays)."""
    from swarm_mj.controllers.planning.obstacles import ObstacleField
    from swarm_mj.shapes import SHAPES

    if obstacles is None:
        return ObstacleField.empty()
    if isinstance(obstacles, ObstacleField):
        return obstacles
    arrays = {}
    for shape in SHAPES.values():
        name, width = shape.FIELD_TABLE, shape.FIELD_WIDTH
        a = getattr(obstacles, name, None)
        arrays[name] = np.zeros((0, width)) if a is None else np.asarray(a, float).reshape(-1, width)
    k = sum(len(a) for a in arrays.values())
    return ObstacleField(**arrays, names=tuple(f"obstacle_{m}" for m in range(k)))


def clearances(log: RunLog, obstacles: Any, samples: np.ndarray | None = None) -> np.ndarray:
    """(T, n) each UAV centre's distance to the nearest obstacle surface [m] (+inf without obstacles),
    at the log samples `samples` (default all)."""
    field = as_field(obstacles)
    idx = np.arange(n_samples(log)) if samples is None else samples
    n = len(idx)
    pts = log.pos[idx].reshape(-1, 3)
    out = np.empty(len(pts))
    step = max(1, CHUNK_ELEMENTS // 4 // max(1, field.count))
    for a in range(0, len(pts), step):
        out[a:a + step] = field.min_distance(pts[a:a + step])
    return out.reshape(n, log.n_uav)


def clearance_figure(log: RunLog, obstacles: Any, *, safe: float = 0.5, contact: float = 0.36,
                     title: str = "", contacts: Sequence[Contact] = (), clearance: np.ndarray | None = None) -> Figure:
    """Each UAV centre's distance to the nearest obstacle surface [m] over time [s], with the safe
    distance and the contact distance (the airframe's radius: closer than that, a prop strikes).
    `clearance`: those distances (T, n) at every log sample if the caller has them (`clearances`
    computes them otherwise).

    The axis ends at CLEARANCE_TOP_M (or lower, when every value is lower), so that the near-miss
    band stays readable; farther values are drawn on the top edge under a hatched band that says so.
    """
    fig, ax = new_axes()
    # a big swarm at most MAX_POINTS samples per line (the exact minimum is in metrics.json)
    k_idx = np.arange(n_samples(log)) if log.n_uav <= MAX_LINES else thin(n_samples(log))
    t = times(log)[k_idx]
    c = clearances(log, obstacles, k_idx) if clearance is None else np.asarray(clearance, float)[k_idx]
    top = safe * 3
    if c.size and np.isfinite(c).any():
        top = max(top, min(float(np.nanmax(np.where(np.isfinite(c), c, np.nan))), CLEARANCE_TOP_M))
        c_all = c
        c = clip_top(ax, c, top, "clearance")
        if log.n_uav <= MAX_LINES:
            for u in range(log.n_uav):
                ax.plot(t, c[:, u], color=color(u), lw=1.4, label=label(u))
        else:
            segs = np.stack([np.broadcast_to(t, (log.n_uav, len(t))), c.T], axis=2)
            ax.add_collection(LineCollection(segs, colors=[(0.35, 0.45, 0.6, 0.25)], linewidths=0.6,
                                             label=f"each of {log.n_uav} UAVs"))
            ax.plot(t, c.min(axis=1), color="0.1", lw=1.8, label="closest UAV")
        if contacts:
            pts = []
            for ct in contacts:
                k = sample_of(t, ct[0])
                pts.append((t[k], min(float(c_all[k, (contact_uavs(ct) or [0])[0]]), top)))
            mark_contacts(ax, contacts, pts)
    else:
        ax.text(0.5, 0.5, "no obstacles in this scenario", transform=ax.transAxes, ha="center", va="center")
    ax.axhline(safe, color="black", ls="--", lw=1.6, label=f"safe distance {safe:.1f} m", gid="obstacle_safe")
    # black, not red: this plot draws each UAV in its own colour and UAV1's is red
    ax.axhline(contact, color="black", ls="-", lw=2.2, label=f"contact distance {contact:.2f} m (airframe radius)",
               gid="contact")
    _limits(ax, t, top * 1.06)
    ax.set_ylabel("distance to the nearest obstacle [m]")
    ax.set_title(title or "Obstacle clearance (UAV centre to surface)")
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    place_axes(fig)
    return fig
