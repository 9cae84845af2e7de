"""Replay rendering: a video of a finished run, from the qpos it logged.

The simulation loop never renders; it logs `qpos` at the log rate (RunLog). Afterwards each video
frame j, at time t0 + j / fps, takes qpos interpolated between the two nearest samples (quaternions
re-normalised), runs `mj_kinematics` + `mj_camlight`, renders off-screen with `mujoco.Renderer`
through a free camera planned from the whole log (`camera.py`: smoothed, so it never jitters; the
overview climbs where an obstacle would hide the swarm), adds the overlay markers (`overlays.py`),
the legend strip and the status line true at that frame (`annotate.py`), and streams the frame to
ffmpeg (`encode.py`: the ffmpeg binary that `imageio-ffmpeg` ships, so no system ffmpeg is needed).

Quality vs speed (640x480, llvmpipe on 2 CPU cores; numbers in `scripts/bench_render.py`): MuJoCo's
defaults (4096^2 shadow map, ground reflection, 4x MSAA) are far too slow for a CPU rasteriser.
`QUALITY_VIDEO` turns shadows, the reflection (it renders the scene twice) and MSAA off and draws
spheres and cylinders with fewer facets; the translucent ground discs under the UAVs (overlays) give
the height cue shadows would; see `RenderQuality`.

Two threads share the work of `render_video` (`stream_frames`): this one renders frame j (OpenGL
releases the GIL) while the other draws the legend and status line into frame j - 1 and writes it
to ffmpeg, which encodes in its own process. `FrameTimes` says where the time went.
"""

from __future__ import annotations

import os
import resource
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from swarm_mj.video import gl

gl.ensure_backend()  # before the first `import mujoco`, if nobody chose a backend yet

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from swarm_mj.video import camera  # noqa: E402
from swarm_mj.video.annotate import Legend, RunEvents, TextDrawer  # noqa: E402
from swarm_mj.video.camera import CameraPath  # noqa: E402
from swarm_mj.video.encode import Mp4Writer, write_mp4  # noqa: E402, F401 - the encoder (also for scripts: render.write_mp4)
from swarm_mj.errors import InputError  # noqa: E402
from swarm_mj.limits import VIDEO_FPS_MAX, VIDEO_FPS_MIN, VIDEO_MAX_HEIGHT_PX, VIDEO_MAX_WIDTH_PX, VIDEO_MIN_PX  # noqa
from swarm_mj.names import Camera, values  # noqa: E402
from swarm_mj.video.frame_pipe import FramePipe  # noqa: E402
from swarm_mj.loop.log import RunLog  # noqa: E402
from swarm_mj.video.overlays import OverlayData, add_overlays  # noqa: E402
from swarm_mj.video.samples import frame_count, frame_samples, interp_qpos, interp_rows, quat_slices  # noqa: E402

CAMERAS = values(Camera)
#: `render_video`'s default: render in this thread while another annotates and encodes (`stream_frames`).
PIPELINED = True


@dataclass(frozen=True)
class RenderQuality:
    """The rendering settings that trade picture quality for speed on a CPU rasteriser."""

    shadows: bool  # scene flag mjRND_SHADOW
    shadowsize: int  # model.vis.quality.shadowsize: shadow-map side, px (read when the context is made)
    reflections: bool  # scene flag mjRND_REFLECTION (reflective ground: renders the scene twice)
    offsamples: int  # model.vis.quality.offsamples: MSAA samples of the off-screen buffer
    skybox: bool = True  # scene flag mjRND_SKYBOX (cheap: one textured box)
    # model.vis.quality.numslices / numstacks: facets of the built-in spheres, cylinders and capsules
    # (read when the context is made). Each UAV is ~20 capsules, cylinders and ellipsoids, so on llvmpipe
    # their vertices are most of what a frame costs before rasterisation.
    numslices: int = 28
    numstacks: int = 16
    # Ground planes are drawn as a grid of quads, one per geom_size[2] (at most 200 x 200) - 160,000
    # lit vertices a frame for a 40 m ground at 0.1 m. This floor on the grid step (m; 0: the model's
    # own) is used while the context is made; a flat plane under directional lights looks the same.
    plane_grid_m: float = 0.0


#: MuJoCo's own defaults.
QUALITY_DEFAULT = RenderQuality(shadows=True, shadowsize=4096, reflections=True, offsamples=4)
#: What videos use: no shadow map (the overlay's ground discs give the height cue), no reflection, no
#: MSAA, 16 x 8 facets (MuJoCo's 28 x 16 and these look the same at 640x480; 12 x 6 shows corners),
#: a 1 m ground grid (the same pixels, within 1 of 255, as the world's 0.1 m).
QUALITY_VIDEO = RenderQuality(shadows=False, shadowsize=1024, reflections=False, offsamples=0, skybox=True,
                              numslices=16, numstacks=8, plane_grid_m=1.0)
