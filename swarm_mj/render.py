"""Replay rendering: a video of a finished run, from the qpos it logged.

The simulation loop never renders; it logs `qpos` at the log rate (RunLog). Afterwards each video
frame j, at time t0 + j / fps, takes qpos interpolated between the two nearest samples (quaternions
re-normalised), runs `mj_kinematics` + `mj_camlight`, renders off-screen with `mujoco.Renderer`
through a free camera planned from the whole log (smoothed, so it never jitters), adds the overlay
markers (`overlays.py`) and a text line, and streams the frame to ffmpeg (`encode.py`: the ffmpeg binary that `imageio-ffmpeg` ships, so
no system ffmpeg is needed).

Quality vs speed (640x480, llvmpipe on 2 CPU cores; numbers in `scripts/bench_render.py`): MuJoCo's
defaults (4096^2 shadow map, ground reflection, 4x MSAA) are far too slow for a CPU rasteriser.
`QUALITY_VIDEO` keeps the shadows (they show height above the ground, which matters for a swarm
of flying bodies) from a smaller 1024^2 map, drops the reflection (it renders the scene twice for
a mirror effect nobody needs) and uses 2x MSAA (thin rotor arms and trails stay smooth); see
`RenderQuality`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from swarm_mj import gl

gl.ensure_backend()  # before the first `import mujoco`, if nobody chose a backend yet

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from swarm_mj.encode import write_mp4  # noqa: E402 - the encoder (also for scripts: render.write_mp4)
from swarm_mj.errors import InputError  # noqa: E402
from swarm_mj.log import RunLog  # noqa: E402
from swarm_mj.overlays import OverlayData, add_overlays  # noqa: E402

CAMERAS = ("overview", "chase", "top")


@dataclass(frozen=True)
class RenderQuality:
    """The rendering settings that trade picture quality for speed on a CPU rasteriser."""

    shadows: bool  # scene flag mjRND_SHADOW
    shadowsize: int  # model.vis.quality.shadowsize: shadow-map side, px (read when the context is made)
    reflections: bool  # scene flag mjRND_REFLECTION (reflective ground: renders the scene twice)
    offsamples: int  # model.vis.quality.offsamples: MSAA samples of the off-screen buffer
    skybox: bool = True  # scene flag mjRND_SKYBOX (cheap: one textured box)


#: MuJoCo's own defaults.
QUALITY_DEFAULT = RenderQuality(shadows=True, shadowsize=4096, reflections=True, offsamples=4)
#: What videos use: shadows from a smaller map, no reflection, 2x MSAA.
QUALITY_VIDEO = RenderQuality(shadows=False, shadowsize=1024, reflections=False, offsamples=0, skybox=True)
#: Everything off: the fastest picture.
QUALITY_FAST = RenderQuality(shadows=False, shadowsize=1024, reflections=False, offsamples=0, skybox=False)


@dataclass(frozen=True)
class VideoSpec:
    """What video to write. Width and height must be even (H.264 with yuv420p)."""

    fps: int = 30
    width: int = 640  # px
    height: int = 480  # px
    camera: str = "overview"  # "overview" | "chase" | "top"
    quality: RenderQuality = field(default=QUALITY_VIDEO)
    crf: int = 20  # x264 constant rate factor: lower is better quality, bigger files
    smoothing_s: float = 0.7  # s, standard deviation of the camera path's Gaussian smoothing

    def __post_init__(self) -> None:
        if self.camera not in CAMERAS:
            raise InputError(f"camera {self.camera!r} is not one of {', '.join(CAMERAS)}", key="camera")
        if not 1 <= self.fps <= 240:
            raise InputError(f"fps must be in 1..240, got {self.fps}", key="fps")
        for name in ("width", "height"):
            v = getattr(self, name)
            if v < 16 or v > 4096 or v % 2:
                raise InputError(f"video {name} must be an even number of pixels in 16..4096, got {v}", key=name)


# ----------------------------------------------------------------------------------------------
# Sampling the log at frame times


def _n_samples(log: RunLog) -> int:
    return int(log.count) if log.count > 0 else len(log.t)


def frame_count(log: RunLog, fps: int) -> int:
    """Frames in the video of `log`: round((t[-1] - t[0]) * fps), at least 1 if there is a sample."""
    n = _n_samples(log)
    if n == 0:
        return 0
    duration = float(log.t[n - 1] - log.t[0])
    return max(1, int(round(duration * fps)))


@dataclass(frozen=True)
class _FrameSamples:
    times: np.ndarray  # (F,) s
    lo: np.ndarray  # (F,) int, sample at or before each frame time
    w: np.ndarray  # (F,) weight of sample lo + 1
    nearest: np.ndarray  # (F,) int, nearest sample (for overlays)


def _frame_samples(log: RunLog, fps: int) -> _FrameSamples:
    n = _n_samples(log)
    t = log.t[:n]
    f = frame_count(log, fps)
    times = t[0] + np.arange(f) / fps
    if n == 1:
        zeros = np.zeros(f, dtype=int)
        return _FrameSamples(times, zeros, np.zeros(f), zeros)
    lo = np.clip(np.searchsorted(t, times, side="right") - 1, 0, n - 2)
    span = np.maximum(t[lo + 1] - t[lo], 1e-12)
    w = np.clip((times - t[lo]) / span, 0.0, 1.0)
    nearest = lo + (w >= 0.5)
    return _FrameSamples(times, lo, w, nearest)


def _quat_slices(model: mujoco.MjModel) -> list[slice]:
    """qpos slices that hold unit quaternions (free and ball joints)."""
    out = []
    for j in range(model.njnt):
        adr = int(model.jnt_qposadr[j])
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            out.append(slice(adr + 3, adr + 7))
        elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            out.append(slice(adr, adr + 4))
    return out


def _interp_qpos(qpos: np.ndarray, lo: int, w: float, quats: list[slice], out: np.ndarray) -> None:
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


def _interp_rows(x: np.ndarray, fs: _FrameSamples) -> np.ndarray:
    """x (T, ...) sampled at frame times: (F, ...)."""
    if len(x) == 1:
        return np.repeat(x[:1], len(fs.times), axis=0)
    w = fs.w.reshape((-1,) + (1,) * (x.ndim - 1))
    return (1.0 - w) * x[fs.lo] + w * x[np.minimum(fs.lo + 1, len(x) - 1)]


# ----------------------------------------------------------------------------------------------
# Camera planning: free cameras computed from the whole log, smoothed over time


@dataclass(frozen=True)
class CameraPath:
    """A free camera per frame: lookat (F, 3) m, distance (F,) m, azimuth and elevation (F,) deg."""

    lookat: np.ndarray
    distance: np.ndarray
    azimuth: np.ndarray
    elevation: np.ndarray


def _smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Zero-phase Gaussian smoothing along axis 0, edges held (x: (F,) or (F, k))."""
    if sigma_frames < 0.5 or len(x) < 3:
        return x.copy()
    half = int(np.ceil(3 * sigma_frames))
    kern = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_frames) ** 2)
    kern /= kern.sum()
    x2 = x.reshape(len(x), -1)
    padded = np.concatenate([np.repeat(x2[:1], half, 0), x2, np.repeat(x2[-1:], half, 0)])
    out = np.stack([np.convolve(padded[:, c], kern, mode="valid") for c in range(x2.shape[1])], axis=1)
    return out.reshape(x.shape)


