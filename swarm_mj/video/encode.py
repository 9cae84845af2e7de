"""H.264 MP4 encoding with the ffmpeg binary that imageio-ffmpeg ships (no system ffmpeg needed).

The encoder is a child process fed raw RGB frames on its stdin. It is started in its own session,
so a Ctrl-C at the terminal (SIGINT to the foreground process group) reaches only swarm-mj, which
then ends the encoder itself; and it is told by the kernel to die with its parent
(PR_SET_PDEATHSIG), so even `kill -9` of swarm-mj never leaves an ffmpeg running. The file appears
only when complete: it is written under a temporary name, then renamed. Any failure of the encoder
is an `OSError` with ffmpeg's own last line (a full disk is errno ENOSPC).
"""

from __future__ import annotations

import ctypes
import errno
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterable
from pathlib import Path

import numpy as np

_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_F_SETPIPE_SZ = 1031  # linux/fcntl.h
# x264's speed preset. On the main job's 445 frames (640x480), encoded from raw RGB by this ffmpeg:
# veryfast at CRF 20 took 2.9 s of CPU for 1.04 MB at 40.3 dB PSNR; superfast at CRF 22 1.9 s for
# 1.69 MB at 40.7 dB - a third less CPU beside the renderer, the same picture (VideoSpec.crf is 22).
PRESET = "superfast"
THREADS = 0  # x264 threads; 0: x264 chooses


def _grow_pipe(stream, nbytes: int) -> None:
    """Let the pipe to ffmpeg hold a whole frame (up to the system's limit), so a write returns without
    waiting for ffmpeg to read; a no-op where that is not possible."""
    if not sys.platform.startswith("linux") or stream is None:
        return
    import fcntl

    try:
        limit = int(Path("/proc/sys/fs/pipe-max-size").read_text())
        fcntl.fcntl(stream.fileno(), _F_SETPIPE_SZ, min(max(nbytes, 65536), limit))
    except (OSError, ValueError):
        pass


def _die_with_parent(parent: int) -> None:  # runs in the child, between fork and exec
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


class Mp4Writer:
    """`with Mp4Writer(path, h, w, fps) as w: w.write(frame)`; on an exception the encoder is killed
    and nothing is left at `path` (nor its temporary file)."""

    def __init__(self, path: Path, height: int, width: int, fps: int, crf: int = 22, preset: str = PRESET,
                 threads: int = THREADS) -> None:
        import imageio_ffmpeg

        self.path = Path(path)
        self.shape = (height, width, 3)
        self.tmp = self.path.with_name(f".{self.path.stem}.partial{self.path.suffix or '.mp4'}")
        self.frames = 0
        command = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-v", "error",
                   "-f", "rawvideo", "-vcodec", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}",
                   "-r", str(fps), "-i", "-", "-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p",
                   "-crf", str(crf), "-preset", preset, "-threads", str(threads), "-y", str(self.tmp)]
        parent = os.getpid()
        self._proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.PIPE, start_new_session=True,
                                      preexec_fn=lambda: _die_with_parent(parent))
        _grow_pipe(self._proc.stdin, height * width * 3)
        self._stderr: list[bytes] = []
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()

    def _drain(self) -> None:  # ffmpeg's stderr, read as it comes so the pipe never fills
        assert self._proc.stderr is not None
        for line in self._proc.stderr:
            self._stderr.append(line)
            del self._stderr[:-20]

    def _failure(self) -> OSError:
        self._proc.wait()
        self._reader.join(timeout=5.0)
        text = b"".join(self._stderr).decode("utf-8", "replace")
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        last = lines[-1] if lines else f"exit status {self._proc.returncode}"
        code = errno.ENOSPC if "No space left on device" in text else errno.EIO
        return OSError(code, f"the video encoder (ffmpeg) failed: {last}", str(self.path))

    def write(self, frame: np.ndarray) -> None:
        if frame.shape != self.shape or frame.dtype != np.uint8:
            raise ValueError(f"frame {frame.shape} {frame.dtype}, expected {self.shape} uint8")
        assert self._proc.stdin is not None
        try:
            self._proc.stdin.write(np.ascontiguousarray(frame).data)
        except (BrokenPipeError, ValueError):
            raise self._failure() from None
        self.frames += 1

    def close(self) -> None:
        """Finish the file and move it into place."""
        assert self._proc.stdin is not None
        try:
            self._proc.stdin.close()
        except BrokenPipeError:
            pass
        if self._proc.wait() != 0:
            raise self._failure()
        self._reader.join(timeout=5.0)
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        """Kill the encoder and remove its temporary file."""
        if self._proc.poll() is None:
            self._proc.kill()
        try:
            if self._proc.stdin is not None:
                self._proc.stdin.close()
        except OSError:
            pass
        self._proc.wait()
        self.tmp.unlink(missing_ok=True)

    @property
    def pid(self) -> int:
        return self._proc.pid

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            try:
                self.close()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()


def write_mp4(out_path: Path, frames: Iterable[np.ndarray], height: int, width: int, fps: int, crf: int = 22) -> int:
    """Encode (H, W, 3) uint8 frames to an H.264 MP4; return the frame count.

    The file appears only when complete. Raises OSError when the encoder fails (ENOSPC: disk full).
    """
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with Mp4Writer(out_path, height, width, fps, crf) as writer:
        for frame in frames:
            writer.write(frame)
    return writer.frames


def check_encoder() -> None:
    """Refuse (InputError, before any flight) a video when the encoder cannot run: no ffmpeg binary
    (imageio-ffmpeg's, or IMAGEIO_FFMPEG_EXE), one that does not start, or one without libx264."""
    from swarm_mj.errors import InputError

    fix = "reinstall imageio-ffmpeg (pip install --force-reinstall imageio-ffmpeg) or set IMAGEIO_FFMPEG_EXE; " \
          "or run with --no-video"
    try:
        import imageio_ffmpeg

        exe = imageio_ffmpeg.get_ffmpeg_exe()
        r = subprocess.run([exe, "-hide_banner", "-encoders"], capture_output=True, text=True, timeout=30)
    except (ImportError, RuntimeError, OSError, subprocess.SubprocessError) as e:
        raise InputError(f"the MP4 encoder cannot run ({type(e).__name__}: {e}); {fix}") from None
    if r.returncode != 0 or "libx264" not in r.stdout:
        raise InputError(f"the MP4 encoder {exe} cannot encode H.264 (exit status {r.returncode}, "
                         f"{'no libx264' if r.returncode == 0 else (r.stderr.strip().splitlines() or [''])[-1]}); {fix}")
