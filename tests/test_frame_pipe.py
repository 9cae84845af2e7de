"""The frame hand-over between the renderer and the annotate/encode thread: every frame arrives once,
in order, in one of the preallocated buffers; a failing consumer is reported to the producer (the same
exception), never a hang; a failing producer stops the consumer without it finishing the queue."""

from __future__ import annotations

import errno
import threading
import time

import numpy as np
import pytest

from swarm_mj.video.frame_pipe import FramePipe

SHAPE = (4, 6, 3)


def _within(seconds: float, fn) -> object:
    """fn() run in a thread; fails the test if it does not return (or raise) within `seconds`."""
    box: dict = {}

    def run() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:
            box["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"still waiting after {seconds} s"
    if "error" in box:
        raise box["error"]
    return box.get("value")


def test_frames_arrive_in_order_in_the_preallocated_buffers() -> None:
    seen: list[tuple[int, int, int]] = []

    def consume(buf: np.ndarray, key) -> None:
        time.sleep(0.002 * (key % 3))  # uneven consumer speed
        seen.append((key, int(buf[0, 0, 0]), id(buf)))

    with FramePipe(consume, SHAPE, slots=3) as pipe:
        ids = {id(b) for b in pipe._buffers}
        for j in range(50):
            buf = pipe.acquire()
            buf[:] = j % 256
            pipe.submit(buf, j)
    assert [k for k, _, _ in seen] == list(range(50))
    assert all(v == k % 256 for k, v, _ in seen)  # no buffer was overwritten before it was consumed
    assert {i for _, _, i in seen} <= ids and len({i for _, _, i in seen}) == 3


def test_a_failing_consumer_is_raised_in_the_producer_not_a_hang() -> None:
    def consume(buf: np.ndarray, key) -> None:
        if key == 5:
            raise OSError(errno.ENOSPC, "the video encoder (ffmpeg) failed: No space left on device")

    def produce() -> int:
        n = 0
        with FramePipe(consume, SHAPE, slots=2) as pipe:
            for j in range(1000):
                buf = pipe.acquire()
                pipe.submit(buf, j)
                n += 1
        return n

    with pytest.raises(OSError) as info:
        _within(10.0, produce)
    assert info.value.errno == errno.ENOSPC


def test_a_failure_after_the_last_submit_is_raised_by_close() -> None:
    def consume(buf: np.ndarray, key) -> None:
        raise ValueError("bad frame")

    def produce() -> None:
        with FramePipe(consume, SHAPE, slots=4) as pipe:
            pipe.submit(pipe.acquire(), 0)  # four free buffers: nothing waits before close()

    with pytest.raises(ValueError, match="bad frame"):
        _within(10.0, produce)


def test_a_failing_producer_stops_the_consumer_without_finishing_the_queue() -> None:
    done: list[int] = []
    gate = threading.Event()

    def consume(buf: np.ndarray, key) -> None:
        gate.wait(5.0)
        done.append(key)

    pipe = FramePipe(consume, SHAPE, slots=3)
    # the consumer holds frame 0 until the producer has begun to abort
    threading.Thread(target=lambda: (pipe._abandon.wait(5.0), gate.set()), daemon=True).start()
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="renderer broke"):
        with pipe:
            for j in range(3):
                pipe.submit(pipe.acquire(), j)
            raise RuntimeError("renderer broke")
    assert not pipe._thread.is_alive()
    assert len(done) <= 1  # at most the frame in hand, not the rest of the queue
    assert time.monotonic() - t0 < 3.0
