"""Replay rendering: the MP4 decodes to the right frame count and size, frames are neither blank
nor frozen, overlays show, the caller's model is left alone, and an impossible GL backend ends in
one InputError that says what to do."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import subprocess
import sys
from pathlib import Path

import mediapy
import mujoco
import numpy as np
import pytest

from swarm_mj.video import render, samples
from swarm_mj.errors import InputError
from swarm_mj.loop.log import RunLog
from swarm_mj.video.overlays import OverlayData

FPS, W, H, DURATION = 30, 320, 240, 2.0
XML = """
<mujoco>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.6 0.75 0.9" rgb2="1 1 1" width="64" height="64"/>
    <texture name="grid" type="2d" builtin="checker" rgb1=".3 .35 .3" rgb2=".45 .5 .45" width="64" height="64"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 10" dir="0.2 0.1 -1"/>
    <geom name="ground" type="plane" size="20 20 0.1" material="grid"/>
    <geom name="post" type="cylinder" pos="3 2 1.5" size="0.3 1.5" rgba=".6 .55 .5 1"/>
    <body name="uav1"><freejoint/><geom type="box" size=".25 .25 .06" rgba=".84 .15 .16 1"/></body>
    <body name="uav2"><freejoint/><geom type="ellipsoid" size=".25 .25 .08" rgba=".12 .47 .71 1"/></body>
    <body name="uav3"><freejoint/><geom type="box" size=".25 .25 .06" rgba=".17 .63 .17 1"/></body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(XML)


@pytest.fixture(scope="module")
def log(model: mujoco.MjModel) -> RunLog:
    """Three bodies in a V flying +x at 3 m/s for 2 s, logged at 100 Hz, yawing slowly."""
    rate = 100.0
    n = int(DURATION * rate) + 1
    lg = RunLog(n_uav=3, nq=model.nq, dt=1 / rate, capacity=n)
    t = np.arange(n) / rate
    offsets = np.array([[0, 0, 0], [-1, 1, 0], [-1, -1, 0]], float)
    yaw = 0.5 * t
    quat = np.stack([np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)], axis=1)
    for i in range(3):
        p = np.stack([3.0 * t, 0.3 * np.sin(2 * t), 1.5 + 0 * t], axis=1) + offsets[i]
        lg.pos[:, i] = p
        lg.vel[:, i] = np.gradient(p, t, axis=0)
        lg.slots[:, i] = p + [0.3, 0, 0]
        adr = model.jnt_qposadr[model.body(f"uav{i + 1}").jntadr[0]]
        lg.qpos[:, adr : adr + 3] = p
        lg.qpos[:, adr + 3 : adr + 7] = quat
    lg.vt_active[:, 2] = t > 1.0
    lg.virtual_target[:, 2] = lg.pos[:, 2] + [1.0, -1.0, 0.0]
    lg.t[:] = t
    lg.count = n
    return lg


def _decode(path: Path) -> np.ndarray:
    """(F, H, W, 3) uint8 frames of an MP4. mediapy.read_video first; its '-vsync' option is gone from
    the ffmpeg 9 that imageio-ffmpeg ships, so fall back to imageio-ffmpeg's own reader."""
    try:
        return np.asarray(mediapy.read_video(path))
    except RuntimeError:
        import imageio_ffmpeg

        reader = imageio_ffmpeg.read_frames(str(path))
        meta = next(reader)
        w, h = meta["size"]
        return np.stack([np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in reader])


SPEC = render.VideoSpec(fps=FPS, width=W, height=H)
OVERLAY = OverlayData(goal=np.array([8.0, 0.0, 1.5]))


def test_video_decodes_with_expected_frames_and_content(model: mujoco.MjModel, log: RunLog, tmp_path: Path) -> None:
    out = tmp_path / "sub" / "video.mp4"
    n = render.render_video(render.Footage(model, log, SPEC, OVERLAY, text="improved | reached"), out)
    assert n == round(DURATION * FPS)
    assert out.is_file() and not list(out.parent.glob(".*partial*"))
    video = _decode(out)
    assert abs(len(video) - DURATION * FPS) <= 1
    assert video.shape[1:] == (H, W, 3)
    frames = np.asarray(video, float)
    assert frames[0].std() > 15.0 and frames[-1].std() > 15.0  # not blank
    assert np.abs(frames[-1] - frames[0]).mean() > 3.0  # the camera and the bodies moved