#: Everything off: the fastest picture.
QUALITY_FAST = RenderQuality(shadows=False, shadowsize=1024, reflections=False, offsamples=0, skybox=False,
                             numslices=12, numstacks=6, plane_grid_m=1.0)


@dataclass(frozen=True)
class VideoSpec:
    """What video to write. Width and height must be even (H.264 with yuv420p)."""

    fps: int = 30
    width: int = 640  # px
    height: int = 480  # px
    camera: str = "overview"  # "overview" | "chase" | "top"
    quality: RenderQuality = field(default=QUALITY_VIDEO)
    crf: int = 22  # x264 constant rate factor: lower is better quality, bigger files (see encode.PRESET)
    smoothing_s: float = 0.7  # s, standard deviation of the camera path's Gaussian smoothing
    hold_s: float = 1.5  # s the last frame is held at the end, with the run's outcome in the status text

    @property
    def hold_frames(self) -> int:
        return int(round(self.hold_s * self.fps))

    def __post_init__(self) -> None:
        if self.camera not in CAMERAS:
            raise InputError(f"camera {self.camera!r} is not one of {', '.join(CAMERAS)}", key="camera")
        if not 0.0 <= self.hold_s <= 10.0:
            raise InputError(f"hold_s must be in 0..10 s, got {self.hold_s}", key="hold_s")
        if not VIDEO_FPS_MIN <= self.fps <= VIDEO_FPS_MAX:
            raise InputError(f"fps must be in {VIDEO_FPS_MIN}..{VIDEO_FPS_MAX}, got {self.fps}", key="fps")
        for name, hi in (("width", VIDEO_MAX_WIDTH_PX), ("height", VIDEO_MAX_HEIGHT_PX)):
            v = getattr(self, name)
            if v < VIDEO_MIN_PX or v > hi or v % 2:
                raise InputError(f"video {name} must be an even number of pixels in {VIDEO_MIN_PX}..{hi}, got {v}", key=name)


@dataclass(frozen=True)
class Footage:
    """What one video shows: the model replayed from the run's log, filmed as `spec` says, with the
    overlay's markers, the corner line's fixed `text` (e.g. "dense_gap | improved"), the status of each
    frame from `events` (with them, the last frame is held `spec.hold_s` with the final status) and,
    if given, a `camera_path` (at least one frame; frames past its end hold its last) in place of the
    planned camera. `iter_frames`, `render_frames`, `stream_frames` and `render_video` take one."""

    model: mujoco.MjModel
    log: RunLog
    spec: VideoSpec = field(default_factory=VideoSpec)
    overlay: OverlayData | None = None
    text: str = ""
    events: RunEvents | None = None
    camera_path: CameraPath | None = None


# ----------------------------------------------------------------------------------------------
# Camera planning (swarm_mj/video/camera.py)


def plan_camera(model: mujoco.MjModel, log: RunLog, spec: VideoSpec) -> CameraPath:
    """The free-camera path of `spec.camera` for every frame of the video of `log`."""
    fs = frame_samples(log, spec.fps)
    pos = interp_rows(log.pos[:log.samples], fs)  # (F, n, 3)
    return camera.plan(model, pos, spec.camera, spec.fps, spec.width, spec.height, spec.smoothing_s)


# ----------------------------------------------------------------------------------------------
# Rendering


def make_renderer(model: mujoco.MjModel, spec: VideoSpec) -> mujoco.Renderer:
    """A renderer with `spec.quality`; the model's vis settings (and its planes' grid step) are changed
    only while it is made."""
    q = spec.quality
    vis_g, vis_q = model.vis.global_, model.vis.quality
    saved = (vis_g.offwidth, vis_g.offheight, vis_q.offsamples, vis_q.shadowsize, vis_q.numslices, vis_q.numstacks)
    planes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    saved_grid = model.geom_size[planes, 2].copy()
    try:
        model.geom_size[planes, 2] = np.maximum(saved_grid, q.plane_grid_m)
        vis_g.offwidth = max(vis_g.offwidth, spec.width)
        vis_g.offheight = max(vis_g.offheight, spec.height)
        vis_q.offsamples = q.offsamples
        vis_q.shadowsize = q.shadowsize
        vis_q.numslices, vis_q.numstacks = q.numslices, q.numstacks
        renderer = mujoco.Renderer(model, height=spec.height, width=spec.width, max_geom=10000)
    except Exception as exc:  # GL context creation: say which backend failed and what to do
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        raise InputError(
            f"off-screen rendering is impossible: MUJOCO_GL={backend} failed ({type(exc).__name__}: {exc}); "
            f"{gl.HOW_TO_FIX}"
        ) from exc
    finally:
        vis_g.offwidth, vis_g.offheight, vis_q.offsamples, vis_q.shadowsize, vis_q.numslices, vis_q.numstacks = saved
        model.geom_size[planes, 2] = saved_grid
    flags = renderer.scene.flags
    flags[mujoco.mjtRndFlag.mjRND_SHADOW] = q.shadows
    flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = q.reflections
    flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = q.skybox
    return renderer


