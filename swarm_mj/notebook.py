"""A run in a notebook: its video, frames and plots shown inline through mediapy (`Run.show`,
`Run.show_frames`, `Run.show_plots`).

The video is the run folder's video.mp4 shown as it was encoded (no second encoding); frames are
read back from it with imageio-ffmpeg's reader (mediapy's own reader passes an option ffmpeg 7
refuses). Outside a notebook mediapy prints nothing useful: pass `return_html=True` for the HTML.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_mj.errors import InputError


def _video(out_dir: Path) -> Path:
    path = Path(out_dir) / "video.mp4"
    if not path.is_file():
        raise InputError(f"{path} does not exist (write the run with video=True)")
    return path


def show_video(out_dir: Path, title: str | None = None, return_html: bool = False) -> str | None:
    import imageio_ffmpeg
    import mediapy

    path = _video(out_dir)
    reader = imageio_ffmpeg.read_frames(str(path))
    w, h = next(reader)["size"]
    reader.close()
    html = mediapy.html_from_compressed_video(path.read_bytes(), w, h, title=title)
    if return_html:
        return html
    from IPython.display import HTML, display  # mediapy's own dependency

    display(HTML(html))
    return None


def frames_at(out_dir: Path, times_s, fps: float) -> np.ndarray:
    """(k, h, w, 3) uint8: the video's frames nearest to `times_s` [s] (the last frame for later times)."""
    import imageio_ffmpeg

    want = np.maximum(np.rint(np.asarray(times_s, float) * fps).astype(int), 0)
    reader = imageio_ffmpeg.read_frames(str(_video(out_dir)))
    w, h = next(reader)["size"]
    picked: dict[int, np.ndarray] = {}
    last = None
    for i, raw in enumerate(reader):
        last = np.frombuffer(raw, np.uint8).reshape(h, w, 3)
        if i in want:
            picked[i] = last
        if len(picked) == len(set(want.tolist())):
            break
    reader.close()
    if last is None:
        raise InputError(f"{out_dir}/video.mp4 holds no frames")
    return np.stack([picked.get(int(k), last) for k in want])


def show_frames(out_dir: Path, times_s, fps: float, return_html: bool = False, **kwargs) -> str | None:
    import mediapy

    frames = frames_at(out_dir, times_s, fps)
    return mediapy.show_images(list(frames), [f"t = {t:g} s" for t in times_s], return_html=return_html, **kwargs)


def show_plots(out_dir: Path, names=None, return_html: bool = False, **kwargs) -> str | None:
    import mediapy

    from swarm_mj.plot.plots import PLOT_NAMES

    paths = [Path(out_dir) / n for n in (names or PLOT_NAMES)]
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise InputError(f"{out_dir} has no {', '.join(missing)} (write the run with plots=True)")
    images = {p.stem: mediapy.read_image(p)[..., :3] for p in paths}
    return mediapy.show_images(images, return_html=return_html, **kwargs)
