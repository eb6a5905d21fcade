"""Recording live poses as an :class:`~.animation.Animation` at a steady frame rate.

A live source drops frames when the kernel is busy, so the poses recorded
arrive at uneven times. An Animation has one pose per frame at a fixed rate
(its CSV and glTF say so); :meth:`LiveRecording.animation` samples the poses
recorded at that rate, each frame taking the latest pose captured at or
before its time (what was on screen then), so a recording plays back in the
time it was made.
"""
from __future__ import annotations

import numpy as np

from .._validation import InputError, as_number, as_vector
from .animation import Animation

__all__ = ["LiveRecording", "held_samples"]


def held_samples(times, fps: float) -> np.ndarray:
    """(F,) indices into ``times``: for each frame k at ``times[0] + k / fps``, the last time at or before it.

    ``times`` (n,) seconds, non-decreasing; F covers ``times[0]`` to ``times[-1]``.
    """
    times = np.asarray(times, dtype=np.float64)
    if times.ndim != 1 or times.size == 0:
        raise InputError(f"times must be a non-empty (n,) vector of seconds, got shape {times.shape}")
    if np.any(np.diff(times) < 0):
        raise InputError("times must not decrease (frames are recorded in capture order)")
    fps = as_number(fps, "fps (frames per second)", low=0, low_open=True)
    frames = int(np.floor((times[-1] - times[0]) * fps + 1e-9)) + 1
    grid = times[0] + np.arange(frames) / fps
    return np.searchsorted(times, grid + 1e-9, side="right") - 1


class LiveRecording:
    """The poses of a live session, as they came; :meth:`animation` makes a steady-rate Animation of them.

    Parameters
    ----------
    names : sequence of str
        The rig's parameter names.
    """

    def __init__(self, names):
        self.names = tuple(str(n) for n in names)
        self._x, self._times, self._errors, self._seconds, self._lost, self._messages = [], [], [], [], [], []

    def __len__(self) -> int:
        return len(self._x)

    @property
    def duration(self) -> float:
        """Seconds from the first pose recorded to the last."""
        return self._times[-1] - self._times[0] if self._times else 0.0

    def append(self, x, captured: float, pixel_error: float = np.nan, seconds: float = 0.0, lost: bool = False,
               message: str = "") -> None:
        """Record pose ``x`` (d,) of a frame captured at ``captured`` seconds (the source's clock).

        ``lost``: no face was followed (the pose is the rest pose carried). A
        frame captured before the last one recorded (a restarted camera's
        clock) is refused.
        """
        x = as_vector(x, len(self.names), "x")
        captured = as_number(captured, "captured (seconds)")
        if self._times and captured < self._times[-1]:
            raise InputError(f"frames must be recorded in capture order: {captured} s after {self._times[-1]} s")
        self._x.append(x)
        self._times.append(captured)
        self._errors.append(float(pixel_error))
        self._seconds.append(float(seconds))
        self._lost.append(bool(lost))
        self._messages.append(str(message))

    def animation(self, fps: float) -> Animation:
        """The recording at ``fps`` frames a second (see the module), as an Animation.

        Raises
        ------
        InputError
            When nothing was recorded.
        """
        if not self._x:
            raise InputError("nothing was recorded: press Record while the face is followed")
        pick = held_samples(self._times, fps)
        x = np.asarray(self._x)[pick]
        return Animation(x=x, energy=np.full(len(pick), np.nan), pixel_error=np.asarray(self._errors)[pick],
                         time=np.asarray(self._seconds)[pick], names=self.names, fps=fps,
                         lost=np.asarray(self._lost)[pick], messages=tuple(self._messages[i] for i in pick))
