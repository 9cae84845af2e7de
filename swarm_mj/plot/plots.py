"""PNG plots of a run, like the paper's figures: top-view trajectory, speeds, inter-UAV distances,
obstacle clearance, formation error. Matplotlib's Agg canvas without pyplot (no display); no MuJoCo import.

Each figure is built by a `*_figure` function (returned open, for tests to inspect) and written and
closed by `write_plots`. The threshold values drawn on distances.png and clearance.png are also
stored in the PNGs' text chunks (`l_safe_m`, `d_collision_m`; `obstacle_safe_m`, `contact_m`), so a
reader of the file can check them. Up to 10 UAVs every UAV has its own labelled line; a bigger
swarm is drawn as one LineCollection with the extremes on top (200 UAVs plot in seconds).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from swarm_mj.loop.log import RunLog
from swarm_mj.model.palette import GOAL_COLOR, UAV_COLORS
from swarm_mj.plot.plot_marks import Contact, contact_uavs, mark_contacts, mark_formation, place_notes, sample_of
from swarm_mj.plot.plot_distances import clearance_figure, distances_figure, pair_distances  # noqa: F401 (API)
from swarm_mj.shapes import SHAPES
from swarm_mj.plot.plot_style import (DPI, MAX_LINES, color, fit_titles, label, n_samples, new_axes, place_axes,
                                     thin, times)

PLOT_NAMES = ("trajectory.png", "speed.png", "distances.png", "clearance.png", "formation_error.png")
OBSTACLE_FACE = "#9c8f80"
OBSTACLE_EDGE = "#4d443b"
# zlib level 1, not Pillow's 6: the same pixels (PNG is lossless), ~10 ms less per 800 x 600 figure
# (13 against 22 ms of CPU); random_forest's five PNGs 527 kB against 493 kB
PNG_COMPRESS_LEVEL = 1


def _rows(obstacles: Any, name: str, width: int) -> np.ndarray:
    a = getattr(obstacles, name, None) if obstacles is not None else None
    if a is None:
        return np.zeros((0, width))
    a = np.asarray(a, float)
    return a.reshape(-1, width) if a.size else np.zeros((0, width))


def _uav_lines(ax, x: np.ndarray, y: np.ndarray, first: int = 0, lw: float = 1.4) -> None:
    """Lines y[:, i] against x ((T,) or (T, n)) for UAVs first..n-1: one labelled line each up to
    MAX_LINES UAVs, else one LineCollection in the UAV colours plus the maximum over UAVs."""
    n = y.shape[1]
    xs = np.broadcast_to(x.reshape(len(x), -1), y.shape)
    if n - first <= MAX_LINES:
        for i in range(first, n):
            ax.plot(xs[:, i], y[:, i], color=color(i), lw=lw, label=label(i))
        return
    k = thin(len(y))
    segs = np.stack([xs[k, first:].T, y[k, first:].T], axis=2)  # (n, m, 2)
    colours = UAV_COLORS[np.arange(first, n) % len(UAV_COLORS)]
    ax.add_collection(LineCollection(segs, colors=np.c_[colours, np.full(len(colours), 0.35)], linewidths=0.6,
                                     label=f"each of {n - first} UAVs"))
    ax.autoscale_view()


def trajectory_figure(log: RunLog, *, obstacles: Any, start: np.ndarray, goal: np.ndarray, title: str = "",
                      contacts: Sequence[Contact] = ()) -> Figure:
    """Top view (x, y): each UAV's path, obstacles to scale, start and goal, a cross at each contact. Equal aspect."""
    n = n_samples(log)
    fig, ax = new_axes()
    first = True
    for shape in SHAPES.values():  # each shape's own top view (swarm_mj.shapes)
        for row in _rows(obstacles, shape.FIELD_TABLE, shape.FIELD_WIDTH):
            ax.add_patch(shape.patch(row, fc=OBSTACLE_FACE, ec=OBSTACLE_EDGE, lw=0.8, zorder=1,
                                     label="obstacle" if first else None))
            first = False
    p = log.pos[:n]
    _uav_lines(ax, p[:, :, 0], p[:, :, 1], lw=1.6)
    if n:
        colours = UAV_COLORS[np.arange(log.n_uav) % len(UAV_COLORS)]
        ms = 16 if log.n_uav <= MAX_LINES else 6
        ax.scatter(p[0, :, 0], p[0, :, 1], s=ms, facecolors="white", edgecolors=colours, zorder=4)
        ax.scatter(p[-1, :, 0], p[-1, :, 1], s=ms * 1.5, c=colours, zorder=4)
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    ax.plot(start[0], start[1], "s", ms=10, mfc="none", mec="black", mew=1.8, label="start", zorder=5)
    # the goal star lies under the UAV markers (zorder 3 < 4): a UAV that arrived stays visible
    ax.plot(goal[0], goal[1], "*", ms=16, color=GOAL_COLOR, mec="black", alpha=0.8, label="goal", zorder=3)
    if contacts and n:
        t = times(log)
        ax_pts = [p[sample_of(t, c[0]), (contact_uavs(c) or [0])[0], :2] for c in contacts]
        mark_contacts(ax, contacts, ax_pts)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or "Trajectories (top view)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    place_axes(fig)
    return fig


