"""PNG plots of a run, like the paper's figures: top-view trajectory, speeds, inter-UAV distances,
formation error. Matplotlib with the Agg backend (no display); no MuJoCo import.

Each figure is built by a `*_figure` function (returned open, for tests to inspect) and written and
closed by `write_plots`. The threshold values drawn on distances.png are also stored in the PNG's
text chunks (`l_safe_m`, `d_collision_m`), so a reader of the file can check them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from swarm_mj.log import RunLog  # noqa: E402
from swarm_mj.overlays import UAV_COLORS  # noqa: E402

FIGSIZE = (8.0, 6.0)  # in
DPI = 100
OBSTACLE_FACE = "#9c8f80"
OBSTACLE_EDGE = "#4d443b"


def _n(log: RunLog) -> int:
    return int(log.count) if log.count > 0 else len(log.t)


def _color(i: int) -> tuple[float, float, float]:
    return tuple(UAV_COLORS[i % len(UAV_COLORS)])


def _label(i: int) -> str:
    return f"UAV{i + 1}" + (" (leader)" if i == 0 else "")


def _rows(obstacles: Any, name: str, width: int) -> np.ndarray:
    a = getattr(obstacles, name, None) if obstacles is not None else None
    if a is None:
        return np.zeros((0, width))
    a = np.asarray(a, float)
    return a.reshape(-1, width) if a.size else np.zeros((0, width))


def trajectory_figure(log: RunLog, *, obstacles: Any, start: np.ndarray, goal: np.ndarray, title: str = "") -> Figure:
    """Top view (x, y): each UAV's path, obstacles to scale, start and goal. Equal aspect."""
    n = _n(log)
    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=DPI)
    first = True
    for x, y, r, _h in _rows(obstacles, "cylinders", 4):
        ax.add_patch(Circle((x, y), r, fc=OBSTACLE_FACE, ec=OBSTACLE_EDGE, lw=0.8, zorder=1,
                            label="obstacle" if first else None))
        first = False
    for cx, cy, _cz, r in _rows(obstacles, "spheres", 4):
        ax.add_patch(Circle((cx, cy), r, fc=OBSTACLE_FACE, ec=OBSTACLE_EDGE, lw=0.8, hatch="..", zorder=1,
                            label="obstacle" if first else None))
        first = False
    for cx, cy, _cz, hx, hy, _hz, yaw in _rows(obstacles, "boxes", 7):
        c, s = np.cos(yaw), np.sin(yaw)
        corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) @ np.array([[c, s], [-s, c]])
        ax.add_patch(Polygon(corners + [cx, cy], closed=True, fc=OBSTACLE_FACE, ec=OBSTACLE_EDGE, lw=0.8,
                             zorder=1, label="obstacle" if first else None))
        first = False
    for i in range(log.n_uav):
        p = log.pos[:n, i]
        ax.plot(p[:, 0], p[:, 1], color=_color(i), lw=1.6, label=_label(i), zorder=3)
        if n:
            ax.plot(*p[0, :2], "o", ms=4, mfc="white", mec=_color(i), zorder=4)
            ax.plot(*p[-1, :2], "o", ms=5, color=_color(i), zorder=4)
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    ax.plot(start[0], start[1], "s", ms=10, mfc="none", mec="black", mew=1.8, label="start", zorder=5)
    ax.plot(goal[0], goal[1], "*", ms=16, color="gold", mec="black", label="goal", zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title or "Trajectories (top view)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return fig


def speed_figure(log: RunLog, title: str = "") -> Figure:
    """Each UAV's speed |vel| [m/s] over time [s]."""
    n = _n(log)
    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=DPI)
    t = log.t[:n] - (log.t[0] if n else 0.0)
    speed = np.linalg.norm(log.vel[:n], axis=2)
    for i in range(log.n_uav):
        ax.plot(t, speed[:, i], color=_color(i), lw=1.4, label=_label(i))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title(title or "UAV speeds")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def pair_distances(log: RunLog) -> tuple[list[tuple[int, int]], np.ndarray]:
    """All UAV pairs (i < j, 0-based) and their centre distances (T, n_pairs) [m]."""
    n = _n(log)
    pairs = [(i, j) for i in range(log.n_uav) for j in range(i + 1, log.n_uav)]
    if not pairs:
        return pairs, np.zeros((n, 0))
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    return pairs, np.linalg.norm(log.pos[:n, a] - log.pos[:n, b], axis=2)


