"""ClipSource: a recorded clip played to on_frame callbacks as a camera would deliver it."""
from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from sketchrig_nb.video.clip_source import ClipSource


def clip(frames=10, width=64, height=48):
    """Frames whose first pixel holds their index, BGR uint8."""
    video = np.zeros((frames, height, width, 3), np.uint8)
    video[:, 0, 0, 0] = np.arange(frames)
    return video


def test_every_frame_goes_to_every_callback_in_order_when_not_in_real_time():
    source = ClipSource(clip(), fps=25)
    seen, second = [], []
    source.on_frame(lambda image, frame_id, captured: seen.append((int(image[0, 0, 0]), frame_id, captured)))
    source.on_frame(lambda image, frame_id, captured: second.append(frame_id))
    source.run(realtime=False)
    assert seen == [(k, k, k / 25) for k in range(10)] and second == list(range(10))
    assert source.frames_sent == 10 and source.frames_dropped == 0 and not source.running
    assert source.status.startswith("Finished: 10 frame(s) delivered, 0 dropped")
    assert source.latency_median is not None and source.latency_p95 >= source.latency_median


def test_frames_are_scaled_to_the_size_asked_for_and_are_read_only_to_callbacks():
    source = ClipSource(clip(3), size=(32, 24))
    shapes = []

    def look(image, frame_id, captured):
        shapes.append(image.shape)
        with pytest.raises(ValueError):
            image[0, 0, 0] = 1

    source.on_frame(look)
    source.run(realtime=False)
    assert shapes == [(24, 32, 3)] * 3 and source.size == (32, 24)


def test_in_real_time_a_slow_callback_drops_frames_and_never_queues_them():
    source = ClipSource(clip(20), fps=50)
    ids = []

    def slow(image, frame_id, captured):
        ids.append(frame_id)
        time.sleep(0.05)  # 2.5 frame intervals

    source.on_frame(slow)
    start = time.perf_counter()
    source.run()
    elapsed = time.perf_counter() - start
    assert ids == sorted(ids) and ids[0] == 0
    assert source.frames_sent == len(ids) < 20 and source.frames_sent + source.frames_dropped == 20
    assert np.diff(ids).min() >= 2                     # the latest frame due, never the backlog
    assert elapsed < 20 / 50 + 0.15                    # it kept the clip's time
    assert "dropped" in source.status


def test_a_callback_that_raises_stops_the_clip_and_says_where():
    source = ClipSource(clip(5))

    def broken(image, frame_id, captured):
        if frame_id == 2:
            raise RuntimeError("no face")

    source.on_frame(broken)
    with pytest.raises(RuntimeError, match="no face"):
        source.run(realtime=False)
    assert not source.running and source.status == "Stopped at frame 2: the frame callback raised RuntimeError: no face"


def test_start_plays_on_the_event_loop_and_stop_leaves_nothing_scheduled():
    source = ClipSource(clip(50), fps=100)
    ids = []
    source.on_frame(lambda image, frame_id, captured: ids.append(frame_id))

    async def play():
        source.start()
        await asyncio.sleep(0.12)
        source.stop()
        count = len(ids)
        await asyncio.sleep(0.1)
        return count

    count = asyncio.run(play())
    assert 3 <= count < 50 and len(ids) == count and source._handle is None
    assert source.status.startswith(f"Stopped after {count} frame(s) delivered")


def test_start_outside_an_event_loop_says_to_call_run():
    with pytest.raises(ValueError, match="call run"):
        ClipSource(clip(3)).start()


@pytest.mark.parametrize("size, expected", [((0, 10), "width must be a whole number in 1.."),
                                            ("big", "size must be \\(width, height\\)")])
def test_bad_sizes_are_refused(size, expected):
    with pytest.raises(ValueError, match=expected):
        ClipSource(clip(3), size=size)
