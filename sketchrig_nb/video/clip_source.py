"""A recorded clip played as a camera: its frames go to ``on_frame`` callbacks at the clip's rate.

A notebook run by nbval, a test or a benchmark has no browser and no
camera; :class:`ClipSource` stands in for :class:`~sketchrig_nb.widgets.Webcam`
with the same callbacks and figures. In real time it behaves like a camera
behind a busy kernel: a frame whose time passed while a callback ran is
dropped (counted), never queued, and the next one delivered is the latest
due. ``realtime=False`` delivers every frame, as fast as the callbacks take
them (reproducible results).
"""
from __future__ import annotations

import asyncio
import math
import time

import cv2
import numpy as np

from .._timers import cancel_timer
from .._validation import InputError, as_whole
from .frames import FrameCallbacks, latency_phrase, latency_summary
from .reading import read_video

__all__ = ["ClipSource"]


class ClipSource(FrameCallbacks):
    """Frames of a clip delivered to ``on_frame`` callbacks, as a camera would deliver them.

    Parameters
    ----------
    clip : str, Path, Video or (F, H, W, 3) uint8 array
        Anything :func:`~sketchrig_nb.video.read_video` reads (arrays are BGR).
    fps : float, optional
        Frames per second; the clip's own rate by default.
    size : (int, int), optional
        (width, height) in pixels to scale every frame to, as the page
        scales camera frames (320x240 by default there); the clip's size by default.
    max_frames : int, optional
        Play at most this many frames.

    Attributes
    ----------
    status : str
        A sentence saying what the source did last.
    running : bool
        True while frames are being delivered.
    frames_sent, frames_dropped : int
        Frames delivered, and frames skipped because a callback was still busy (real time only).
    latency_median, latency_p95 : float or None
        Milliseconds from a frame's due time to its callbacks' return.
    """

    def __init__(self, clip, fps: float | None = None, size=None, max_frames: int | None = None):
        self._init_callbacks()
        video = read_video(clip, fps=fps, max_frames=max_frames)
        frames = video.frames
        if size is not None:
            width, height = _size(size)
            frames = np.stack([cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA) for frame in frames])
        self.frames, self.fps = frames, float(video.fps)
        self.running = False
        self.status = f"Clip of {len(frames)} frames at {self.fps:g} fps, ready: call run() or start()."
        self.frames_sent = self.frames_dropped = 0
        self._latencies: list = []
        self._next = 0
        self._start = None
        self._realtime = True
        self._handle = None  # (asyncio handle, loop) of the next frame, while playing on a loop

    @property
    def latency_median(self) -> float | None:
        return latency_summary(self._latencies)[0]

    @property
    def latency_p95(self) -> float | None:
        return latency_summary(self._latencies)[1]

    @property
    def size(self) -> tuple:
        """(width, height) of the frames delivered, in pixels."""
        return int(self.frames.shape[2]), int(self.frames.shape[1])

    def __repr__(self):
        return f"ClipSource({len(self.frames)} frames, {self.size[0]}x{self.size[1]}, {self.fps:g} fps)"

    # ------------------------------------------------------------ playing
    def run(self, realtime: bool = True) -> ClipSource:
        """Deliver the clip's frames now, blocking until the last one (or a callback raising) ends it.

        ``realtime=True`` keeps the clip's rate and drops frames a callback
        was too slow for; ``False`` delivers every frame back to back.
        Returns the source, whose figures then describe the run.
        """
        self._begin(realtime)
        while self.running:
            wait = self._step()
            if wait > 0:
                time.sleep(wait)
        return self

    def start(self, realtime: bool = True) -> None:
        """Deliver the frames on the running event loop (a Jupyter kernel's), returning at once.

        Raises
        ------
        InputError
            Outside an event loop (a script): call :meth:`run` there.
        """
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            raise InputError("start() plays the clip on the kernel's event loop and there is none here "
                             "(a script?): call run() instead") from None
        self.stop(quiet=True)
        self._begin(realtime)
        self._handle = (loop.call_soon(self._tick), loop)

    def stop(self, quiet: bool = False) -> None:
        """Stop delivering frames; nothing stays scheduled."""
        was_running = self.running
        self.running = False
        if self._handle is not None:  # a button's thread may stop a clip the kernel's loop plays
            handle, loop = self._handle
            self._handle = None
            cancel_timer(handle, loop)
        if was_running and not quiet:
            self.status = f"Stopped after {self._summary()}."

    def _begin(self, realtime):
        self.running = True
        self._realtime = bool(realtime)
        self.frames_sent = self.frames_dropped = 0
        self._latencies = []
        self._next = 0
        self._start = time.perf_counter()
        self.status = f"Playing {len(self.frames)} frames at {self.fps:g} fps."

    def _tick(self):
        self._handle = None
        if not self.running:
            return
        wait = self._step()
        if self.running:
            loop = asyncio.get_running_loop()
            self._handle = (loop.call_later(max(wait, 0.0), self._tick), loop)

    def _step(self) -> float:
        """Deliver the frame due (if any); seconds until the next one is due."""
        due = self._start + self._next / self.fps if self._realtime else time.perf_counter()
        now = time.perf_counter()
        if now < due:
            return due - now
        index = self._next
        try:
            self._deliver(self.frames[index].copy(), index, index / self.fps)
        except Exception as error:  # noqa: BLE001 - reported in the status, then re-raised to run()'s caller
            self.running = False
            self.status = f"Stopped at frame {index}: the frame callback raised {type(error).__name__}: {error}"
            raise
        end = time.perf_counter()
        self.frames_sent += 1
        self._latencies.append(1000.0 * (end - due))
        self._next = index + 1
        if self._realtime:
            # A camera hands over its latest frame: the ones due while the callbacks ran are gone.
            latest = math.floor((end - self._start) * self.fps)
            if latest > self._next:
                skipped = min(latest, len(self.frames)) - self._next
                self.frames_dropped += skipped
                self._next += skipped
        if self._next >= len(self.frames):
            self.running = False
            self.status = f"Finished: {self._summary()}."
            return 0.0
        return self._start + self._next / self.fps - time.perf_counter() if self._realtime else 0.0

    def _summary(self) -> str:
        text = f"{self.frames_sent} frame(s) delivered, {self.frames_dropped} dropped"
        return text + latency_phrase("latency", *latency_summary(self._latencies))


def _size(size) -> tuple:
    try:
        width, height = size
    except (TypeError, ValueError):
        raise InputError(f"size must be (width, height) in pixels, got {size!r}") from None
    return as_whole(width, "size's width", 1), as_whole(height, "size's height", 1)