def test_overlays_change_the_picture(model: mujoco.MjModel, log: RunLog) -> None:
    plain = render.render_frames(render.Footage(model, log, SPEC))
    marked = render.render_frames(render.Footage(model, log, SPEC, OVERLAY))
    assert plain.shape == marked.shape == (round(DURATION * FPS), H, W, 3)
    diff = np.abs(marked[-1].astype(int) - plain[-1].astype(int)).max(axis=2)
    assert (diff > 30).mean() > 0.003, "trails/markers not visible in the last frame"


def test_frames_deterministic_and_model_untouched(model: mujoco.MjModel, log: RunLog) -> None:
    def settings() -> tuple:
        q = model.vis.quality
        return (q.offsamples, q.shadowsize, q.numslices, q.numstacks, model.vis.global_.offwidth,
                tuple(model.geom_size.ravel()))

    before = settings()
    spec = render.VideoSpec(fps=10, width=W, height=H, camera="chase")
    a = render.render_frames(render.Footage(model, log, spec, OVERLAY))
    b = render.render_frames(render.Footage(model, log, spec, OVERLAY))
    assert np.array_equal(a, b)
    assert settings() == before


def test_video_quality_looks_like_mujocos_grid_and_facets(model: mujoco.MjModel, log: RunLog) -> None:
    """QUALITY_VIDEO's coarse ground grid (1 m, not the world's 0.1 m) changes next to no pixel by more
    than a rounding step; its 16 x 8 facets (not 28 x 16) move a few edge pixels of round shapes."""
    import dataclasses

    fine = dataclasses.replace(render.QUALITY_VIDEO, plane_grid_m=0.0, numslices=28, numstacks=16)
    spec = render.VideoSpec(fps=5, width=W, height=H)

    def frames(quality: render.RenderQuality) -> np.ndarray:
        return render.render_frames(render.Footage(model, log, dataclasses.replace(spec, quality=quality), OVERLAY)).astype(int)

    reference = frames(fine)
    grid = np.abs(frames(dataclasses.replace(fine, plane_grid_m=render.QUALITY_VIDEO.plane_grid_m)) - reference)
    assert (grid.max(axis=3) > 2).mean() < 1e-4
    facets = np.abs(frames(render.QUALITY_VIDEO) - reference).max(axis=3)
    assert 0 < (facets > 30).mean() < 0.002


def test_pipelined_writer_hands_on_the_serial_frames(model: mujoco.MjModel, log: RunLog) -> None:
    """render_video's pipeline (render here, annotate + encode in a thread) gives the sink exactly the
    frames iter_frames yields (end hold and status line included), and splits its time."""
    from swarm_mj.video.annotate import RunEvents

    events = RunEvents("reached", end_t=2.0, goal_t=1.2)
    spec = render.VideoSpec(fps=10, width=W, height=H, hold_s=0.5)
    serial = render.render_frames(render.Footage(model, log, spec, OVERLAY, text="pipe", events=events))
    got: list[np.ndarray] = []
    times = render.FrameTimes()
    n = render.stream_frames(lambda f: got.append(f.copy()), render.Footage(model, log, spec, OVERLAY, text="pipe", events=events),
                             times=times, pipelined=True)
    assert n == len(got) == len(serial) == 25
    assert all(np.array_equal(a, b) for a, b in zip(got, serial))
    assert times.frames == 25 and times.render > 0 and times.annotate > 0 and times.wall > 0


def test_an_encoder_failure_in_the_pipeline_is_raised_not_hung(model: mujoco.MjModel, log: RunLog) -> None:
    """A sink (the encoder) that fails on frame 7 ends stream_frames with that OSError, promptly."""
    import errno
    import time

    calls = [0]

    def sink(frame: np.ndarray) -> None:
        calls[0] += 1
        if calls[0] == 7:
            raise OSError(errno.ENOSPC, "the video encoder (ffmpeg) failed: No space left on device")

    t0 = time.monotonic()
    with pytest.raises(OSError) as info:
        render.stream_frames(sink, render.Footage(model, log, render.VideoSpec(fps=FPS, width=W, height=H), OVERLAY))
    assert info.value.errno == errno.ENOSPC
    assert calls[0] == 7  # nothing was handed on after the failure
    assert time.monotonic() - t0 < 30.0


