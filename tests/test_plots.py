"""Plots: the four PNGs exist, decode, are not blank, and distances.png carries both thresholds."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image

from swarm_mj.plot import plots
from swarm_mj.loop.log import RunLog

L_SAFE, D_COLLISION = 1.0, 0.72


def _log(n_uav: int = 3, duration_s: float = 4.0, rate_hz: float = 100.0) -> RunLog:
    n = int(duration_s * rate_hz) + 1
    log = RunLog(n_uav=n_uav, nq=7 * n_uav, dt=1 / rate_hz, capacity=n)
    t = np.arange(n) / rate_hz
    offsets = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0], [-2, 2, 0], [-2, -2, 0]], float)[:n_uav]
    squeeze = 1.0 - 0.4 * np.exp(-((t - 2.0) ** 2))  # followers close in around t = 2 s
    for i in range(n_uav):
        p = np.stack([3.0 * t + offsets[i, 0], offsets[i, 1] * squeeze, 2.0 + 0 * t], axis=1)
        log.pos[:, i] = p
        log.vel[:, i] = np.gradient(p, t, axis=0)
        log.formation_error[:, i] = np.abs(offsets[i, 1]) * (1 - squeeze)
    log.t[:] = t
    log.count = n
    return log


def _obstacles() -> object:
    arrays = dict(
        cylinders=np.array([[5.0, 2.5, 0.6, 6.0], [8.0, -2.5, 0.4, 6.0]]),
        boxes=np.array([[6.0, 0.0, 1.0, 0.3, 1.0, 1.0, np.deg2rad(30)]]),
        spheres=np.array([[10.0, 2.0, 2.0, 0.5]]),
    )
    try:
        from swarm_mj.controllers.planning.obstacles import ObstacleField

        return ObstacleField(**arrays, names=("c0", "c1", "b0", "s0"))
    except (ImportError, TypeError):  # not there yet, or a different constructor: same attributes
        return SimpleNamespace(**arrays)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    out = tmp_path_factory.mktemp("plots")
    return plots.write_plots(
        _log(), out, obstacles=_obstacles(), start=np.array([0.0, 0.0, 2.0]), goal=np.array([12.0, 0.0, 2.0]),
        l_safe=L_SAFE, d_collision=D_COLLISION, title="test",
    )


def test_all_plots_written_decoded_and_not_blank(written: list[Path]) -> None:
    names = sorted(p.name for p in written)
    assert names == ["clearance.png", "distances.png", "formation_error.png", "speed.png", "trajectory.png"]
    for path in written:
        with Image.open(path) as im:
            assert im.format == "PNG"
            assert im.size == (800, 600)  # 8 x 6 in at 100 dpi
            px = np.asarray(im.convert("RGB"), float)
        assert px.std() > 10.0, f"{path.name} looks blank"
        # not just axes: a good share of pixels are coloured (UAV lines, obstacles)
        saturation = px.max(axis=2) - px.min(axis=2)
        assert (saturation > 60).mean() > 0.002, f"{path.name} has no coloured content"


def test_distances_png_records_thresholds(written: list[Path]) -> None:
    path = next(p for p in written if p.name == "distances.png")
    with Image.open(path) as im:
        assert float(im.text["l_safe_m"]) == pytest.approx(L_SAFE)
        assert float(im.text["d_collision_m"]) == pytest.approx(D_COLLISION)
        px = np.asarray(im.convert("RGB")).astype(int)
    # the red collision line is drawn: many pure-red pixels in one image row
    red = (px[..., 0] > 200) & (px[..., 1] < 60) & (px[..., 2] < 60)
    assert red.sum(axis=1).max() > 300


def test_distances_figure_draws_both_threshold_lines() -> None:
    log = _log()
    fig = plots.distances_figure(log, l_safe=L_SAFE, d_collision=D_COLLISION)
    try:
        lines = {ln.get_gid(): ln for ln in fig.axes[0].get_lines() if ln.get_gid()}
        assert set(np.unique(lines["l_safe"].get_ydata())) == {L_SAFE}
        assert set(np.unique(lines["d_collision"].get_ydata())) == {D_COLLISION}
        assert lines["l_safe"].get_label() == "safe distance 1.0 m"
        assert "collision distance" in lines["d_collision"].get_label()
        labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
        assert {"UAV1–UAV2 (min 1.17 m)", "UAV1–UAV3 (min 1.17 m)", "UAV2–UAV3 (min 1.20 m)"} <= set(labels)
        assert labels[2].startswith("UAV2–UAV3")  # closest pairs first: sqrt(1 + 0.6^2) m < 1.2 m
        # the plotted pair distance is the real one: UAV2-UAV3 at t=0 is 2 m, closest near t = 2 s
        d23 = next(ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("UAV2–UAV3")).get_ydata()
        t = log.t[: log.count]
        np.testing.assert_allclose(d23, 2.0 * (1.0 - 0.4 * np.exp(-((t - 2.0) ** 2))), atol=1e-9)
        assert d23.min() == pytest.approx(1.2, abs=1e-3)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_write_plots_leaves_no_open_figures(tmp_path: Path) -> None:
    import matplotlib.pyplot as plt

    before = len(plt.get_fignums())
    plots.write_plots(_log(2), tmp_path, obstacles=None, start=np.zeros(3), goal=np.array([12.0, 0, 2]))
    assert len(plt.get_fignums()) == before


def test_pair_lines_do_not_reuse_uav_or_threshold_colours() -> None:
    from matplotlib.colors import to_rgb

    from swarm_mj.video.overlays import UAV_COLORS

    fig = plots.distances_figure(_log(5), l_safe=L_SAFE, d_collision=D_COLLISION)
    try:
        pair_lines = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("UAV")]
        assert len(pair_lines) == 10
        taken = np.vstack([UAV_COLORS[:5], [[0, 0, 0], [1, 0, 0]]])  # the five UAVs' colours, the thresholds
        for ln in pair_lines:
            rgb = np.array(to_rgb(ln.get_color()))
            assert np.abs(taken - rgb).sum(axis=1).min() > 0.25, f"{ln.get_label()} looks like a UAV or a threshold"
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_clearance_png_decodes_and_has_the_safe_line(written: list[Path]) -> None:
    path = next(p for p in written if p.name == "clearance.png")
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (800, 600)
        assert float(im.text["obstacle_safe_m"]) == pytest.approx(0.5)
        assert float(im.text["contact_m"]) == pytest.approx(D_COLLISION / 2)
    fig = plots.clearance_figure(_log(), _obstacles(), safe=0.5)
    try:
        ax = fig.axes[0]
        lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}
        assert set(np.unique(lines["obstacle_safe"].get_ydata())) == {0.5}
        from matplotlib.colors import to_rgb

        from swarm_mj.model.palette import UAV_COLORS

        contact_rgb = np.array(to_rgb(lines["contact"].get_color()))  # the contact line is no UAV's colour
        assert np.abs(UAV_COLORS - contact_rgb).max(axis=1).min() > 0.3
        uav1 = next(ln for ln in ax.get_lines() if ln.get_label() == "UAV1 (leader)").get_ydata()
        log = _log()
        from swarm_mj.plot.plot_distances import as_field

        true = as_field(_obstacles()).min_distance(log.pos[: log.count, 0])
        from swarm_mj.plot.plot_distances import CLEARANCE_TOP_M as top
        assert true.max() > top  # the far part is drawn on the axis's top edge (tests/test_plot_marks.py)
        np.testing.assert_allclose(uav1, np.minimum(true, top), atol=1e-9)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_two_hundred_uavs_plot_without_a_legend_per_uav(tmp_path: Path) -> None:
    """A 200-UAV log: no per-UAV legend entries, the closest-pair reduction is exact."""
    log = _log(5)
    big = RunLog(n_uav=200, nq=7 * 200, dt=log.dt, capacity=201)
    rng = np.random.default_rng(0)
    big.pos[:] = rng.uniform(-20, 20, (201, 200, 3))
    big.t[:] = np.arange(201) * log.dt
    big.count = 201
    from swarm_mj.plot.plot_distances import pair_minima

    i, j, per_pair, per_time = pair_minima(big.pos)
    brute = np.linalg.norm(big.pos[:, i] - big.pos[:, j], axis=2)
    np.testing.assert_allclose(per_pair, brute.min(axis=0), atol=1e-9)
    np.testing.assert_allclose(per_time, brute.min(axis=1), atol=1e-9)
    for fig in (plots.speed_figure(big), plots.distances_figure(big), plots.clearance_figure(big, _obstacles())):
        try:
            labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
            assert len(labels) <= 14, labels
        finally:
            import matplotlib.pyplot as plt

            plt.close(fig)


def test_a_saved_png_holds_the_figure_pixel_for_pixel(tmp_path: Path) -> None:
    """The PNG's fast zlib level loses nothing: the file decodes to the canvas the figure was drawn on,
    8 x 6 in at 100 dpi, with its threshold text chunks, and it is no blank image."""
    fig = plots.distances_figure(_log(), l_safe=L_SAFE, d_collision=D_COLLISION, title="test")
    path = plots._save(fig, tmp_path / "distances.png", {"l_safe_m": f"{L_SAFE:g}"})
    drawn = np.asarray(fig.canvas.buffer_rgba())
    with Image.open(path) as im:
        assert im.size == (800, 600) and im.mode == "RGBA"
        assert float(im.text["l_safe_m"]) == L_SAFE
        px = np.asarray(im)
    assert np.array_equal(px, drawn)
    assert px[..., :3].std() > 10.0  # not blank: lines, text and the grid on white
    assert (px[..., :3].min(axis=2) < 128).mean() > 0.005  # a good share of dark pixels (text, lines)


def test_a_clearance_series_given_by_the_run_is_the_one_drawn_and_equals_the_workers_own() -> None:
    """`swarm_mj.run.outputs.plot_kwargs` hands clearance.png the compiled grid's series: it is
    `ObstacleField.min_distance` bit for bit, so the figure is the same; a series given is the one drawn."""
    from swarm_mj.plot.plot_distances import CLEARANCE_TOP_M, as_field, clearances
    from swarm_mj.run.metrics import nearest_surface

    log, field = _log(), as_field(_obstacles())
    given = nearest_surface(field, log.pos[: log.samples]).reshape(log.samples, log.n_uav)
    assert np.array_equal(given, clearances(log, field))
    half = 0.5 * given
    fig = plots.clearance_figure(log, field, clearance=half)
    uav2 = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == "UAV2").get_ydata()
    np.testing.assert_array_equal(uav2, np.minimum(half[:, 1], CLEARANCE_TOP_M))


def _far_offset_log() -> RunLog:
    """The test log 150 m off the origin in x and 1,500 m in y, spread 10x in y: five-character tick
    labels ('−1600', '−1400', ...)."""
    log = _log(5)
    log.pos[..., 0] -= 150.0
    log.pos[..., 1] = 10.0 * (log.pos[..., 1] - 150.0)
    return log


@pytest.mark.parametrize("log_of", [_log, _far_offset_log], ids=["near", "far"])
def test_the_fixed_layout_keeps_every_text_and_legend_inside_the_figure(log_of) -> None:
    """Labels, tick labels, the two-line title and the legend are inside the 800 x 600 figure; a legend
    beside the axes does not overlap them; the axes keep more than half the figure's width."""
    log = log_of()
    far = np.array([[-140.0, -1500.0, 0.6, 6.0]]) if log.pos[0, 0, 0] < -100 else None
    obstacles = SimpleNamespace(cylinders=far) if far is not None else _obstacles()
    title = "random_forest | improved engineered | seed 0 | reached\n"
    figs = [plots.trajectory_figure(log, obstacles=obstacles, start=log.pos[0, 0], goal=log.pos[-1, 0] + 2,
                                    title=title + "Trajectories (top view)"),
            plots.speed_figure(log, title + "UAV speeds"),
            plots.distances_figure(log, title=title + "Inter-UAV distances"),
            plots.clearance_figure(log, obstacles, title=title + "Obstacle clearance"),
            plots.formation_error_figure(log, title + "Formation error (followers)")]
    for fig in figs:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        ax = fig.axes[0]
        texts = [ax.title, ax.xaxis.label, ax.yaxis.label]
        (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
        texts += [t for t in ax.get_xticklabels() if t.get_text() and x0 <= t.get_position()[0] <= x1]  # drawn ones
        texts += [t for t in ax.get_yticklabels() if t.get_text() and y0 <= t.get_position()[1] <= y1]
        boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in texts]
        legend = ax.get_legend()
        boxes.append(("legend", legend.get_window_extent(renderer)))
        for what, box in boxes:
            assert 0 <= box.x0 and box.x1 <= 800 and 0 <= box.y0 and box.y1 <= 600, (ax.get_title(), what, box)
        yticks = [box for what, box in boxes[3:-1] if box.x1 <= ax.bbox.x0]  # y tick labels, left of the axes
        xticks = [box for what, box in boxes[3:-1] if box.y1 <= ax.bbox.y0]
        assert boxes[2][1].x1 <= min(b.x0 for b in yticks), ax.get_title()  # the y label overlaps none of them
        assert boxes[1][1].y1 <= min(b.y0 for b in xticks), ax.get_title()  # the x label is under its tick labels
        if legend.get_bbox_to_anchor().x0 > ax.bbox.x1:  # beside the axes
            assert boxes[-1][1].x0 >= ax.bbox.x1, ax.get_title()
        assert ax.bbox.width > 400, ax.get_title()