def video_frame_count(log: RunLog, spec: VideoSpec, events: RunEvents | None = None) -> int:
    """Frames `iter_frames` yields: the replay's, plus the end hold when the run's events are given."""
    f = frame_count(log, spec.fps)
    return f + (spec.hold_frames if events is not None and f else 0)


@dataclass
class FrameTimes:
    """Where a video's wall time went, s, added up over its frames (`render_video(..., times=)`).

    scene: qpos interpolation, kinematics, camera, `mjv_updateScene`; markers: the overlay geoms;
    render: OpenGL (`mjr_render` + read-back); annotate: legend strip and status line; encode: handing
    the frame to ffmpeg (the pipe write; ffmpeg's own CPU time is `encoder_cpu_s`). With the pipeline,
    annotate + encode run in a thread beside the others, so the parts add up to more than `wall`."""

    frames: int = 0
    wall: float = 0.0
    scene: float = 0.0
    markers: float = 0.0
    render: float = 0.0
    annotate: float = 0.0
    encode: float = 0.0
    encoder_cpu_s: float = 0.0  # ffmpeg's user + system CPU time
    process_cpu_s: float = 0.0  # this process's user + system CPU time (all threads, llvmpipe's included)

    def as_dict(self) -> dict[str, float]:
        return {k: (v if k == "frames" else round(v, 3)) for k, v in self.__dict__.items()}


class _Replay:
    """The frames of one video. `picture(j, buf)` renders frame j into buf (the end-hold frames repeat
    the last picture); `annotate(buf, j)` adds the legend strip and the status line of frame j.
    A context manager: the OpenGL context lives inside the `with` block."""

    def __init__(self, footage: Footage, times: FrameTimes | None = None) -> None:
        model, log, spec, overlay, events = footage.model, footage.log, footage.spec, footage.overlay, footage.events
        n = log.samples
        if n and (log.nq != model.nq or log.qpos.shape[1] != model.nq):
            raise ValueError(f"the log holds qpos of size {log.qpos.shape[1]} but the model has nq = {model.nq}")
        self.model, self.log, self.spec, self.overlay, self.text, self.events = (
            model, log, spec, overlay, footage.text, events)
        self.shape = (spec.height, spec.width, 3)
        self.total = video_frame_count(log, spec, events) if n else 0
        self.times = times if times is not None else FrameTimes()
        if not self.total:
            return
        self.fs = frame_samples(log, spec.fps)
        self.cams = footage.camera_path if footage.camera_path is not None else plan_camera(model, log, spec)
        self.quats = quat_slices(model)
        self.qpos = log.qpos[:n]
        self.data = mujoco.MjData(model)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.option = mujoco.MjvOption()
        self.draw_text = TextDrawer(spec.height)
        self.legend = Legend(overlay, spec.width, spec.height, log.n_uav)
        self.last = np.empty(self.shape, np.uint8)  # the last replayed picture, for the end hold
        self.end_t = max(float(log.t[n - 1]), events.end_t) if events is not None else 0.0
        self._renderer: mujoco.Renderer | None = None

    def __enter__(self) -> "_Replay":
        if self.total:
            self._renderer = make_renderer(self.model, self.spec)
        return self

    def __exit__(self, *exc) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def picture(self, j: int, buf: np.ndarray) -> None:
        fs, times = self.fs, self.times
        if j >= len(fs.times):  # the end hold
            buf[:] = self.last
            return
        t0 = time.perf_counter()
        renderer = self._renderer
        assert renderer is not None, "picture() outside the with block"
        interp_qpos(self.qpos, int(fs.lo[j]), float(fs.w[j]), self.quats, self.data.qpos)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self.cams.apply(self.cam, j)
        renderer.update_scene(self.data, camera=self.cam, scene_option=self.option)
        t1 = time.perf_counter()
        if self.overlay is not None:
            add_overlays(renderer.scene, self.log, int(fs.nearest[j]), self.overlay)
        t2 = time.perf_counter()
        renderer.render(out=buf)
        if j == len(fs.times) - 1:
            self.last[:] = buf
        t3 = time.perf_counter()
        times.scene += t1 - t0
        times.markers += t2 - t1
        times.render += t3 - t2

    def annotate(self, buf: np.ndarray, j: int) -> None:
        t0 = time.perf_counter()
        self.legend(buf)
        t = float(self.fs.times[j]) if j < len(self.fs.times) else self.end_t
        parts = [f"t = {t - self.fs.times[0]:5.1f} s"] + ([self.text] if self.text else [])
        kind = "neutral"
        if self.events is not None:
            status, kind = self.events.status_at(t)
            parts.append(status)
        self.draw_text(buf, " | ".join(parts), kind)
        self.times.annotate += time.perf_counter() - t0