@pytest.mark.parametrize("camera", ["overview", "chase", "top"])
def test_cameras_are_smooth_and_see_the_swarm(model: mujoco.MjModel, log: RunLog, camera: str) -> None:
    spec = render.VideoSpec(fps=FPS, width=W, height=H, camera=camera)
    cam = render.plan_camera(model, log, spec)
    assert np.abs(np.diff(cam.lookat, axis=0)).max() < 0.2  # m per frame: no jumps
    assert np.abs(np.diff(cam.distance)).max() < 0.1
    frame = render.render_frames(render.Footage(model, log, render.VideoSpec(fps=2, width=W, height=H, camera=camera)))[-1]
    # the UAVs (saturated red/blue/green) are in view
    px = frame.astype(int)
    saturated = (px.max(axis=2) - px.min(axis=2)) > 80
    assert saturated.mean() > 0.001


def test_bad_spec_is_an_input_error() -> None:
    with pytest.raises(InputError, match="camera"):
        render.VideoSpec(camera="drone_pov")
    with pytest.raises(InputError, match="even"):
        render.VideoSpec(width=321)


def test_impossible_backend_is_one_input_error() -> None:
    code = (
        "from swarm_mj.errors import InputError\n"
        "from swarm_mj.video.gl import select_backend, check_rendering\n"
        "try:\n"
        "    select_backend(); check_rendering()\n"
        "except InputError as e:\n"
        "    print('INPUTERROR', e); raise SystemExit(2)\n"
    )
    env = dict(os.environ, MUJOCO_GL="nonsense")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    msg = proc.stdout
    assert "INPUTERROR" in msg and "nonsense" in msg
    assert "MUJOCO_GL=egl" in msg and "libosmesa6" in msg and "--no-video" in msg


def test_egl_check_passes_here() -> None:
    from swarm_mj.video import gl

    gl.check_rendering()  # mujoco is imported in this process with EGL: probes in-process


# ----------------------------------------------------------------------------------------------
# What the frames say: the status true at each frame, the legend, the overview that climbs


def test_status_says_what_is_true_at_that_time() -> None:
    from swarm_mj.video.annotate import BAD, GOOD, NEUTRAL, RunEvents

    reached = RunEvents("reached", end_t=15.22, goal_t=15.22)
    assert reached.status_at(0.0) == ("flying", NEUTRAL)
    assert reached.status_at(15.0) == ("flying", NEUTRAL)
    assert reached.status_at(15.22) == ("goal reached at 15.2 s", GOOD)
    timeout = RunEvents("timeout", end_t=60.0)
    assert timeout.status_at(5.0) == ("flying", NEUTRAL)
    assert timeout.status_at(60.0) == ("timeout: goal not reached in 60 s", BAD)
    crash = RunEvents("collision", end_t=3.5, contacts=((3.41, "uav2/rotor_fl", "obstacle_01"),
                                                         (3.45, "uav3/body", "ground")))
    assert crash.status_at(3.4)[0] == "flying"
    assert crash.status_at(3.42) == ("contact at 3.41 s: uav2/rotor_fl / obstacle_01", BAD)
    assert crash.status_at(3.5)[0].endswith("(+1 more)")
    m = {"status": "collision", "sim_time_s": 3.5, "time_to_goal_s": None, "end_reason": "contact",
         "contact_events": [{"t": 3.41, "a": "uav2/rotor_fl", "b": "obstacle_01"}]}
    assert RunEvents.from_metrics(m).status_at(3.42)[0] == "contact at 3.41 s: uav2/rotor_fl / obstacle_01"


def test_status_text_changes_during_the_video(model: mujoco.MjModel, log: RunLog) -> None:
    """Goal reached at t = 1.2 s of a 2 s clip: the text box is neutral before, green after, and the
    end hold shows the final status."""
    from swarm_mj.video.annotate import RunEvents

    events = RunEvents("reached", end_t=2.0, goal_t=1.2)
    spec = render.VideoSpec(fps=10, width=W, height=H, hold_s=0.5)
    frames = render.render_frames(render.Footage(model, log, spec, OVERLAY, text="test", events=events))
    assert len(frames) == 20 + 5
    box = frames[:, 2:10, 2:150].astype(int)  # inside the status box (top left)
    green_excess = (box[..., 1] - box[..., [0, 2]].max(axis=-1)).mean(axis=(1, 2))  # (F,)
    assert green_excess[13:].min() > green_excess[:12].max() + 15  # "flying" (t < 1.2 s), then "goal reached"
    assert np.array_equal(frames[-1], frames[-2])  # the hold repeats the last picture