def distances_figure(log: RunLog, *, l_safe: float = 1.0, d_collision: float = 0.72, title: str = "") -> Figure:
    """Inter-UAV centre distances [m] over time [s], all pairs, with the safe and collision thresholds."""
    n = _n(log)
    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=DPI)
    t = log.t[:n] - (log.t[0] if n else 0.0)
    pairs, d = pair_distances(log)
    cmap = plt.get_cmap("tab20" if len(pairs) > 10 else "tab10")
    for k, (i, j) in enumerate(pairs):
        ax.plot(t, d[:, k], color=cmap(k % cmap.N), lw=1.2, label=f"UAV{i + 1}–UAV{j + 1}")
    if len(pairs) > 1 and n:
        ax.plot(t, d.min(axis=1), color="0.2", lw=2.4, alpha=0.35, label="closest pair", zorder=1)
    ax.axhline(l_safe, color="black", ls="--", lw=1.6, label=f"safe distance {l_safe:.1f} m", gid="l_safe")
    ax.axhline(d_collision, color="red", ls="-", lw=1.6, label=f"collision distance {d_collision:.2f} m",
               gid="d_collision")
    top = max(float(d.max()) if d.size else 0.0, l_safe) * 1.1 + 0.1
    ax.set_ylim(0, top)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("centre-to-centre distance [m]")
    ax.set_title(title or "Inter-UAV distances")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    fig.tight_layout()
    return fig


def formation_error_figure(log: RunLog, title: str = "") -> Figure:
    """Each follower's distance to its formation slot [m] over time [s]."""
    n = _n(log)
    fig, ax = plt.subplots(figsize=FIGSIZE, dpi=DPI)
    t = log.t[:n] - (log.t[0] if n else 0.0)
    for i in range(1, log.n_uav):
        ax.plot(t, log.formation_error[:n, i], color=_color(i), lw=1.4, label=_label(i))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to formation slot [m]")
    ax.set_title(title or "Formation error (followers)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    if log.n_uav > 1:
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def _save(fig: Figure, path: Path, metadata: dict[str, str] | None = None) -> Path:
    try:
        fig.savefig(path, dpi=DPI, metadata=metadata)
    finally:
        plt.close(fig)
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
    title: str = "",
) -> list[Path]:
    """Write trajectory.png, speed.png, distances.png and formation_error.png into `out_dir`.

    `obstacles`: an ObstacleField (controllers.planning.obstacles) or anything with `cylinders` (kc, 4)
    [x, y, r, h], `boxes` (kb, 7) [cx, cy, cz, hx, hy, hz, yaw_rad], `spheres` (ks, 4) [cx, cy, cz, r]
    (missing attributes count as none). `title` is prefixed to each figure's title. Returns the paths.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    pre = f"{title}: " if title else ""
    return [
        _save(trajectory_figure(log, obstacles=obstacles, start=start, goal=goal, title=pre + "Trajectories (top view)"),
              out_dir / "trajectory.png"),
        _save(speed_figure(log, title=pre + "UAV speeds"), out_dir / "speed.png"),
        _save(distances_figure(log, l_safe=l_safe, d_collision=d_collision, title=pre + "Inter-UAV distances"),
              out_dir / "distances.png", {"l_safe_m": f"{l_safe:g}", "d_collision_m": f"{d_collision:g}"}),
        _save(formation_error_figure(log, title=pre + "Formation error (followers)"), out_dir / "formation_error.png"),
    ]
