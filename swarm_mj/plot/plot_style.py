"""What every run plot shares: figure size, the UAV colours and labels, time axes, line thinning.

Figures are `matplotlib.figure.Figure` objects on an Agg canvas, made without `matplotlib.pyplot`
(whose import alone costs more than drawing one plot): nothing is registered with pyplot, so a
figure needs no closing and is freed with its last reference.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # for anything in this process that does use pyplot

import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from swarm_mj.loop.log import RunLog  # noqa: E402
from swarm_mj.model.palette import UAV_COLORS  # noqa: E402

FIGSIZE = (8.0, 6.0)  # in
DPI = 100
MAX_LINES = 10  # beyond this many UAVs (or pairs) lines are not labelled one by one
MAX_POINTS = 1500  # samples per drawn line at most (an 800 px wide figure shows no more)


def new_axes(figsize: tuple[float, float] = FIGSIZE, dpi: int = DPI):
    """(figure, axes): one Axes on a new Agg figure (what `plt.subplots` makes, without pyplot)."""
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig, fig.subplots()


# The axes' place on the figure, in pixels at DPI (8 x 6 in: 800 x 600): below, room for the tick
# labels and the axis label; above, for a two-line 12 pt title; on the left, the widest y tick label
# as measured, with one character more (the draw's ticks may differ), the tick, the rotated axis label
# and their pads. Instead of `Figure.tight_layout`, which measures every text of the figure once more
# before the draw measures it again (~20 ms of each figure's ~160 ms of CPU).
MARGIN_PX = {"bottom": 52, "top": 56, "right": 14}
LEFT_PADS_PX = 30  # the figure's edge, the axis label's pad, the tick label's pad and the tick
LEGEND_GAP_PX = 10  # between a legend placed outside the axes (bbox_to_anchor x > 1) and the figure's edge


def place_axes(fig: Figure) -> None:
    """Put the figure's one Axes inside the margins; a legend anchored right of the axes gets its
    measured width beside them."""
    renderer = fig.canvas.get_renderer()
    w, h = fig.bbox.width, fig.bbox.height
    ax = fig.axes[0]
    labels = [t for t in ax.get_yticklabels() if t.get_text()]
    widest = max((t.get_window_extent(renderer).width * (1 + 1 / len(t.get_text())) for t in labels), default=0.0)
    ylabel = ax.yaxis.label.get_window_extent(renderer).width if ax.yaxis.label.get_text() else 0.0
    left = (widest + ylabel + LEFT_PADS_PX) / w
    right = 1 - MARGIN_PX["right"] / w
    legend = ax.get_legend()
    anchor = legend.get_bbox_to_anchor() if legend is not None else None
    if anchor is not None and anchor.x0 > ax.bbox.x1:  # loc="center left", bbox_to_anchor=(f, y), f > 1
        box = legend.get_window_extent(renderer)
        f = (anchor.x0 - ax.bbox.x0) / ax.bbox.width  # the anchor, in axes widths from the axes' left edge
        pad = box.x0 - anchor.x0  # the legend's border pad, px
        # the legend's right edge, left * w + f * (right - left) * w + pad + box.width, at w - LEGEND_GAP_PX
        right = max(0.5, left + (w - LEGEND_GAP_PX - pad - box.width - left * w) / (f * w))
    fig.subplots_adjust(left=left, right=right, bottom=MARGIN_PX["bottom"] / h, top=1 - MARGIN_PX["top"] / h)


def n_samples(log: RunLog) -> int:
    return int(log.count) if log.count > 0 else len(log.t)


def times(log: RunLog) -> np.ndarray:
    """(T,) s since the log's first sample."""
    n = n_samples(log)
    return log.t[:n] - (log.t[0] if n else 0.0)


def thin(n: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices of at most about `max_points` of n samples, evenly spaced, the last one included."""
    if n <= max_points:
        return np.arange(n)
    idx = np.arange(0, n, int(np.ceil(n / max_points)))
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def color(i: int) -> tuple[float, float, float]:
    return tuple(UAV_COLORS[i % len(UAV_COLORS)])


def label(i: int) -> str:
    return f"UAV{i + 1}" + (" (leader)" if i == 0 else "")


def fit_titles(fig: Figure) -> None:
    """Keep every axes title inside the figure: a title wider than its axes (an outside legend narrows
    them) is centred on the figure instead, and shrunk if it is wider than the figure."""
    renderer = fig.canvas.get_renderer()
    width = fig.bbox.width
    for ax in fig.axes:
        title = ax.title
        if not title.get_text():
            continue
        box = title.get_window_extent(renderer)
        if box.x0 >= 0 and box.x1 <= width:
            continue
        title.set_x((width / 2 - ax.bbox.x0) / ax.bbox.width)  # the figure's centre, in axes coordinates
        if box.width > 0.98 * width:
            title.set_fontsize(title.get_fontsize() * 0.98 * width / box.width)
