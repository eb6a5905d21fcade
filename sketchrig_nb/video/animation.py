"""The result of animating a face from video (paper §4): one pose per frame, its files and smoothing."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io import atomic_write, built_from, load_bundle, save_bundle
from ..rigs.base import Rig

__all__ = ["Animation", "smooth_poses"]



# -------------------------------------------------------------- Animation
@dataclass
class Animation:
    """One rig parameter vector per video frame.

    Attributes
    ----------
    x : (F, d) float64
        Poses (smoothed when ``smoothing`` is set; the raw poses are then in
        ``x_raw``).
    energy : (F,) float64
        Eq. 2 + eq. 3 of each raw pose (world units); NaN where no pose was
        solved.
    pixel_error : (F,) float64
        Mean image distance (pixels) of posed reference points to targets.
    time : (F,) float64
        Seconds spent posing each frame.
    names : tuple of d str
    fps : float
    failed : (F,) bool
        Frames whose solve raised; they carry the previous pose.
    lost : (F,) bool
        Frames in which at least one tracked curve was lost (those curves
        were left out of the frame's problem; all lost: pose carried).
    messages : tuple of F str
        Solver message or the error text, per frame.
    chunk_starts : tuple of int
        First frame of every chunk (warm starts restart there).
    """

    x: np.ndarray
    energy: np.ndarray
    pixel_error: np.ndarray
    time: np.ndarray
    names: tuple
    fps: float = 25.0
    failed: np.ndarray = None
    lost: np.ndarray = None
    messages: tuple = ()
    chunk_starts: tuple = (0,)
    x_raw: np.ndarray | None = None
    smoothing: dict | None = None

    def __post_init__(self):
        self.x = np.asarray(self.x, dtype=np.float64)
        frames = len(self.x)
        for name in ("energy", "pixel_error", "time"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.float64).reshape(frames))
        for name in ("failed", "lost"):
            value = getattr(self, name)
            setattr(self, name, np.zeros(frames, bool) if value is None else np.asarray(value, bool).reshape(frames))
        self.names = tuple(str(n) for n in self.names)
        self.messages = tuple(self.messages) if self.messages else ("",) * frames
        self.chunk_starts = tuple(int(c) for c in self.chunk_starts)
        if self.x.ndim != 2 or self.x.shape[1] != len(self.names):
            raise ValueError(f"x must be (F, {len(self.names)}), got shape {self.x.shape}")

    @property
    def n_frames(self) -> int:
        return len(self.x)

    @property
    def times(self) -> np.ndarray:
        """(F,) seconds of each frame in the video: frame / fps."""
        return np.arange(self.n_frames) / self.fps

    def parameter(self, name) -> np.ndarray:
        """(F,) values of one parameter, by name."""
        return self.x[:, self.names.index(name)]

    def frame_vertices(self, rig: Rig, frame: int) -> np.ndarray:
        """(V, 3) posed vertices of ``rig`` at ``frame`` (for playback)."""
        if tuple(rig.names) != self.names:
            raise ValueError("this animation was made for a rig with other parameter names")
        return rig.deform(self.x[int(frame)])

    def smoothed(self, bounds=None, **options) -> Animation:
        """A copy with :func:`smooth_poses` applied to the raw poses."""
        raw = self.x if self.x_raw is None else self.x_raw
        copy = Animation(**{**self.__dict__})
        copy.x_raw, copy.smoothing = raw.copy(), dict(options)
        copy.x = smooth_poses(raw, bounds=bounds, **options)
        return copy

    def __repr__(self):
        solved = int((~self.failed).sum())
        return (f"Animation({self.n_frames} frames x {len(self.names)} parameters at {self.fps:g} fps, "
                f"{solved} posed, {int(self.failed.sum())} failed, {int(self.lost.sum())} with lost curves)")

    # ---------------------------------------------------------------- files
    def save(self, path):
        """Write path.json + path.npz (no pickle); :meth:`load` restores it exactly."""
        arrays = {k: getattr(self, k) for k in ("x", "energy", "pixel_error", "time", "failed", "lost")}
        if self.x_raw is not None:
            arrays["x_raw"] = self.x_raw
        meta = {"names": list(self.names), "fps": self.fps, "messages": list(self.messages),
                "chunk_starts": list(self.chunk_starts), "smoothing": self.smoothing}
        return save_bundle(path, "animation", meta, arrays)

    @classmethod
    def load(cls, path) -> Animation:
        meta, arrays = load_bundle(path, "animation")
        with built_from(path, "animation"):
            return cls(arrays["x"], arrays["energy"], arrays["pixel_error"], arrays["time"], meta["names"],
                       meta["fps"], arrays["failed"], arrays["lost"], meta["messages"], meta["chunk_starts"],
                       arrays.get("x_raw"), meta.get("smoothing"))

    def to_csv(self, path):
        """Per-frame parameters as CSV: header ``frame,time_s,<names...>``, one row per frame."""
        lines = [",".join(["frame", "time_s", *self.names])]
        for f, (t, row) in enumerate(zip(self.times, self.x)):
            lines.append(",".join([str(f), f"{t:.6g}", *(f"{v:.9g}" for v in row)]))
        text = ("\n".join(lines) + "\n").encode()
        atomic_write(path, lambda stream: stream.write(text))
        return path


def smooth_poses(x, method: str = "gaussian", sigma: float = 1.0, window: int = 7, order: int = 2,
                 bounds=None) -> np.ndarray:
    """Temporal smoothing of poses (F, d), each parameter on its own.

    Parameters
    ----------
    method : {"gaussian", "savgol"}
        A Gaussian of ``sigma`` frames, or a Savitzky-Golay filter of
        ``window`` frames (odd; shortened to fit) and polynomial ``order``.
        Ends are handled by repeating the edge (Gaussian) or fitting the
        end window (Savitzky-Golay), so a still start stays still.
    bounds : (d, 2) float, optional
        The result is clipped into them (smoothing can overshoot).
    """
    from scipy.ndimage import gaussian_filter1d
    from scipy.signal import savgol_filter

    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"x must be (F, d) poses, got shape {x.shape}")
    if method == "gaussian":
        if not sigma > 0:
            raise ValueError(f"sigma must be > 0 frames, got {sigma}")
        result = gaussian_filter1d(x, float(sigma), axis=0, mode="nearest")
    elif method == "savgol":
        window = min(int(window), len(x) if len(x) % 2 else len(x) - 1)
        if window <= order:
            return x.copy()
        result = savgol_filter(x, window, int(order), axis=0, mode="interp")
    else:
        raise ValueError(f"method must be 'gaussian' or 'savgol', got {method!r}")
    if bounds is not None:
        bounds = np.asarray(bounds, dtype=np.float64)
        result = np.clip(result, bounds[:, 0], bounds[:, 1])
    return result
