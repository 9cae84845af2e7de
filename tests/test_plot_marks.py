"""Pictures that tell the truth at a glance: the clearance axis keeps the near-miss band and marks
what it clips, every contact is crossed and named on the trajectory, distance and clearance plots,
the formation-error plot carries metrics.json's thresholds and times, no UAV colour is a marker's,
the legend strip's swatches are the colours drawn and the goal marker hides no UAV."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_mj.plot import plots
from swarm_mj.loop.log import RunLog
from swarm_mj.run.metrics import FORMATION_BREAK_M, FORMATION_OK_M, formation_events
from swarm_mj.model.palette import GOAL_COLOR, MARKER_COLORS, UAV_COLORS
from tests.test_plots import _log, _obstacles

CONTACTS = [(1.5, "uav2/rotor_fl", "c0"), (1.52, "uav2/rotor_fl", "c0"), (2.0, "uav1/body", "uav3/rotor_rr")]


def _lab(rgb: np.ndarray) -> np.ndarray:
    """sRGB (..., 3) in [0, 1] -> CIELAB (D65), written out here as a check independent of the code."""
    lin = np.where(rgb > 0.04045, ((rgb + 0.055) / 1.055) ** 2.4, rgb / 12.92)
    xyz = lin @ np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]).T
    xyz /= np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 216 / 24389, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


def test_no_uav_colour_is_a_markers():
    """CIE76 distances: at least 40 from every marker colour and 55 from the gold goal (the orange
    UAV4 of the old palette was 51 from it and looked gold in the video)."""
    uav = _lab(UAV_COLORS)
    for name, rgb in MARKER_COLORS.items():
        d = np.linalg.norm(uav - _lab(np.asarray(rgb, float)), axis=1)
        assert d.min() >= (55 if name == "goal" else 40), (name, int(d.argmin()) + 1, d.min())
    assert np.linalg.norm(_lab(np.array([1.0, 0.498, 0.055])) - _lab(GOAL_COLOR)) < 55  # the test can fail


def _far_log() -> RunLog:
    log = _log(3, duration_s=4.0)
    log.pos[:, 2, 1] += 20.0  # UAV3 far from every obstacle: its clearance leaves the axis
    return log


def test_clearance_keeps_the_near_miss_band_and_marks_what_it_clips():
    fig = plots.clearance_figure(_far_log(), _obstacles(), safe=0.5, contacts=CONTACTS)
    ax = fig.axes[0]
    top = ax.get_ylim()[1]
    assert top <= 3.0 * 1.06 + 1e-9  # 0.5 m is a sixth of the axis, not a twentieth
    uav3 = next(ln for ln in ax.get_lines() if ln.get_label() == "UAV3").get_ydata()
    assert uav3.max() == pytest.approx(3.0) and (uav3 == 3.0).mean() > 0.9  # clipped onto the edge
    assert any("beyond 3 m" in str(p.get_label()) for p in ax.patches)  # and the band says so


def _cross(ax) -> np.ndarray:
    ln = next(ln for ln in ax.get_lines() if ln.get_gid() == "contact_marker")
    return np.column_stack([ln.get_xdata(), ln.get_ydata()])


def test_every_contact_is_crossed_and_named_where_it_happened():
    log = _log(3)
    k = [int(round(t * 100)) for t, _, _ in CONTACTS]
    traj = plots.trajectory_figure(log, obstacles=_obstacles(), start=np.zeros(3), goal=np.array([12.0, 0, 2]),
                                   contacts=CONTACTS)
    np.testing.assert_allclose(_cross(traj.axes[0]), [log.pos[k[0], 1, :2], log.pos[k[1], 1, :2], log.pos[k[2], 0, :2]])
    dist = plots.distances_figure(log, contacts=CONTACTS)
    pair = np.linalg.norm(log.pos[k[2], 0] - log.pos[k[2], 2])  # uav1 / uav3: that pair's distance
    assert _cross(dist.axes[0])[2] == pytest.approx([2.0, pair])
    clear = plots.clearance_figure(log, _obstacles(), contacts=CONTACTS)
    from swarm_mj.plot.plot_distances import as_field

    c = as_field(_obstacles()).min_distance(log.pos[k[0], 1][None])[0]
    assert _cross(clear.axes[0])[0] == pytest.approx([1.5, min(c, clear.axes[0].get_ylim()[1])])
    for fig in (traj, dist, clear):
        notes = [t.get_text() for t in fig.axes[0].texts]
        assert notes == ["1.50 s: uav2/rotor_fl / c0", "2.00 s: uav1/body / uav3/rotor_rr"]  # once per geom pair
        labels = fig.axes[0].get_legend_handles_labels()[1]
        assert "contact at 1.50 s; 3 in all" in labels


def test_a_contact_at_the_last_sample_is_noted_inside_its_axes_not_over_the_legend():
    """A flight that stops at its first contact ends there, on the right edge: the note turns left
    into the axes (it covered two legend entries of distances.png beside the axes) and the cross is
    drawn whole."""
    from swarm_mj.plot.plot_marks import NOTE_GID, place_notes

    log = _log(5)
    end = [(float(log.t[log.count - 1]), "uav2/rotor_fl", "c0")]
    figs = [plots.distances_figure(log, contacts=end), plots.clearance_figure(log, _obstacles(), contacts=end),
            plots.trajectory_figure(log, obstacles=_obstacles(), start=np.zeros(3), goal=np.array([12.0, 0, 2]),
                                    contacts=end)]
    outside = []
    for fig in figs:
        ax = fig.axes[0]
        note = next(t for t in ax.texts if t.get_gid() == NOTE_GID)
        r = fig.canvas.get_renderer()
        outside.append(note.get_window_extent(r).x1 > ax.get_window_extent(r).x1)
        place_notes(fig)
        box, ext = ax.get_window_extent(r), note.get_window_extent(r)
        assert box.x0 <= ext.x0 and ext.x1 <= box.x1 and box.y0 <= ext.y0 and ext.y1 <= box.y1, (box, ext)
        legend = ax.get_legend().get_window_extent(r)
        assert not ext.overlaps(legend), (ext, legend)
        assert not _cross_line(ax).get_clip_on()
    assert outside[:2] == [True, True]  # as first placed (right of the cross) it left the axes: the test can fail


def _cross_line(ax):
    return next(ln for ln in ax.get_lines() if ln.get_gid() == "contact_marker")


@pytest.mark.parametrize("reforms", [True, False])
def test_formation_error_marks_the_thresholds_and_the_re_form_time(reforms):
    log = _log(3, duration_s=6.0)
    t = log.t[: log.count]
    bump = np.exp(-((t - 2.0) ** 2) / 0.2)
    log.formation_error[:, 1] = 0.9 * bump + (0.0 if reforms else 0.25 * (t > 2.0))
    log.formation_error[:, 2] = 0.05
    fig = plots.formation_error_figure(log)
    ax = fig.axes[0]
    gids = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}
    assert set(gids["formation_break"].get_ydata()) == {FORMATION_BREAK_M}
    assert set(gids["formation_ok"].get_ydata()) == {FORMATION_OK_M}
    t_break, t_reform = formation_events(t, log.formation_error[: log.count, 1:].max(axis=1))
    assert gids["formation_break_t"].get_xdata()[0] == pytest.approx(t_break)
    if reforms:
        assert gids["formation_reform_t"].get_xdata()[0] == pytest.approx(t_reform)
    else:
        assert t_reform is None and "formation_reform_t" not in gids
        assert any(txt.get_gid() == "never_reformed" and "never re-formed" in txt.get_text() for txt in ax.texts)


def test_legend_swatches_are_the_colours_drawn():
    from swarm_mj.video.annotate import legend_items
    from swarm_mj.video.overlays import SLOT_ALPHA, OverlayData

    items = {label: colours for _, label, colours in legend_items(OverlayData(goal=np.zeros(3)), n_uav=5)}
    rgb = [tuple(int(round(255 * v)) for v in c) for c in UAV_COLORS[:5]]
    assert [c[:3] for c in items["formation slot"]] == rgb[1:]  # one per follower, in its colour
    assert [c[:3] for c in items["recent path"]] == rgb  # each UAV's path colour
    assert items["formation slot"][0][3] == int(round(255 * (0.35 + SLOT_ALPHA)))


def test_the_goal_marker_hides_no_uav():
    """The goal sphere is translucent (MuJoCo draws it after the opaque UAV, which shows through) and
    its pole ends below it (an opaque pole through the goal would cut the UAV that arrived)."""
    import mujoco

    from swarm_mj.video.overlays import OverlayData, add_markers

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    scene = mujoco.MjvScene(model, maxgeom=50)
    goal = np.array([5.0, 0.0, 2.0])
    ov = OverlayData(goal=goal, trails=False, ground_shadows=False)
    add_markers(scene, ov, np.array([goal]), None, None, None)
    geoms = [scene.geoms[i] for i in range(scene.ngeom)]
    sphere = next(g for g in geoms if g.type == mujoco.mjtGeom.mjGEOM_SPHERE)
    assert sphere.rgba[3] <= 0.35 and sphere.transparent
    for g in geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_CAPSULE:  # the pole: centre + half-length along z below the sphere
            assert g.pos[2] + g.size[2] <= goal[2] - ov.goal_radius + 1e-6


def test_a_long_title_stays_inside_the_figure(tmp_path):
    """A run's identity line over a plot with an outside legend ran off the figure's left edge
    ('arget_behind_obstacle | ...'): titles are centred on the figure, shrunk if need be."""
    from PIL import Image

    from swarm_mj.plot.plot_style import fit_titles

    title = "target_behind_obstacle | improved engineered | se3 | topology 0.1.1.1.1 | crazyflie2 | seed 12 | reached"
    paths = plots.write_plots(_log(3), tmp_path, obstacles=_obstacles(), start=np.zeros(3),
                              goal=np.array([12.0, 0, 2]), title=title, only=["clearance.png", "distances.png"])
    for path in paths:
        fig = {"clearance.png": plots.clearance_figure, "distances.png": plots.distances_figure}[path.name]
        f = fig(_log(3), _obstacles(), title=title) if path.name == "clearance.png" else fig(_log(3), title=title)
        before = f.axes[0].title.get_window_extent(f.canvas.get_renderer())
        assert before.x0 < 0 or before.x1 > f.bbox.width  # as drawn on the axes, it would run off
        fit_titles(f)
        box = f.axes[0].title.get_window_extent(f.canvas.get_renderer())
        assert 0 <= box.x0 and box.x1 <= f.bbox.width, (path.name, box)
        with Image.open(path) as im:
            assert im.size == (800, 600)


def test_an_airframe_too_small_to_see_gets_a_halo_in_each_uavs_colour():
    """A Crazyflie (rotor tips 0.07 m) is a few pixels where the camera holds the whole swarm: each UAV
    gets a translucent sphere in its colour, named in the legend; the X2 (0.36 m) gets none."""
    import mujoco

    from swarm_mj.model.airframe import airframe_named
    from swarm_mj.video.annotate import legend_items
    from swarm_mj.video.overlays import HALO_RADIUS_M, OverlayData, add_markers, halo_for

    assert halo_for(airframe_named("x2").radius) == 0.0
    assert halo_for(airframe_named("crazyflie2").radius) == HALO_RADIUS_M
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    pos = np.array([[0.0, 0.0, 2.0], [1.0, 1.0, 2.0], [1.0, -1.0, 2.0]])
    counts = {}
    for halo in (0.0, HALO_RADIUS_M):
        scene = mujoco.MjvScene(model, maxgeom=50)
        add_markers(scene, OverlayData(trails=False, ground_shadows=False, uav_halo_radius=halo), pos, None, None, None)
        spheres = [scene.geoms[i] for i in range(scene.ngeom) if scene.geoms[i].type == mujoco.mjtGeom.mjGEOM_SPHERE]
        counts[halo] = len(spheres)
    assert counts == {0.0: 0, HALO_RADIUS_M: 3}
    assert [tuple(np.round(s.pos, 6)) for s in spheres] == [tuple(p) for p in pos]
    assert all(s.size[0] == HALO_RADIUS_M and s.transparent for s in spheres)
    rgb = [tuple(int(round(255 * v)) for v in c) for c in UAV_COLORS[:3]]
    items = {label: c for _, label, c in legend_items(OverlayData(uav_halo_radius=HALO_RADIUS_M), n_uav=3)}
    assert [c[:3] for c in items["UAV (halo)"]] == rgb
    assert "UAV (halo)" not in {label for _, label, _ in legend_items(OverlayData(), n_uav=3)}
