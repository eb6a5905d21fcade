"""Pointer-stroke capture and throttling, free of any widget library.

The viewport forwards the canvas's mouse events here; the tools receive
whole strokes (and, while the pointer is down, partial ones). Keeping this
apart from ipycanvas lets tests drive a tool with synthetic events, and
keeps the widget modules to layout and drawing.
"""
from __future__ import annotations

import asyncio
import threading
import time

import numpy as np

from .._timers import cancel_timer
from ..curves import triangle_smooth

__all__ = ["StrokeCapture", "Throttle", "smooth_stroke", "thin_points", "cancel_timer", "MAX_STROKE_POINTS"]

#: Most positions a stroke or lasso keeps (:class:`StrokeCapture`, :func:`thin_points`).
MAX_STROKE_POINTS = 2048


def thin_points(points, max_points: int = MAX_STROKE_POINTS) -> np.ndarray:
    """At most ``max_points`` of ``points``, evenly spaced by index; the first and the last always kept.

    Parameters
    ----------
    points : (n, 2) float
        Canvas pixels.
    max_points : int
        At least 2.

    Returns
    -------
    (m, 2) float64, m <= max_points
        ``points`` itself when it is short enough or not an (n, 2) array
        (the core's checks then say what is wrong with it).
    """
    try:
        array = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        return points
    if array.ndim != 2 or len(array) <= max_points:
        return points
    points = array
    keep = np.unique(np.linspace(0, len(points) - 1, max(2, int(max_points))).round().astype(np.int64))
    return points[keep]


def smooth_stroke(points, spacing: float = 2.0) -> np.ndarray:
    """A drawn stroke with the pointer's jitter filtered out.

    Points closer than ``spacing`` pixels to the previous kept point are
    dropped first (a resting pen sends repeats that would bias the filter),
    then a 5-tap triangle filter (eq. 5's kernel) smooths the rest; the
    endpoints stay where they were drawn.

    Parameters
    ----------
    points : (n, 2) float
        Canvas pixels, origin top-left, y down.
    spacing : float
        Minimum distance between kept samples, pixels.

    Returns
    -------
    (m, 2) float64, m <= n
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return points
    kept = [points[0]]
    for point in points[1:]:
        if np.hypot(*(point - kept[-1])) >= spacing:
            kept.append(point)
    if len(kept) > 1 and np.hypot(*(points[-1] - kept[-1])) > 0:
        kept[-1] = points[-1]  # the pen's last position is where the user stopped
    kept = np.array(kept)
    if len(kept) < 5:
        return kept
    return triangle_smooth(kept, 5)


class StrokeCapture:
    """Collects the pointer positions between a press and a release, in bounded memory and time.

    A drag can send any number of moves (a pen resting on a tablet sends
    them for as long as it rests). The positions live in a buffer of
    ``max_points`` rows; when it fills, every other kept position is
    dropped and from then on only every second (fourth, ...) move is kept,
    so a stroke keeps at most ``max_points`` positions spread along its
    whole length, the last one always the pen's latest. Each move costs the
    same whatever the stroke's length (amortised: a thinning copies half the
    buffer once per ``max_points / 2`` kept moves), and what the tools get
    (:attr:`points`) is never longer than ``max_points``.

    Parameters
    ----------
    min_length : float
        A stroke shorter than this many pixels (a click) is discarded.
    max_points : int
        Most positions kept (at least 16); 2048 is far more than a drawn
        curve needs (posing resamples to 64) and a 32 KiB copy.
    """

    def __init__(self, min_length: float = 3.0, max_points: int = MAX_STROKE_POINTS):
        self.min_length = float(min_length)
        self.max_points = max(16, int(max_points))
        self._buffer = np.empty((self.max_points, 2), dtype=np.float64)
        self._count = 0            # rows of _buffer in use; the last is the pen's latest position
        self._every = 1            # keep one move in this many
        self._skipped = 0          # moves since the last kept one
        self._tip_kept = True      # whether the last row is a kept sample (else it is overwritten)
        self.active = False

    @property
    def points(self) -> np.ndarray:
        """The positions so far, (n, 2) float64 pixels, n <= ``max_points`` (a copy)."""
        return self._buffer[:self._count].copy()

    @property
    def last(self) -> np.ndarray:
        """The pen's latest position, (2,) float64 pixels."""
        return self._buffer[self._count - 1].copy()

    def __len__(self) -> int:
        return self._count

    def down(self, x: float, y: float) -> None:
        """Start a stroke at a press."""
        self._buffer[0] = (float(x), float(y))
        self._count, self._every, self._skipped, self._tip_kept = 1, 1, 0, True
        self.active = True

    def move(self, x: float, y: float) -> bool:
        """Add a position while pressed; returns whether it changed the stroke (not a repeat)."""
        if not self.active:
            return False
        tip = self._buffer[self._count - 1]
        if tip[0] == float(x) and tip[1] == float(y):
            return False
        if self._tip_kept:
            if self._count == self.max_points:
                self._thin()
            self._count += 1
        self._buffer[self._count - 1] = (float(x), float(y))
        self._skipped += 1
        self._tip_kept = self._skipped >= self._every
        if self._tip_kept:
            self._skipped = 0
        return True

    def _thin(self) -> None:
        """Drop every other kept position (the first and the last stay); keep half as many moves from now."""
        kept = self._buffer[:self._count:2]
        last = self._buffer[self._count - 1].copy()
        n = len(kept)
        self._buffer[:n] = kept
        if (self._count - 1) % 2:               # the last was dropped: put it back
            self._buffer[n] = last
            n += 1
        self._count = n
        self._every *= 2

    def up(self, x: float | None = None, y: float | None = None):
        """End the stroke; returns the smoothed stroke (m, 2) or None for a click."""
        if not self.active:
            return None
        if x is not None:
            self.move(x, y)
        self.active = False
        raw = self.points
        self._count = 0
        if len(raw) < 2 or np.linalg.norm(np.diff(raw, axis=0), axis=1).sum() < self.min_length:
            return None
        return smooth_stroke(raw)

    def cancel(self) -> None:
        """Forget the stroke in progress."""
        self._count = 0
        self.active = False