def _headings(p: np.ndarray, fps: int, default: float) -> np.ndarray:
    """Direction of travel (rad, unwrapped) of positions p (F, 3), held where the motion is slow."""
    f = len(p)
    lag = max(1, int(round(0.5 * fps)))
    d = p[np.minimum(np.arange(f) + lag, f - 1)] - p[np.maximum(np.arange(f) - lag, 0)]
    speed = np.linalg.norm(d[:, :2], axis=1) / (2 * lag / fps)
    raw = np.arctan2(d[:, 1], d[:, 0])
    out = np.empty(f)
    last = default
    valid = np.flatnonzero(speed > 0.2)
    if len(valid):
        last = raw[valid[0]]
    for j in range(f):
        if speed[j] > 0.2:
            # unwrap relative to the previous heading
            last = last + (raw[j] - last + np.pi) % (2 * np.pi) - np.pi
        out[j] = last
    return out


def plan_camera(model: mujoco.MjModel, log: RunLog, spec: VideoSpec) -> CameraPath:
    """The free-camera path of `spec.camera` for every frame of the video of `log`."""
    fs = _frame_samples(log, spec.fps)
    n = _n_samples(log)
    pos = _interp_rows(log.pos[:n], fs)  # (F, n, 3)
    f = len(fs.times)
    sigma = spec.smoothing_s * spec.fps
    centroid = pos.mean(axis=1)  # (F, 3)
    spread = np.linalg.norm(pos - centroid[:, None, :], axis=2).max(axis=1)  # (F,) m

    # The whole run's direction of travel sets the overview and top azimuth (fixed: no swinging).
    travel = centroid[-1] - centroid[0]
    run_heading = float(np.arctan2(travel[1], travel[0])) if np.linalg.norm(travel[:2]) > 0.5 else np.pi / 2

    half_v = np.deg2rad(model.vis.global_.fovy) / 2
    half_h = np.arctan(np.tan(half_v) * spec.width / spec.height)
    half = min(half_v, half_h)

    if spec.camera == "overview":
        radius = _smooth(spread, sigma) + 3.0
        lookat = _smooth(centroid, sigma)
        distance = np.maximum(radius / np.sin(half), 8.0)
        azimuth = np.full(f, np.rad2deg(run_heading) + 35.0)
        elevation = np.full(f, -40.0)
    elif spec.camera == "top":
        radius = _smooth(spread, sigma) + 3.0
        lookat = _smooth(centroid, sigma)
        distance = np.maximum(radius / np.tan(half), 16.0)
        azimuth = np.full(f, np.rad2deg(run_heading))
        elevation = np.full(f, -89.9)
    else:  # chase: behind and above the leader, looking along the formation heading
        leader = pos[:, 0, :]
        heading = _smooth(_headings(_smooth(centroid, sigma), spec.fps, run_heading), sigma)
        ahead = np.stack([np.cos(heading), np.sin(heading), np.zeros(f)], axis=1)
        lookat = _smooth(leader, 0.5 * sigma) + 2.0 * ahead
        distance = np.maximum(_smooth(spread, sigma) * 2.5, 7.0)
        azimuth = np.rad2deg(heading)
        elevation = np.full(f, -22.0)
    return CameraPath(lookat, distance, azimuth, elevation)


