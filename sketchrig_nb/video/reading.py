"""Reading video into memory (paper §4's input).

Pixel convention: as everywhere in the package (``Camera.project``,
``render``), ``(x, y)`` pixels with the origin at the top-left corner of the
frame, x to the right and y down, so pixel ``(row i, column j)`` covers
``[j, j+1) x [i, i+1)`` and its centre is ``(j + 0.5, i + 0.5)``. OpenCV puts
that centre at ``(j, i)``; the tracker converts at its boundary.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

__all__ = ["Video", "read_video"]


@dataclass(frozen=True)
class Video:
    """Decoded frames in memory.

    Attributes
    ----------
    frames : (F, H, W, 3) uint8
        Colour frames in OpenCV's **BGR** channel order.
    fps : float
        Frames per second.
    """

    frames: np.ndarray
    fps: float

    @property
    def count(self) -> int:
        """F, the number of frames."""
        return len(self.frames)

    @property
    def size(self) -> tuple:
        """(width, height) in pixels."""
        return int(self.frames.shape[2]), int(self.frames.shape[1])

    def gray(self, index: int) -> np.ndarray:
        """Frame ``index`` as (H, W) uint8 grey levels."""
        return cv2.cvtColor(self.frames[index], cv2.COLOR_BGR2GRAY)

    def rgb(self, index: int) -> np.ndarray:
        """Frame ``index`` as (H, W, 3) uint8 RGB (for display)."""
        return np.ascontiguousarray(self.frames[index][..., ::-1])

    def __repr__(self):
        width, height = self.size
        return f"Video({self.count} frames, {width}x{height}, {self.fps:g} fps)"


def _read_file(path: Path, max_frames):
    if not path.exists():
        raise FileNotFoundError(f"no video file at {path}")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise ValueError(f"OpenCV cannot open {path} as a video (unknown format or codec)")
    try:
        fps = float(capture.get(cv2.CAP_PROP_FPS))
        frames = []
        while max_frames is None or len(frames) < max_frames:
            ok, frame = capture.read()
            if not ok:
                break
            frames.append(frame)
    finally:
        capture.release()
    if not frames:
        raise ValueError(f"{path} holds no decodable frames")
    return np.stack(frames), fps


def read_video(source, fps: float | None = None, channel_order: str = "bgr", max_frames: int | None = None) -> Video:
    """Read a video file or wrap an array of frames.

    Parameters
    ----------
    source : str, Path, Video or array
        A file anything ``cv2.VideoCapture`` reads, or frames as
        (F, H, W, 3) / (F, H, W) uint8 arrays.
    fps : float, optional
        Frame rate; for files it overrides what the file says (25 when the
        file reports none), for arrays the default is 25.
    channel_order : {"bgr", "rgb"}
        Channel order of array input (``render.snapshot`` gives RGB). Frames
        are stored as BGR either way.
    max_frames : int, optional
        Read at most this many frames from the start.

    Returns
    -------
    Video

    Raises
    ------
    FileNotFoundError
        For a path that does not exist.
    ValueError
        For an unreadable or empty video, or one of a single frame (nothing
        to track).
    """
    if isinstance(source, Video):
        frames, file_fps = source.frames, source.fps
    elif isinstance(source, (str, Path)):
        frames, file_fps = _read_file(Path(source), max_frames)
    else:
        frames, file_fps = _frames_from_array(source, channel_order), 25.0
        if max_frames is not None:
            frames = frames[:max_frames]
    rate = float(fps if fps is not None else (file_fps if file_fps and file_fps > 0 else 25.0))
    if not np.isfinite(rate) or rate <= 0:
        raise ValueError(f"fps must be positive, got {rate}")
    if len(frames) < 2:
        raise ValueError(f"the video has {len(frames)} frame(s); tracking needs at least 2")
    frames = frames.view()                 # read-only view: the caller's array stays writeable
    frames.setflags(write=False)
    return Video(frames, rate)


def _frames_from_array(source, channel_order) -> np.ndarray:
    if channel_order not in ("bgr", "rgb"):
        raise ValueError(f"channel_order must be 'bgr' or 'rgb', got {channel_order!r}")
    frames = np.asarray(source)
    if frames.dtype != np.uint8:
        raise TypeError(f"frames must be uint8 (0..255), got dtype {frames.dtype}")
    if frames.ndim == 3:
        frames = np.repeat(frames[..., None], 3, axis=3)
    if frames.ndim != 4 or frames.shape[3] != 3 or 0 in frames.shape:
        raise ValueError(f"frames must be (F, H, W, 3) or (F, H, W) uint8, got shape {frames.shape}")
    if channel_order == "rgb":
        frames = frames[..., ::-1]
    return np.ascontiguousarray(frames)