def _progress(frames: range, progress: bool):
    if not progress:
        return frames
    from tqdm import tqdm

    return tqdm(frames, desc="video", unit="frame")


def iter_frames(footage: Footage, out: np.ndarray | None = None, progress: bool = False) -> Iterator[np.ndarray]:
    """Yield the frames of `footage`'s video, (H, W, 3) uint8 each, in order.

    The corner line is "t = ... s | `text` | status", the status true at that frame (`events`:
    flying, goal reached at t, contact at t, ...). A legend strip names the overlay's markers.
    `out` None or (H, W, 3): every frame is rendered into that one buffer (allocated here if None);
    consume it (encode or copy) before asking for the next. `out` (F, H, W, 3): frame j goes to out[j].
    """
    replay = _Replay(footage)
    if not replay.total:
        return
    shape, total = replay.shape, replay.total
    if out is None:
        out = np.empty(shape, np.uint8)
    if out.shape not in (shape, (total, *shape)) or out.dtype != np.uint8:
        raise ValueError(f"out must be uint8 of shape {shape} or {(total, *shape)}, got {out.shape}")
    per_frame = out.ndim == 4
    with replay:
        for j in _progress(range(total), progress):
            buf = out[j] if per_frame else out
            replay.picture(j, buf)
            replay.annotate(buf, j)
            yield buf


def render_frames(footage: Footage, progress: bool = False) -> np.ndarray:
    """All frames of `footage`'s video in one preallocated (F, H, W, 3) uint8 array (short clips only)."""
    spec = footage.spec
    frames = np.empty((video_frame_count(footage.log, spec, footage.events), spec.height, spec.width, 3), np.uint8)
    for _ in iter_frames(footage, out=frames, progress=progress):
        pass
    return frames


def stream_frames(sink: Callable[[np.ndarray], None], footage: Footage, progress: bool = False,
                  times: FrameTimes | None = None, pipelined: bool = True) -> int:
    """Call `sink(frame)` on every frame `iter_frames` would yield, in order; return the count.

    `pipelined`: this thread renders frame j while a second one (`frame_pipe.FramePipe`) draws the
    legend and status line of frame j - 1 and hands it to `sink`; the frames are the same as
    `iter_frames`'. An exception in `sink` is raised here. `times` adds up where the time went.
    """
    replay = _Replay(footage, times)
    times = replay.times
    t0, c0 = time.perf_counter(), _cpu_s()

    def finish(buf: np.ndarray, j: int) -> None:
        replay.annotate(buf, j)
        t = time.perf_counter()
        sink(buf)
        times.encode += time.perf_counter() - t

    with replay:
        if pipelined:
            with FramePipe(finish, replay.shape, slots=3, name="video-annotate-encode") as pipe:
                for j in _progress(range(replay.total), progress):
                    buf = pipe.acquire()
                    replay.picture(j, buf)
                    pipe.submit(buf, j)
        else:
            buf = np.empty(replay.shape, np.uint8)
            for j in _progress(range(replay.total), progress):
                replay.picture(j, buf)
                finish(buf, j)
    times.frames += replay.total
    times.wall += time.perf_counter() - t0
    times.process_cpu_s += _cpu_s() - c0
    return replay.total


def _cpu_s(who: int = resource.RUSAGE_SELF) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def render_video(footage: Footage, out_path: Path, progress: bool = False, times: FrameTimes | None = None,
                 pipelined: bool | None = None) -> int:
    """Replay `footage`'s log into an H.264 MP4 at `out_path`; return the number of frames written.

    Frames: round((t[-1] - t[0]) * fps), plus `spec.hold_s` of end hold when `events` are given.
    The corner line: the time, `text`, the status at each frame (from `events`). The file appears only when
    complete (written under a temporary name, then renamed). Raises InputError if off-screen
    rendering is impossible. Rendering, annotation and encoding overlap (`stream_frames`);
    `times` (a FrameTimes) gets the split. `pipelined` None: `PIPELINED`.
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    times = times if times is not None else FrameTimes()
    c0 = _cpu_s(resource.RUSAGE_CHILDREN)
    spec = footage.spec
    with Mp4Writer(out_path, spec.height, spec.width, spec.fps, spec.crf) as writer:
        stream_frames(writer.write, footage, progress, times, PIPELINED if pipelined is None else pipelined)
    times.encoder_cpu_s += _cpu_s(resource.RUSAGE_CHILDREN) - c0  # ffmpeg, reaped by close()
    return writer.frames