def speed_figure(log: RunLog, title: str = "") -> Figure:
    """Each UAV's speed |vel| [m/s] over time [s]."""
    n = n_samples(log)
    fig, ax = new_axes()
    t = times(log)
    speed = np.linalg.norm(log.vel[:n], axis=2)
    _uav_lines(ax, t, speed)
    if log.n_uav > MAX_LINES and n:
        ax.plot(t, speed.max(axis=1), color="0.1", lw=1.6, label="fastest UAV")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title(title or "UAV speeds")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    place_axes(fig)
    return fig


def formation_error_figure(log: RunLog, title: str = "") -> Figure:
    """Each follower's distance to its formation slot [m] over time [s], the worst follower (what
    metrics.json judges), the break and re-form thresholds and the break and re-form times."""
    n = n_samples(log)
    fig, ax = new_axes()
    t = times(log)
    err = log.formation_error[:n]
    _uav_lines(ax, t, err, first=1)
    if log.n_uav > 1 and n:
        worst = err[:, 1:].max(axis=1)
        if log.n_uav - 1 > MAX_LINES:
            ax.plot(t, worst, color="0.1", lw=1.6, label="worst follower")
        else:
            ax.plot(t, worst, color="black", lw=6, alpha=0.15, label="worst follower", zorder=1, solid_capstyle="butt")
        mark_formation(ax, t, worst)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to formation slot [m]")
    ax.set_title(title or "Formation error (followers)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    if log.n_uav > 1:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    place_axes(fig)
    return fig


def _save(fig: Figure, path: Path, metadata: dict[str, str] | None = None) -> Path:
    place_notes(fig)
    fit_titles(fig)
    fig.savefig(path, dpi=DPI, metadata=metadata, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return path


def write_plots(
    log: RunLog,
    out_dir: Path,
    *,
    obstacles: Any,
    start: np.ndarray,
    goal: np.ndarray,
    l_safe: float = 1.0,
    d_collision: float = 0.72,
    obstacle_safe: float = 0.5,
    title: str = "",
    timings: dict[str, float] | None = None,
    only: Sequence[str] | None = None,
    contacts: Sequence[Contact] = (),
    clearance: np.ndarray | None = None,
) -> list[Path]:
    """Write trajectory.png, speed.png, distances.png, clearance.png and formation_error.png
    (`only`: just these of `PLOT_NAMES`, in that order).

    `obstacles`: an ObstacleField (swarm_mj.controllers.planning.obstacles) or anything with `cylinders`
    (kc, 4) [x, y, r, h], `boxes` (kb, 7) [cx, cy, cz, hx, hy, hz, yaw_rad], `spheres` (ks, 4)
    [cx, cy, cz, r] (missing attributes count as none). `d_collision` is the UAV centre distance
    at which two airframes touch (twice the radius; half of it is the contact distance to an
    obstacle). `title` is prefixed to each figure's title. `timings`, if given, receives the
    seconds each PNG took. `contacts`: (t, geom a, geom b) of every contact, marked on the
    trajectory, distance and clearance plots. `clearance`: each UAV's distance to the nearest obstacle
    surface (T, n) at every log sample, if the caller has it (else clearance.png computes it). Returns
    the paths.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pre = f"{title}\n" if title else ""  # the run on a line of its own: a one-line title overflowed the figure
    contact = d_collision / 2
    jobs = [
        ("trajectory.png", lambda: trajectory_figure(log, obstacles=obstacles, start=start, goal=goal,
                                                     title=pre + "Trajectories (top view)", contacts=contacts), None),
        ("speed.png", lambda: speed_figure(log, title=pre + "UAV speeds"), None),
        ("distances.png", lambda: distances_figure(log, l_safe=l_safe, d_collision=d_collision,
                                                   title=pre + "Inter-UAV distances", contacts=contacts),
         {"l_safe_m": f"{l_safe:g}", "d_collision_m": f"{d_collision:g}"}),
        ("clearance.png", lambda: clearance_figure(log, obstacles, safe=obstacle_safe, contact=contact,
                                                   title=pre + "Obstacle clearance", contacts=contacts,
                                                   clearance=clearance),
         {"obstacle_safe_m": f"{obstacle_safe:g}", "contact_m": f"{contact:g}"}),
        ("formation_error.png", lambda: formation_error_figure(log, title=pre + "Formation error (followers)"), None),
    ]
    unknown = set(only or ()) - set(PLOT_NAMES)
    if unknown:
        raise ValueError(f"no such plot: {', '.join(sorted(unknown))} (plots: {', '.join(PLOT_NAMES)})")
    paths = []
    for name, make, meta in jobs:
        if only is not None and name not in only:
            continue
        t0 = time.perf_counter()
        paths.append(_save(make(), out_dir / name, meta))
        if timings is not None:
            timings[name] = time.perf_counter() - t0
    return paths