def test_legend_strip_names_the_markers(model: mujoco.MjModel, log: RunLog) -> None:
    from swarm_mj.video.annotate import legend_items

    assert [label for _, label, _ in legend_items(OVERLAY)] == [
        "goal", "formation slot", "virtual target", "recent path", "shadow (below UAV)"]
    spec = render.VideoSpec(fps=2, width=W, height=H)
    plain, marked = render.render_frames(render.Footage(model, log, spec))[-1], render.render_frames(render.Footage(model, log, spec, OVERLAY))[-1]
    strip = np.abs(marked[-14:, :120].astype(int) - plain[-14:, :120]).max(axis=2)
    assert (strip > 40).mean() > 0.1  # the strip is there, bottom left
    gold = (marked[-14:, :20, 0] > 200) & (marked[-14:, :20, 1] > 160) & (marked[-14:, :20, 2] < 80)
    assert gold.sum() >= 4  # the goal's gold dot opens it


WALL_XML = XML.replace('<geom name="post"', '<geom name="wall" type="box" pos="3 -1.9 1.7" size="8 0.1 1.7" '
                                           'rgba=".6 .55 .5 1"/>\n    <geom name="post"')


def test_overview_climbs_when_an_obstacle_would_hide_the_swarm(log: RunLog) -> None:
    """A 3.4 m wall along the route on the overview's side hides UAVs from -40 deg; the planned
    camera climbs so that no UAV is hidden, and stays smooth."""
    from swarm_mj.video import camera

    wall = mujoco.MjModel.from_xml_string(WALL_XML)
    data = mujoco.MjData(wall)
    mujoco.mj_kinematics(wall, data)
    spec = render.VideoSpec(fps=FPS, width=W, height=H)
    fs = samples.frame_samples(log, FPS)
    pos = samples.interp_rows(log.pos[: log.count], fs)
    flat = camera.plan(wall, pos, "overview", FPS, W, H, lift=False)
    hidden_flat = [camera.hidden_fraction(wall, data, flat.eyes()[j], pos[j]) for j in range(0, len(pos), 5)]
    assert max(hidden_flat) > 0.3, "the test wall should hide UAVs from the usual overview"
    cam = render.plan_camera(wall, log, spec)
    hidden = [camera.hidden_fraction(wall, data, cam.eyes()[j], pos[j]) for j in range(0, len(pos), 5)]
    assert max(hidden) == 0.0
    assert cam.elevation.max() < -50.0
    assert np.abs(np.diff(cam.elevation)).max() < 3.0  # deg per frame: a smooth climb
    # without the wall the overview stays at its usual -40 deg
    assert np.all(render.plan_camera(mujoco.MjModel.from_xml_string(XML), log, spec).elevation == -40.0)


def test_area_camera_holds_every_point_in_the_picture(model: mujoco.MjModel) -> None:
    """compare.mp4's fixed camera: start, goal, paths and obstacles all inside the frame, and as
    close as that allows (one point near an edge)."""
    from swarm_mj.video import camera

    rng = np.random.default_rng(3)
    pts = np.vstack([[0, 0, 2], [40, 0, 2], rng.uniform([0, -6, 0], [40, 6, 6], (200, 3))])
    cam = camera.area_camera(model, pts, frames=5, width=480, height=480, heading_rad=0.0)
    assert len(cam) == 5 and np.ptp(cam.distance) == 0.0  # fixed
    eye = cam.eyes()[0]
    az, el = np.deg2rad(cam.azimuth[0]), np.deg2rad(cam.elevation[0])
    fwd = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.array([np.sin(az), -np.cos(az), 0.0])
    up = np.cross(right, fwd)
    rel = pts - eye
    depth = rel @ fwd
    tan_half = np.tan(np.deg2rad(model.vis.global_.fovy) / 2)
    u, v = (rel @ right) / depth / tan_half, (rel @ up) / depth / tan_half  # -1..1 inside the frame
    assert depth.min() > 0 and np.abs(u).max() <= 1.0 and np.abs(v).max() <= 1.0
    assert max(np.abs(u).max(), np.abs(v).max()) > 0.8  # not needlessly far away
