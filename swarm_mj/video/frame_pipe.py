"""Frames handed from a producer (the renderer) to a consumer thread (annotation + encoding), in order.

`FramePipe(consume, shape, slots)` preallocates `slots` frame buffers. The producer takes a free one
(`acquire`), fills it and passes it on (`submit(buf, key)`); a thread calls `consume(buf, key)` on each
in submission order and then frees the buffer for reuse. No frame is copied on the way. While the
producer renders frame j (OpenGL and the pipe write release the GIL) the thread finishes frame j - 1,
so rendering and the per-frame work after it run on both cores.

An exception in `consume` stops the thread; the producer's next `acquire`, `submit` or `close` raises
that same exception (an encoder's OSError stays an OSError), so a failing consumer never leaves the
producer waiting. `close()` waits for the last frame; leaving the `with` block on an exception drops
what is queued and stops the thread without waiting for it to finish those frames.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable, Hashable

import numpy as np

_POLL_S = 0.1  # s between checks of the consumer's health while waiting for a buffer
_STOP = object()


class FramePipe:
    def __init__(self, consume: Callable[[np.ndarray, Hashable], None], shape: tuple[int, ...], slots: int = 3,
                 name: str = "frame-consumer") -> None:
        if slots < 1:
            raise ValueError(f"slots must be >= 1, got {slots}")
        self._consume = consume
        self._buffers = [np.empty(shape, np.uint8) for _ in range(slots)]
        self._free: queue.Queue[int] = queue.Queue()
        for i in range(slots):
            self._free.put(i)
        self._full: queue.Queue = queue.Queue()
        self._index = {id(b): i for i, b in enumerate(self._buffers)}
        self._error: BaseException | None = None
        self._abandon = threading.Event()
        self.busy_s = 0.0  # s the consumer spent in `consume` (for the bench's split)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._full.get()
            if item is _STOP:
                return
            i, key = item
            if self._error is None and not self._abandon.is_set():
                t0 = time.perf_counter()
                try:
                    self._consume(self._buffers[i], key)
                except BaseException as exc:  # handed to the producer, which raises it
                    self._error = exc
                self.busy_s += time.perf_counter() - t0
            self._free.put(i)

    def _check(self) -> None:
        if self._error is not None:
            raise self._error
        if not self._thread.is_alive():
            raise RuntimeError("the frame consumer thread ended unexpectedly")

    def acquire(self) -> np.ndarray:
        """A free buffer (shape as given), waiting while all are in flight."""
        while True:
            self._check()
            try:
                return self._buffers[self._free.get(timeout=_POLL_S)]
            except queue.Empty:
                pass

    def submit(self, buf: np.ndarray, key: Hashable = None) -> None:
        """Queue `buf` (from `acquire`) for `consume(buf, key)`."""
        self._check()
        self._full.put((self._index[id(buf)], key))

    def close(self) -> None:
        """Wait until every submitted frame is consumed; raise the consumer's exception if it failed."""
        self._full.put(_STOP)
        while self._thread.is_alive():
            self._thread.join(timeout=_POLL_S)
        if self._error is not None:
            raise self._error

    def abort(self) -> None:
        """Drop the queued frames and stop the thread (it finishes the frame it is on)."""
        self._abandon.set()
        self._full.put(_STOP)
        self._thread.join(timeout=5.0)

    def __enter__(self) -> FramePipe:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
