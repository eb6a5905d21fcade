"""Feature curves tracked through a video with pyramidal Lucas-Kanade optical flow (paper §4).

The paper follows eyebrow, eyelid and lip curves through a video and uses
their frame-to-frame changes to pose a face. :func:`track_curves` follows
curves drawn on the first frame; :func:`draw_tracks` shows them. Pixels are
the package's (see :mod:`sketchrig_nb.video.reading`): OpenCV's pixel centres
sit half a pixel off, and the tracker converts at its boundary.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .._validation import InputError, as_float_array, as_number, as_whole
from ..curves import resample
from ..io import built_from, load_bundle, save_bundle
from .reading import read_video

__all__ = ["TrackedCurves", "track_curves", "draw_tracks"]

_HALF = 0.5   # package pixel coordinates minus OpenCV's

#: Most points per curve :func:`track_curves` takes. Re-forming a curve of P points holds P x P
#: float64 matrices: two cached per size (at most :data:`_SMOOTHERS` sizes) and about five while
#: a curve is fitted (curves are fitted a few at a time, :data:`TRACKING_MEMORY`): 7 x 32 MB at
#: 2,000 points. 30,000 points would ask for two 6.7 GiB matrices, and so are refused.
MAX_TRACKED_POINTS = 2000
#: Bytes of P x P working matrices fitted at once: curves are re-formed in groups that fit in it.
TRACKING_MEMORY = 256 * 2**20
#: Curve sizes whose smoother matrices are kept (two P x P float64 each).
_SMOOTHERS = 4


@dataclass
class TrackedCurves:
    """Feature curves through a video.

    Attributes
    ----------
    points : (F, C, P, 2) float64
        Pixel positions of P points on each of C curves in every frame.
        Lost points hold the curve's re-formed estimate (see ``valid``).
    valid : (F, C, P) bool
        True where a point was measured in that frame (tracked through the
        forward-backward check, re-detected, or given by landmarks); False
        where it was estimated from the curve's surviving points.
    names : tuple of C str
    fps : float
    image_size : (width, height) or None
    stable : (F, k, 2) float64 or None
        Points that do not move with expression (nose, eye corners),
        followed with the curves; :func:`~sketchrig_nb.video.retarget` fits
        the head's motion to them and removes it before eq. 8.
    stable_valid : (F, k) bool or None
        Where a stable point was measured.
    """

    points: np.ndarray
    valid: np.ndarray
    names: tuple
    fps: float = 25.0
    image_size: tuple | None = None
    info: dict = field(default_factory=dict)
    stable: np.ndarray | None = None
    stable_valid: np.ndarray | None = None

    def __post_init__(self):
        self.points = np.asarray(self.points, dtype=np.float64)
        self.valid = np.asarray(self.valid, dtype=bool)
        self.names = tuple(str(n) for n in self.names)
        if self.points.ndim != 4 or self.points.shape[3] != 2:
            raise InputError(f"points must be (F, C, P, 2), got shape {self.points.shape}")
        if self.valid.shape != self.points.shape[:3]:
            raise InputError(f"valid must be {self.points.shape[:3]}, got {self.valid.shape}")
        if len(self.names) != self.points.shape[1] or len(set(self.names)) != len(self.names):
            raise InputError(f"need {self.points.shape[1]} unique curve names, got {self.names}")
        if self.stable is not None:
            self.stable = np.asarray(self.stable, dtype=np.float64)
            if self.stable.ndim != 3 or self.stable.shape[0] != self.n_frames or self.stable.shape[2] != 2:
                raise InputError(f"stable must be ({self.n_frames}, k, 2), got shape {self.stable.shape}")
            self.stable_valid = (np.isfinite(self.stable).all(axis=2) if self.stable_valid is None
                                 else np.asarray(self.stable_valid, dtype=bool))
            if self.stable_valid.shape != self.stable.shape[:2]:
                raise InputError(f"stable_valid must be {self.stable.shape[:2]}, got {self.stable_valid.shape}")

    @property
    def n_frames(self) -> int:
        return self.points.shape[0]

    @property
    def lost(self) -> np.ndarray:
        """(F, C) bool: frames in which no point of a curve was measured."""
        return ~self.valid.any(axis=2)

    def curve(self, name) -> np.ndarray:
        """(F, P, 2) pixels of one curve, by name or index."""
        index = self.names.index(name) if isinstance(name, str) else int(name)
        return self.points[:, index]

    def __getitem__(self, name):
        return self.curve(name)

    def save(self, path) -> Path:
        """Write path.json + path.npz (no pickle); :meth:`load` reads them back exactly."""
        meta = {"names": list(self.names), "fps": self.fps,
                "image_size": None if self.image_size is None else list(self.image_size), "info": self.info}
        arrays = {"points": self.points, "valid": self.valid}
        if self.stable is not None:
            arrays.update(stable=self.stable, stable_valid=self.stable_valid)
        return save_bundle(path, "tracked_curves", meta, arrays)

    @classmethod
    def load(cls, path) -> TrackedCurves:
        meta, arrays = load_bundle(path, "tracked_curves")
        with built_from(path, "tracked curves"):
            size = meta.get("image_size")
            return cls(arrays["points"], arrays["valid"], meta["names"], meta["fps"],
                       None if size is None else tuple(size), meta.get("info", {}), arrays.get("stable"),
                       arrays.get("stable_valid"))


def _named_curves(curves) -> tuple:
    if isinstance(curves, dict):
        items = list(curves.items())
    elif isinstance(curves, np.ndarray) and curves.ndim == 2:
        items = [("0", curves)]
    else:
        items = [(str(i), c) for i, c in enumerate(curves)]
    if not items:
        raise InputError("give at least one curve to track")
    names, arrays = [], []
    for name, curve in items:
        array = as_float_array(curve, f"curve {name!r}")
        if array.ndim != 2 or array.shape[1] != 2:
            raise InputError(f"curve {name!r} must be (n, 2) pixels, got shape {array.shape}")
        if len(array) < 2:
            raise InputError(f"curve {name!r} needs at least 2 points, got {len(array)}: draw a line")
        if not np.all(np.isfinite(array)):
            raise InputError(f"curve {name!r} holds NaN or infinite pixels")
        names.append(str(name))
        arrays.append(array)
    return tuple(names), arrays


# ------------------------------------------------------------- tracking
def _track(image_from, image_to, points, guess, win, levels, fb_threshold, size):
    """LK from one grey frame to another with a forward-backward check.

    Returns (positions (n, 2), ok (n,) bool): ok where both directions
    converged, the round trip returns within ``fb_threshold`` px and the
    point stays inside the frame.
    """
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
    p0 = points.astype(np.float32).reshape(-1, 1, 2)
    flags = 0
    p1 = None
    if guess is not None:
        p1, flags = guess.astype(np.float32).reshape(-1, 1, 2).copy(), cv2.OPTFLOW_USE_INITIAL_FLOW
    forward, status, _ = cv2.calcOpticalFlowPyrLK(image_from, image_to, p0, p1, winSize=(win, win), maxLevel=levels,
                                                  criteria=criteria, flags=flags)
    backward, status_back, _ = cv2.calcOpticalFlowPyrLK(image_to, image_from, forward, p0.copy(), winSize=(win, win),
                                                        maxLevel=levels, criteria=criteria,
                                                        flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
    forward, backward = forward.reshape(-1, 2).astype(np.float64), backward.reshape(-1, 2)
    error = np.linalg.norm(backward - points, axis=1)
    width, height = size
    inside = (forward[:, 0] >= 0) & (forward[:, 0] <= width - 1) & (forward[:, 1] >= 0) & (forward[:, 1] <= height - 1)
    ok = (status.ravel() == 1) & (status_back.ravel() == 1) & (error < fb_threshold) & inside
    return forward, ok


def _smooth_displacement(start, measured, ok, width, outlier):
    """Re-form curves from their measured points by local linear regression, all curves at once.

    The displacement of every point from frame 0 is estimated from the
    measured points' displacements by a line fitted locally along the
    curve's point index, with Gaussian weights of ``width`` points (a
    local-linear kernel smoother). Two passes: points further than
    ``outlier`` px from the first estimate are dropped before the second.

    Why: optical flow sees motion only across an edge, so points slide
    along lids and lips and now and then jump to the neighbouring edge; a
    local fit to the neighbours' motion removes both, and re-forms lost
    points from the survivors' motion. A local *line* rather than a local
    mean keeps the ends' motion (mouth corners, inner brow ends move most),
    which a mean pulls towards the interior's.

    start, measured : (C, P, 2); ok : (C, P) bool. Returns (positions
    (C, P, 2), inliers (C, P) bool, fitted (C,) bool): a curve whose points
    all fail (in either pass) is not fitted, and has no inliers. Each curve's
    arithmetic is the one it would have alone (the same batched numpy
    reductions and products, curve by curve), so tracks do not depend on
    which curves are tracked with them.
    """
    index, offset, kernel = _smoother(start.shape[1], width)
    displacement = measured - start
    keep = ok.copy()
    fitted_curves = np.ones(len(start), dtype=bool)
    fitted = start
    for _ in range(2):
        fitted_curves &= keep.any(axis=1)
        w = kernel[None] * keep[:, None, :]                                   # (C, P out, P in)
        s0, s1, s2 = w.sum(2), (w * offset).sum(2), (w * offset ** 2).sum(2)
        t0, t1 = w @ displacement, (w * offset) @ displacement
        det = s0 * s2 - s1 ** 2
        # Where the survivors cannot fix a slope (one of them, or all far
        # to one side), and beyond the outermost survivors, fall back to the
        # local mean: extrapolating a slope runs away along the curve.
        first = np.argmax(keep, axis=1)[:, None]
        last = keep.shape[1] - 1 - np.argmax(keep[:, ::-1], axis=1)[:, None]
        inside = (index >= first) & (index <= last)
        steady = (det > 1e-3 * s0 ** 2) & inside
        safe = np.where(steady, det, 1.0)[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):            # curves with no survivor: not fitted
            local = np.where(steady[..., None], (s2[..., None] * t0 - s1[..., None] * t1) / safe,
                             t0 / s0[..., None])
        # A narrow kernel can underflow to no weight at all for a point whose
        # survivors are all far along the curve: it takes its nearest survivor's motion.
        empty = (s0 == 0) & fitted_curves[:, None]
        if empty.any():
            nearest = np.argmin(np.where(keep[:, None, :], np.abs(offset)[None], np.inf), axis=2)  # (C, P out)
            moved = np.take_along_axis(displacement, nearest[..., None], axis=1)
            local = np.where(empty[..., None], moved, local)
        fitted = start + local
        with np.errstate(invalid="ignore"):
            keep = ok & (np.linalg.norm(measured - fitted, axis=2) <= outlier) & fitted_curves[:, None]
    return fitted, keep, fitted_curves


@functools.lru_cache(maxsize=_SMOOTHERS)
def _smoother(count, width):
    """Point indices (P,), their offsets (P out, P in) and the Gaussian kernel of :func:`_smooth_displacement`.

    The same for every curve of P points and every frame, so made once (read-only: shared).
    """
    index = np.arange(count, dtype=np.float64)
    offset = index[None, :] - index[:, None]
    kernel = np.exp(-0.5 * (offset / width) ** 2)
    for array in (index, offset, kernel):
        array.flags.writeable = False
    return index, offset, kernel


def _smooth_in_groups(start, measured, ok, width, outlier):
    """:func:`_smooth_displacement` a few curves at a time, its P x P work within :data:`TRACKING_MEMORY`.

    Each curve's arithmetic is the one it has alone, so the groups change
    no number, only the peak memory (five (C, P, P) float64 arrays).
    """
    curves, points = start.shape[:2]
    group = max(1, TRACKING_MEMORY // (5 * 8 * points * points))
    if group >= curves:
        return _smooth_displacement(start, measured, ok, width, outlier)
    parts = [_smooth_displacement(start[s:s + group], measured[s:s + group], ok[s:s + group], width, outlier)
             for s in range(0, curves, group)]
    return tuple(np.concatenate(arrays) for arrays in zip(*parts))


def _reform(start, previous, measured, ok, width, outlier):
    """Re-form every curve (C, P, 2) from its measured points; see :func:`_smooth_displacement`.

    Measured points consistent with the fit keep their positions; the fit
    replaces lost and outlying ones. ``width`` 0 moves lost points with
    their neighbours and rejects nothing. Returns (positions (C, P, 2),
    measured-and-consistent (C, P) bool); a curve with no survivor keeps its
    previous positions.
    """
    positions = previous.copy()
    inliers = np.zeros(ok.shape, dtype=bool)
    if width == 0:
        for c in range(len(start)):
            fitted = _interpolate(previous[c], measured[c], ok[c])
            if fitted is not None:
                positions[c], inliers[c] = fitted, ok[c]
        return positions, inliers
    fitted, keep, done = _smooth_in_groups(start, measured, ok, width, outlier)
    if done.any():
        positions[done] = _along_from_fit(measured[done], fitted[done], keep[done])
        inliers[done] = keep[done]
    return positions, inliers


def _along_from_fit(measured, fitted, keep):
    """Inliers keep their measured motion across the curve and take the fit's along it.

    Optical flow measures motion across an edge well and motion along it
    badly (the aperture problem), so points slide along lids and lips. The
    fit fixes the sliding, but written back whole it would also add the
    smoother's bias across the curve (it rounds off the peak of an opening
    lip) to every later frame, where it accumulates. So only the component
    along the curve (the fit's local tangent) is taken from the fit. Lost
    and outlying points take the fit whole. (C, P, 2) arrays, (C, P) mask.
    """
    tangent = np.gradient(fitted, axis=1)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=2, keepdims=True), 1e-12)
    along = np.einsum("cij,cij->ci", fitted - measured, tangent)[..., None] * tangent
    return np.where(keep[..., None], measured + along, fitted)


def _interpolate(previous, measured, ok):
    """Without a shape model: measured points as they are, lost ones moved by
    their neighbours' displacement interpolated along the curve."""
    if not ok.any():
        return None
    index = np.arange(len(previous))
    moved = measured[ok] - previous[ok]
    result = measured.copy()
    for k in range(2):
        result[~ok, k] = previous[~ok, k] + np.interp(index[~ok], index[ok], moved[:, k])
    return result


@dataclass(frozen=True)
class FlowSettings:
    """:func:`track_curves`' options for one frame's step (:func:`flow_step`); pixels as there."""

    win_size: int
    max_level: int
    fb_threshold: float
    size: tuple
    smoothing: float
    outlier: float
    anchor: bool
    anchor_tolerance: float

    @property
    def lk(self) -> tuple:
        """(window, levels, forward-backward threshold, frame size), as :func:`_track` takes them."""
        return self.win_size, self.max_level, self.fb_threshold, self.size


@dataclass(frozen=True)
class FlowStart:
    """What tracking measures against: the first frame's grey image and points (OpenCV pixels).

    ``points`` (C, P, 2) are the curves' points, ``stable`` (k, 2) or None the stable points.
    """

    gray: np.ndarray
    points: np.ndarray
    stable: np.ndarray | None = None

    def first_frame(self) -> FlowFrame:
        """The tracking state of the first frame: every point where it starts, measured."""
        stable_valid = None if self.stable is None else np.ones(len(self.stable), dtype=bool)
        return FlowFrame(self.points, np.ones(self.points.shape[:2], dtype=bool), self.stable, stable_valid)


@dataclass(frozen=True)
class FlowFrame:
    """One frame's tracked points (OpenCV pixels): curves (C, P, 2), measured (C, P), stable (k, 2), (k,)."""

    points: np.ndarray
    valid: np.ndarray
    stable: np.ndarray | None = None
    stable_valid: np.ndarray | None = None


def flow_step(settings: FlowSettings, origin: FlowStart, gray_prev, gray, previous: FlowFrame) -> FlowFrame:
    """Track one frame on from the previous (:func:`track_curves`' step; the live pipeline's too).

    LK of the previous points into ``gray`` with a forward-backward check;
    with ``settings.anchor`` a track straight from ``origin`` corrects
    them; every curve is re-formed from its measured points (:func:`_reform`).
    Causal: it reads only the two frames and the start.
    """
    shape = origin.points.shape
    curve_count = int(np.prod(shape[:2]))
    # One LK call for the curves and the stable points: each point is tracked on its own, so
    # the results are the same as two calls, and the frames' pyramids are built once, not twice.
    together = previous.points.reshape(-1, 2) if origin.stable is None else \
        np.concatenate([previous.points.reshape(-1, 2), previous.stable])
    moved_all, ok_all = _track(gray_prev, gray, together, None, *settings.lk)
    moved, ok = moved_all[:curve_count], ok_all[:curve_count]
    # Only a point measured in the previous frame stays measured: a
    # re-formed estimate that happens to track follows whatever texture
    # is there (an occluder's edge), so it waits for the frame-0 anchor.
    measured, ok = moved.reshape(shape), ok.reshape(shape[:2]) & previous.valid
    if settings.anchor:
        guess, _ = _reform(origin.points, previous.points, measured, ok, settings.smoothing, settings.outlier)
        again, ok_again = _track(origin.gray, gray, origin.points.reshape(-1, 2), guess.reshape(-1, 2), *settings.lk)
        close = np.linalg.norm(again - guess.reshape(-1, 2), axis=1) <= settings.anchor_tolerance
        use = (ok_again & close).reshape(shape[:2])
        measured = np.where(use[..., None], again.reshape(shape), measured)
        ok = ok | use
    estimate, ok = _reform(origin.points, previous.points, measured, ok, settings.smoothing, settings.outlier)
    width, height = settings.size
    estimate[..., 0] = np.clip(estimate[..., 0], 0, width - 1)
    estimate[..., 1] = np.clip(estimate[..., 1], 0, height - 1)
    if origin.stable is None:
        return FlowFrame(estimate, ok)
    stable, stable_ok = _track_stable(origin.gray, gray, previous.stable, origin.stable, settings.lk,
                                      settings.anchor_tolerance, (moved_all[curve_count:], ok_all[curve_count:]))
    return FlowFrame(estimate, ok, stable, stable_ok)


def track_curves(video, curves, n_points: int = 16, *, win_size: int = 15, max_level: int = 3,
                 fb_threshold: float = 1.0, anchor: bool = True, anchor_tolerance: float = 4.0,
                 smoothing: float = 3.0, outlier: float = 2.0, stable=None, progress: bool = False) -> TrackedCurves:
    """Track pixel polylines drawn on frame 0 through a video (paper §4).

    Each curve is resampled to ``n_points`` points by arc length (eq. 1) and
    followed by pyramidal Lucas-Kanade; a point whose backward track misses
    is lost and re-formed from its curve's other points. With ``anchor``, a
    track straight from frame 0 replaces the estimate when it passes the same
    check, so frame-to-frame error does not accumulate and lost points return.

    Parameters
    ----------
    video : Video, path or frames
        Anything :func:`read_video` accepts (at least 2 frames).
    curves : sequence or dict of (n_i, 2) float
        Pixel polylines on frame 0 (n_i >= 2), a list or a name -> array map.
    n_points : int
        Points per curve, P.
    win_size, max_level : int
        LK window (pixels; 15 keeps both lips apart at a small face's mouth corners) and pyramid levels.
    fb_threshold, anchor_tolerance, outlier : float
        Pixels: forward-backward error that loses a point; largest frame-0
        correction; distance from the curve fit beyond which a point is lost.
    anchor, progress : bool
        Re-track from frame 0 for drift control; show a tqdm progress bar.
    smoothing : float
        Width (points) of the local-linear fit that re-forms lost points and
        removes sliding along the curve; 0 turns it off.
    stable : (k, 2) float, optional
        Frame-0 pixels of points that do not move with expression (nose, eye
        corners), tracked one by one so that :func:`~sketchrig_nb.video.retarget`
        can remove head motion.

    Returns
    -------
    TrackedCurves
        ``points`` (F, C, P, 2), ``valid`` (F, C, P), ``lost``, and ``stable`` (F, k, 2) when given.

    Raises
    ------
    ValueError
        A curve of fewer than 2 points or off frame 0, a one-frame video, bad settings.
    """
    video = read_video(video)
    names, polylines = _named_curves(curves)
    n_points = as_whole(n_points, "n_points (points tracked per curve)", 2, MAX_TRACKED_POINTS)
    win_size = as_whole(win_size, "win_size (pixels)", 3, 1000)
    max_level = as_whole(max_level, "max_level", 0, 16)
    fb_threshold = as_number(fb_threshold, "fb_threshold (pixels)", low=0, low_open=True)
    anchor_tolerance = as_number(anchor_tolerance, "anchor_tolerance (pixels)", low=0)
    outlier = as_number(outlier, "outlier (pixels)", low=0, low_open=True)
    smoothing = as_number(smoothing, "smoothing (points)", low=0)
    width, height = video.size
    stable_start = None
    if stable is not None:
        stable_start = np.asarray(stable, dtype=np.float64)
        if stable_start.ndim != 2 or stable_start.shape[1] != 2 or len(stable_start) < 2 \
                or not np.all(np.isfinite(stable_start)):
            raise InputError(f"stable must be finite (k, 2) pixels with k >= 2, got shape {np.shape(stable)}")
        polylines_all = [*polylines, stable_start]
    else:
        polylines_all = polylines
    for name, line in zip([*names, "stable"], polylines_all):
        outside = (line[:, 0] < 0) | (line[:, 0] > width) | (line[:, 1] < 0) | (line[:, 1] > height)
        if outside.any():
            raise InputError(f"curve {name!r} has {int(outside.sum())} point(s) off the {width}x{height} frame")
    # OpenCV puts pixel (i, j)'s centre at (j, i); the package (Camera,
    # render) at (j + 0.5, i + 0.5). Track in OpenCV's, report in ours.
    start = np.stack([resample(line, int(n_points)) for line in polylines]) - _HALF      # (C, P, 2)
    start[..., 0] = np.clip(start[..., 0], 0, width - 1)
    start[..., 1] = np.clip(start[..., 1], 0, height - 1)
    frames, shape = video.count, start.shape
    points = np.empty((frames, *shape))
    valid = np.zeros((frames, *shape[:2]), dtype=bool)
    settings = FlowSettings(win_size, max_level, fb_threshold, video.size, smoothing, outlier, anchor,
                            anchor_tolerance)
    gray_prev = video.gray(0)
    origin = FlowStart(gray_prev, start, None if stable_start is None else stable_start - _HALF)
    frame = origin.first_frame()
    stable_points = None if origin.stable is None else np.empty((frames, *origin.stable.shape))
    stable_ok = None if origin.stable is None else np.zeros((frames, len(origin.stable)), dtype=bool)
    steps = range(1, frames)
    if progress:
        from tqdm.auto import tqdm
        steps = tqdm(steps, desc="tracking", unit="frame")
    _record(frame, 0, (points, valid, stable_points, stable_ok))
    for f in steps:
        gray = video.gray(f)
        frame = flow_step(settings, origin, gray_prev, gray, frame)
        _record(frame, f, (points, valid, stable_points, stable_ok))
        gray_prev = gray
    info = {"method": "pyramidal Lucas-Kanade, forward-backward check", "win_size": win_size,
            "max_level": max_level, "fb_threshold": fb_threshold, "anchor": anchor,
            "anchor_tolerance": anchor_tolerance, "smoothing": smoothing, "outlier": outlier}
    return TrackedCurves(points + _HALF, valid, names, video.fps, video.size, info,
                         None if stable_points is None else stable_points + _HALF, stable_ok)


def _record(frame: FlowFrame, f: int, arrays) -> None:
    """Write one frame's state into :func:`track_curves`' (F, ...) arrays (points, valid, stable, stable_valid)."""
    points, valid, stable, stable_valid = arrays
    points[f], valid[f] = frame.points, frame.valid
    if stable is not None:
        stable[f], stable_valid[f] = frame.stable, frame.stable_valid


def _track_stable(gray_first, gray, previous, start, settings, anchor_tolerance, tracked):
    """One frame of stable points: frame-to-frame LK, corrected from frame 0; lost ones move with the rest.

    ``tracked`` is the frame-to-frame LK of ``previous`` ((k, 2) positions,
    (k,) ok), done with the curves' (:func:`track_curves`). Returns
    (positions (k, 2), measured (k,) bool). A lost point takes the median
    displacement of the measured ones (the head moves them alike), so it
    stays near its place until it is measured again.
    """
    moved, ok = tracked
    guess = np.where(ok[:, None], moved, previous)
    again, ok_again = _track(gray_first, gray, start, guess, *settings)
    use = ok_again & (np.linalg.norm(again - guess, axis=1) <= anchor_tolerance)
    out = np.where(use[:, None], again, moved)
    ok = ok | use
    if ok.any() and not ok.all():
        out[~ok] = previous[~ok] + np.median(out[ok] - previous[ok], axis=0)
    elif not ok.any():
        out = previous.copy()
    return out, ok



def draw_tracks(image, tracks: TrackedCurves, frame: int, thickness: int = 1, scale: int = 1) -> np.ndarray:
    """A copy of an (H, W, 3) uint8 image with one frame's curves drawn.

    Colours are BGR, as in :class:`Video` frames: curves are yellow
    polylines, measured points green, estimated (lost) points red. ``scale``
    enlarges the picture first (cubic) so that small faces can be inspected.
    """
    canvas = np.ascontiguousarray(image).copy()
    if scale != 1:
        canvas = cv2.resize(canvas, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
    for c in range(len(tracks.names)):
        pts = (tracks.points[frame, c] - _HALF) * scale + (scale - 1) / 2   # centres in OpenCV's pixels
        cv2.polylines(canvas, [np.round(pts * 16).astype(np.int32)], False, (0, 220, 255), thickness,
                      cv2.LINE_AA, shift=4)
        for p, ok in zip(pts, tracks.valid[frame, c]):
            cv2.circle(canvas, (int(round(p[0] * 16)), int(round(p[1] * 16))), 2 * 16 if scale > 1 else 16,
                       (0, 200, 0) if ok else (0, 0, 255), -1, cv2.LINE_AA, shift=4)
    return canvas


