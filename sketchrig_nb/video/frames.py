"""Frames arriving one at a time (a webcam, a clip played as a camera): decoding them and handing them on.

A live source calls ``callback(image, frame_id, captured)`` for every frame
it delivers: ``image`` is (H, W, 3) uint8 in OpenCV's BGR order (what
:func:`~sketchrig_nb.video.read_video` gives and the live pipeline reads),
``frame_id`` counts the frames the source produced since it started (a gap
is a dropped frame) and ``captured`` is the frame's capture time in seconds
on the source's clock. :class:`FrameCallbacks` holds the callbacks and the
latency figures both sources report; :func:`decode_frame` turns the bytes a
browser sends into that image.
"""
from __future__ import annotations

import cv2
import numpy as np

from .._validation import InputError, InputTypeError

__all__ = ["ENCODINGS", "FrameCallbacks", "decode_frame", "latency_phrase", "latency_summary"]

#: How a page may encode a frame: ``"jpeg"`` (a JPEG file's bytes) or ``"rgba"`` (W*H*4 bytes, row-major).
ENCODINGS = ("jpeg", "rgba")
#: Largest frame a page may send (pixels): a 4K frame is already 33 MB of RGBA.
MAX_PIXELS = 3840 * 2160


def decode_frame(data, width: int, height: int, encoding: str) -> np.ndarray:
    """The (height, width, 3) uint8 BGR image of a frame's bytes.

    Parameters
    ----------
    data : bytes-like
        The frame's buffer as a page sent it.
    width, height : int
        Pixels the page says the frame has.
    encoding : {"jpeg", "rgba"}
        See :data:`ENCODINGS`.

    Returns
    -------
    (height, width, 3) uint8
        BGR, a new array (the buffer may be reused by the comm).

    Raises
    ------
    InputError
        For a size, encoding or buffer that does not describe such a frame.
    """
    if isinstance(width, bool) or isinstance(height, bool) or not isinstance(width, int) \
            or not isinstance(height, int) or width < 1 or height < 1 or width * height > MAX_PIXELS:
        raise InputError(f"a frame must be 1..{MAX_PIXELS} pixels of positive integer width and height, "
                         f"got {width!r} x {height!r}")
    if encoding not in ENCODINGS:
        raise InputError(f"a frame's encoding must be one of {ENCODINGS}, got {encoding!r}")
    try:
        raw = np.frombuffer(memoryview(data).cast("B"), dtype=np.uint8)
    except TypeError:
        raise InputTypeError(f"a frame must be a bytes-like buffer, got {type(data).__name__}") from None
    if encoding == "rgba":
        expected = width * height * 4
        if raw.size != expected:
            raise InputError(f"an RGBA frame of {width}x{height} must be {expected} bytes, got {raw.size}")
        return np.ascontiguousarray(raw.reshape(height, width, 4)[:, :, 2::-1])
    image = cv2.imdecode(raw, cv2.IMREAD_COLOR) if raw.size else None
    if image is None:
        raise InputError(f"the frame's {raw.size} bytes are not a JPEG image OpenCV can decode")
    if image.shape[:2] != (height, width):
        raise InputError(f"the JPEG frame should be {width}x{height}, got {image.shape[1]}x{image.shape[0]}")
    return image


def latency_summary(latencies) -> tuple:
    """(median, 95th percentile) of latencies, or (None, None) when there are none."""
    values = np.asarray(latencies, dtype=np.float64)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None, None
    return float(np.median(values)), float(np.percentile(values, 95))


def latency_phrase(label: str, median: float | None, p95: float | None) -> str:
    """``", <label> median M ms (p95 P ms)"`` for a status sentence, or ``""`` without figures (ms)."""
    if median is None:
        return ""
    return f", {label} median {median:.0f} ms (p95 {p95:.0f} ms)"


class FrameCallbacks:
    """The ``on_frame`` callbacks of a live source, called in the order they were added.

    A source mixes this in, calls :meth:`_init_callbacks` in its constructor
    and :meth:`_deliver` for every frame.
    """

    def _init_callbacks(self):
        self._frame_callbacks = []

    def on_frame(self, callback, remove: bool = False) -> None:
        """Call ``callback(image, frame_id, captured)`` for every frame (see the module); ``remove=True`` stops it.

        Raises
        ------
        InputTypeError
            When ``callback`` is not callable.
        """
        if not callable(callback):
            raise InputTypeError(f"callback must be callable, got {type(callback).__name__}")
        if remove:
            if callback in self._frame_callbacks:
                self._frame_callbacks.remove(callback)
        elif callback not in self._frame_callbacks:
            self._frame_callbacks.append(callback)

    def _deliver(self, image: np.ndarray, frame_id: int, captured: float) -> None:
        """Run every callback on a frame; the first exception propagates (the source reports it)."""
        image.setflags(write=False)  # the callbacks share one array
        for callback in list(self._frame_callbacks):
            callback(image, frame_id, captured)