class Throttle:
    """Call ``function`` at most once per ``interval`` seconds, never dropping the last call.

    A call that comes too soon is kept as pending (replacing any older
    pending one) and run when the interval has passed, through the running
    asyncio loop when there is one (the kernel's), or at the next
    :meth:`flush`. This is the back-pressure the widget stack lacks: the
    browser receives at most ``1 / interval`` updates a second and always
    the latest one.

    Parameters
    ----------
    function : callable
    interval : float
        Seconds.
    clock : callable
        Returns seconds; ``time.perf_counter`` by default (tests pass a fake).
    gate : callable, optional
        ``gate() -> float``: seconds to wait before the next call may run
        (0 when it may run now), e.g. while the browser has not yet
        acknowledged the previous geometry. Call :meth:`release` when the
        gate opens.
    lock : threading.RLock, optional
        Held around every entry point (call, release, flush, cancel and the
        timer), and so around ``function``. Widget callbacks may run on two
        threads: JupyterLab 4 and Notebook 7 send comm messages over a kernel
        subshell ("commsOverSubshells", one per comm target by default), and
        ipykernel 7 handles each subshell on its own thread, besides the main
        one. Pass the lock that also guards what ``function`` shares with
        other callbacks (the viewport passes its geometry lock); a private
        one by default.
    """

    def __init__(self, function, interval: float, clock=time.perf_counter, gate=None, lock=None):
        self.function = function
        self.interval = float(interval)
        self.clock = clock
        self.gate = gate
        self.lock = threading.RLock() if lock is None else lock
        self._last = -np.inf
        self._pending = None
        self._scheduled = None
        self.calls = 0

    @property
    def pending(self) -> bool:
        return self._pending is not None

    def _wait(self) -> float:
        wait = self._last + self.interval - self.clock()
        if self.gate is not None:
            wait = max(wait, self.gate())
        return wait

    def __call__(self, *args, **kwargs) -> bool:
        """Run now if allowed (returns True) or keep as pending (returns False)."""
        with self.lock:
            wait = self._wait()
            if wait <= 0:
                self._pending = None
                self._run(args, kwargs)
                return True
            self._pending = (args, kwargs)
            self._schedule(wait)
            return False

    def release(self) -> None:
        """The gate opened: run the pending call if the interval allows, else schedule it."""
        with self.lock:
            if self._pending is None:
                return
            wait = self._wait()
            if wait <= 0:
                self.flush()
            else:
                self._schedule(wait)

    def flush(self) -> None:
        """Run the pending call now, if there is one."""
        with self.lock:
            self._unschedule()
            if self._pending is not None:
                args, kwargs = self._pending
                self._pending = None
                self._run(args, kwargs)

    def cancel(self) -> None:
        """Drop the pending call."""
        with self.lock:
            self._pending = None
            self._unschedule()

    def _unschedule(self):
        if self._scheduled is not None:
            handle, loop = self._scheduled
            self._scheduled = None
            cancel_timer(handle, loop)

    def _run(self, args, kwargs):
        self.calls += 1
        try:
            self.function(*args, **kwargs)
        finally:
            # Measured from the end of the call: a call slower than the
            # interval still leaves the kernel ``interval`` seconds to drain
            # the pointer events queued meanwhile, so it never falls behind.
            self._last = self.clock()

    def _schedule(self, wait):
        if self._scheduled is not None:
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return  # no loop (a script or a test): flush() delivers it
        self._scheduled = (loop.call_later(wait, self._fire), loop)

    def _fire(self):
        with self.lock:
            self._scheduled = None
            if self._pending is not None:
                self.release()