# ----------------------------------------------------------------------------------------------
# Text line


def _load_font(size: int):  # -> PIL.ImageFont.FreeTypeFont | ImageFont
    from PIL import ImageFont

    for name in ("DejaVuSans.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"):
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            pass
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


class _TextDrawer:
    """Draws one line of white text on a darkened box in the top-left corner of a frame, in place."""

    def __init__(self, height: int) -> None:
        from PIL import Image, ImageDraw

        self.Image, self.ImageDraw = Image, ImageDraw
        self.size = max(10, height // 28)
        self.font = _load_font(self.size)
        self.pad = max(3, self.size // 3)

    def __call__(self, frame: np.ndarray, line: str) -> None:
        h, w = frame.shape[:2]
        left, top, right, bottom = self.font.getbbox(line)
        bw = min(w, int(right) + 2 * self.pad)
        bh = min(h, int(bottom) + 2 * self.pad)
        region = frame[:bh, :bw]
        region //= 3  # darken behind the text so it reads on sky and ground alike
        img = self.Image.fromarray(region)
        self.ImageDraw.Draw(img).text((self.pad, self.pad), line, font=self.font, fill=(255, 255, 255))
        region[:] = np.asarray(img)


# ----------------------------------------------------------------------------------------------
# Rendering


def _make_renderer(model: mujoco.MjModel, spec: VideoSpec) -> mujoco.Renderer:
    """A renderer with `spec.quality`; the model's vis settings are changed only while it is made."""
    q = spec.quality
    vis_g, vis_q = model.vis.global_, model.vis.quality
    saved = (vis_g.offwidth, vis_g.offheight, vis_q.offsamples, vis_q.shadowsize)
    try:
        vis_g.offwidth = max(vis_g.offwidth, spec.width)
        vis_g.offheight = max(vis_g.offheight, spec.height)
        vis_q.offsamples = q.offsamples
        vis_q.shadowsize = q.shadowsize
        renderer = mujoco.Renderer(model, height=spec.height, width=spec.width, max_geom=10000)
    except Exception as exc:  # GL context creation: say which backend failed and what to do
        backend = os.environ.get("MUJOCO_GL", "(unset)")
        raise InputError(
            f"off-screen rendering is impossible: MUJOCO_GL={backend} failed ({type(exc).__name__}: {exc}); "
            f"{gl.HOW_TO_FIX}"
        ) from exc
    finally:
        vis_g.offwidth, vis_g.offheight, vis_q.offsamples, vis_q.shadowsize = saved
    flags = renderer.scene.flags
    flags[mujoco.mjtRndFlag.mjRND_SHADOW] = q.shadows
    flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = q.reflections
    flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = q.skybox
    return renderer


def iter_frames(
    model: mujoco.MjModel,
    log: RunLog,
    spec: VideoSpec,
    overlay: OverlayData | None = None,
    text: str = "",
    progress: bool = False,
    out: np.ndarray | None = None,
) -> Iterator[np.ndarray]:
    """Yield the video's frames, (H, W, 3) uint8 each, in order.

    `out` None or (H, W, 3): every frame is rendered into that one buffer (allocated here if None);
    consume it (encode or copy) before asking for the next. `out` (F, H, W, 3): frame j goes to out[j].
    """
    n = _n_samples(log)
    if n == 0:
        return
    if log.nq != model.nq or log.qpos.shape[1] != model.nq:
        raise ValueError(f"the log holds qpos of size {log.qpos.shape[1]} but the model has nq = {model.nq}")
    fs = _frame_samples(log, spec.fps)
    cams = plan_camera(model, log, spec)
    quats = _quat_slices(model)
    qpos = log.qpos[:n]
    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    option = mujoco.MjvOption()
    shape = (spec.height, spec.width, 3)
    if out is None:
        out = np.empty(shape, np.uint8)
    if out.shape not in (shape, (len(fs.times), *shape)) or out.dtype != np.uint8:
        raise ValueError(f"out must be uint8 of shape {shape} or {(len(fs.times), *shape)}, got {out.shape}")
    per_frame = out.ndim == 4
    draw_text = _TextDrawer(spec.height)
    frames = range(len(fs.times))
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, desc="video", unit="frame")
    with _make_renderer(model, spec) as renderer:
        for j in frames:
            _interp_qpos(qpos, int(fs.lo[j]), float(fs.w[j]), quats, data.qpos)
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            cam.lookat[:] = cams.lookat[j]
            cam.distance = float(cams.distance[j])
            cam.azimuth = float(cams.azimuth[j])
            cam.elevation = float(cams.elevation[j])
            buf = out[j] if per_frame else out
            renderer.update_scene(data, camera=cam, scene_option=option)
            if overlay is not None:
                add_overlays(renderer.scene, log, int(fs.nearest[j]), overlay)
            renderer.render(out=buf)
            line = f"t = {fs.times[j] - fs.times[0]:5.1f} s"
            draw_text(buf, f"{line} | {text}" if text else line)
            yield buf


def render_frames(
    model: mujoco.MjModel,
    log: RunLog,
    spec: VideoSpec,
    overlay: OverlayData | None = None,
    text: str = "",
    progress: bool = False,
) -> np.ndarray:
    """All frames of the video of `log` in one preallocated (F, H, W, 3) uint8 array (short clips only)."""
    frames = np.empty((frame_count(log, spec.fps), spec.height, spec.width, 3), np.uint8)
    for _ in iter_frames(model, log, spec, overlay, text, progress, out=frames):
        pass
    return frames


def render_video(
    model: mujoco.MjModel,
    log: RunLog,
    out_path: Path,
    spec: VideoSpec = VideoSpec(),
    overlay: OverlayData | None = None,
    text: str = "",
    progress: bool = False,
) -> int:
    """Replay `log` into an H.264 MP4 at `out_path`; return the number of frames written.

    Frames: round((t[-1] - t[0]) * fps). `text` is the fixed part of the corner line (e.g.
    "improved | reached"); the time is prepended. The file appears only when complete (written
    under a temporary name, then renamed). Raises InputError if off-screen rendering is impossible.
    """
    return write_mp4(out_path, iter_frames(model, log, spec, overlay, text, progress), spec.height, spec.width,
                     spec.fps, spec.crf)
