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

from ..curves import triangle_smooth

__all__ = ["StrokeCapture", "Throttle", "smooth_stroke"]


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
    """Collects the pointer positions between a press and a release.

    Parameters
    ----------
    min_length : float
        A stroke shorter than this many pixels (a click) is discarded.
    """

    def __init__(self, min_length: float = 3.0):
        self.min_length = float(min_length)
        self._points: list = []
        self.active = False

    @property
    def points(self) -> np.ndarray:
        """The raw positions so far, (n, 2) float64 pixels."""
        return np.array(self._points, dtype=np.float64).reshape(-1, 2)

    def down(self, x: float, y: float) -> None:
        """Start a stroke at a press."""
        self._points = [(float(x), float(y))]
        self.active = True

    def move(self, x: float, y: float) -> bool:
        """Add a position while pressed; returns whether a point was added."""
        if not self.active:
            return False
        point = (float(x), float(y))
        if point == self._points[-1]:
            return False
        self._points.append(point)
        return True

    def up(self, x: float | None = None, y: float | None = None):
        """End the stroke; returns the smoothed stroke (m, 2) or None for a click."""
        if not self.active:
            return None
        if x is not None:
            self.move(x, y)
        self.active = False
        raw = self.points
        self._points = []
        if len(raw) < 2 or np.linalg.norm(np.diff(raw, axis=0), axis=1).sum() < self.min_length:
            return None
        return smooth_stroke(raw)

    def cancel(self) -> None:
        """Forget the stroke in progress."""
        self._points = []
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
            # A timer set from another thread's loop is cancelled on that loop: asyncio's
            # handles are not thread-safe.
            try:
                running = asyncio.get_running_loop()
            except RuntimeError:
                running = None
            if running is loop:
                handle.cancel()
            elif not loop.is_closed():
                loop.call_soon_threadsafe(handle.cancel)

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
