"""Temporal smoothing of tracked points that does not lag fast motion: the One-Euro filter.

Casiez, Roussel and Vogel, "1€ Filter: A Simple Speed-based Low-pass Filter
for Noisy Input in Interactive Systems", CHI 2012. Each coordinate is an
exponential low-pass filter whose cut-off rises with the signal's speed:

    f_c = min_cutoff + beta |dx/dt|,      alpha = 1 / (1 + fps / (2 pi f_c))

so a still point is smoothed hard (tracking jitter, a fraction of a pixel, is
removed) while a moving one passes almost unfiltered (a mouth opening in
three frames is not delayed). The speed itself is low-passed at
``d_cutoff``. It is causal (uses only past frames), so it works live too.

Compared with a Gaussian over frames (``animate(smoothing=)``), which lags
nothing but rounds off every peak, and a constant low-pass, which lags fast
motion by about fps / (2 pi f_c) frames, the One-Euro filter keeps a mouth's
openings and closings sharp.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .._validation import InputError, InputTypeError
from .tracking import TrackedCurves

__all__ = ["one_euro", "filter_tracks", "fuse_landmarks", "blend_landmarks", "blend_step", "detector_gain",
           "DETECTOR_GAIN"]


def _alpha(cutoff, fps):
    return 1.0 / (1.0 + fps / (2.0 * np.pi * cutoff))


def one_euro(signal, fps: float, min_cutoff: float = 1.0, beta: float = 0.1, d_cutoff: float = 1.0) -> np.ndarray:
    """One-Euro filter along the first axis of ``signal``.

    Parameters
    ----------
    signal : (F, ...) float
        Frames first; every other element is filtered on its own (use
        pixels, so that ``beta`` is per pixel per second).
    fps : float
        Frames per second.
    min_cutoff : float
        Cut-off (Hz) of a still signal: lower removes more jitter.
    beta : float
        Cut-off increase per unit of speed (Hz per pixel/s): higher lags
        fast motion less. 0.1 at 25 fps lets a lip moving 2 px a frame
        through with a cut-off of 6 Hz.
    d_cutoff : float
        Cut-off (Hz) of the speed estimate.

    Returns
    -------
    (F, ...) float64
        The filtered signal; its first frame is the input's.

    Raises
    ------
    ValueError
        For non-positive fps or cut-offs, negative beta, or non-finite input.
    """
    x = np.asarray(signal, dtype=np.float64)
    if not (fps > 0 and min_cutoff > 0 and d_cutoff > 0 and beta >= 0):
        raise InputError(f"need fps, min_cutoff, d_cutoff > 0 and beta >= 0; got {fps}, {min_cutoff}, "
                         f"{d_cutoff}, {beta}")
    if x.ndim == 0 or not np.all(np.isfinite(x)):
        raise InputError(f"signal must be a finite (F, ...) array, got shape {x.shape}")
    out = np.empty_like(x)
    out[0] = x[0]
    speed = np.zeros_like(x[0])
    a_d = _alpha(d_cutoff, fps)
    for f in range(1, len(x)):
        speed = a_d * (x[f] - out[f - 1]) * fps + (1 - a_d) * speed
        a = _alpha(min_cutoff + beta * np.abs(speed), fps)
        out[f] = a * x[f] + (1 - a) * out[f - 1]
    return out


def filter_tracks(tracks: TrackedCurves, min_cutoff: float = 1.0, beta: float = 0.1,
                  d_cutoff: float = 1.0) -> TrackedCurves:
    """A copy of ``tracks`` with every point's path (curves and stable points) One-Euro filtered.

    See :func:`one_euro` for the parameters; ``tracks.fps`` sets the time
    step. ``valid`` is unchanged and ``info["filter"]`` records the settings.
    """
    if not isinstance(tracks, TrackedCurves):
        raise InputTypeError(f"tracks must be TrackedCurves, got {type(tracks).__name__}")
    options = dict(fps=tracks.fps, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff)
    stable = None if tracks.stable is None else one_euro(tracks.stable, **options)
    info = {**tracks.info, "filter": {"one_euro": {k: float(v) for k, v in options.items()}}}
    return dataclasses.replace(tracks, points=one_euro(tracks.points, **options), stable=stable, info=info)


def fuse_landmarks(tracks: TrackedCurves, landmark_tracks: TrackedCurves, sigma: float = 12.0) -> TrackedCurves:
    """Optical-flow tracks with their slow drift taken out by per-frame detector landmarks.

    A complementary filter: the flow's frame-to-frame detail is kept, and the
    low-frequency part of (landmarks - flow), a Gaussian of ``sigma`` frames
    (zero phase, so it does not lag), is added back. Flow is precise from
    frame to frame but drifts (a lip gap falls pixels behind within a clip);
    the detector does not drift but jitters by a pixel from frame to frame.

    Parameters
    ----------
    tracks : TrackedCurves
        From :func:`~sketchrig_nb.video.track_curves` on curves placed by
        :func:`~sketchrig_nb.video.automatic_curves`.
    landmark_tracks : TrackedCurves
        :func:`~sketchrig_nb.video.curves_from_landmarks` of the detector's
        per-frame landmarks, with the same curve names and points per curve
        (point i of both is the same blend of the same landmarks at frame 0).
    sigma : float
        Frames; 12 (half a second at 25 fps) is slower than any lip motion.

    Returns
    -------
    TrackedCurves
        ``info["fused"]`` records ``sigma``; stable points are fused alike
        when both carry the same number.
    """
    from scipy.ndimage import gaussian_filter1d

    if not isinstance(tracks, TrackedCurves) or not isinstance(landmark_tracks, TrackedCurves):
        raise InputTypeError("tracks and landmark_tracks must be TrackedCurves")
    if not sigma > 0:
        raise InputError(f"sigma must be > 0 frames, got {sigma}")
    missing = [n for n in tracks.names if n not in landmark_tracks.names]
    if missing:
        raise InputError(f"landmark_tracks lack the curves {missing}")
    order = [landmark_tracks.names.index(n) for n in tracks.names]
    other = landmark_tracks.points[:, order]
    if other.shape != tracks.points.shape:
        raise InputError(f"landmark_tracks must match the tracks' (F, C, P, 2) = {tracks.points.shape}, "
                         f"got {other.shape}")

    def fused(flow, detected):
        gap = gaussian_filter1d(detected - flow, sigma, axis=0, mode="nearest")
        return flow + gap - gap[0]                 # frame 0 stays where the curves were placed

    stable = tracks.stable
    if stable is not None and landmark_tracks.stable is not None and landmark_tracks.stable.shape == stable.shape:
        stable = fused(stable, np.where(np.isfinite(landmark_tracks.stable), landmark_tracks.stable, stable))
    return dataclasses.replace(tracks, points=fused(tracks.points, other), stable=stable,
                               info={**tracks.info, "fused": {"landmarks_sigma": float(sigma)}})


#: :func:`blend_landmarks`' default gain: estimated from the clip (:func:`detector_gain`).
DETECTOR_GAIN = "auto"


def detector_gain(flow, detected, seen=None) -> float:
    """The steady-state Kalman gain of :func:`blend_landmarks`, estimated from the clip itself.

    Model: the true point moves as a random walk that the flow's step
    follows with an error of variance q per frame, and the detector sees it
    with white noise of variance r. The difference d_f = detected_f - flow_f
    then has steps with variance q + 2r and lag-one autocovariance -r (the
    detector's noise enters two neighbouring steps with opposite signs), so

        r = -cov(dd_f, dd_{f-1}),    q = var(dd_f) - 2 r,

    pooled over every point and coordinate. The steady-state gain of that
    filter is g = P / (P + r) with P = (q + sqrt(q^2 + 4 q r)) / 2 (the
    prior variance's fixed point). On the eleven GRID clips it comes out at
    0.7-1.0: the flow's steps err by about as much as the detector.

    Parameters
    ----------
    flow, detected : (F, ...) float
        The same points, tracked and detected, pixels.
    seen : (F, ...) bool, optional
        Where the detection is usable (broadcast to the points' shape
        without the last axis); steps touching an unusable frame are left out.

    Returns
    -------
    float in [0, 1]; 0.5 when the clip is too short (fewer than 4 frames) to tell.
    """
    flow, detected = np.asarray(flow, dtype=np.float64), np.asarray(detected, dtype=np.float64)
    if flow.shape != detected.shape:
        raise InputError(f"flow and detected must have one shape, got {flow.shape} and {detected.shape}")
    if len(flow) < 4:
        return 0.5
    ok = np.isfinite(detected).all(axis=-1)
    if seen is not None:
        ok &= np.broadcast_to(np.asarray(seen, bool), ok.shape)
    step = np.diff(detected - flow, axis=0)
    good = ok[1:] & ok[:-1]
    both = good[1:] & good[:-1]
    if both.sum() < 2:
        return 0.5
    var = float((step[1:][both] ** 2).mean())
    r = max(-float((step[1:][both] * step[:-1][both]).mean()), 0.0)
    q = max(var - 2.0 * r, 0.0)
    if q == 0.0:
        return 0.0
    prior = (q + np.sqrt(q * q + 4.0 * q * r)) / 2.0
    return float(prior / (prior + r))


def _blend(flow, detected, seen, gain):
    """Causal constant-gain blend: predict with the flow's step, correct towards the detection.

    flow, detected : (F, ...) pixels; seen : (F, ...) bool broadcastable to
    them, where the detection is usable. Returns (F, ...) float64.
    """
    out = np.empty_like(flow)
    out[0] = flow[0]
    for f in range(1, len(flow)):
        out[f] = blend_step(out[f - 1], flow[f] - flow[f - 1], detected[f], seen[f], gain)
    return out


def blend_step(previous, flow_step, detected, seen, gain) -> np.ndarray:
    """One frame of :func:`blend_landmarks`' filter: the previous estimate moved by the flow, pulled to the detection.

    ``previous``, ``flow_step`` and ``detected`` are (..., 2) pixels (the flow's
    motion since the previous frame; NaN detections count only where
    ``seen`` is False), ``seen`` broadcasts to them, ``gain`` is g in [0, 1].
    Returns p = (1 - g)(previous + flow_step) + g detected where seen, else
    the prediction. The offline filter and the live pipeline share it.
    """
    predicted = previous + flow_step
    return np.where(seen, (1.0 - gain) * predicted + gain * np.nan_to_num(detected), predicted)


def blend_landmarks(tracks: TrackedCurves, landmark_tracks: TrackedCurves, gain="auto") -> TrackedCurves:
    """Optical flow and per-frame detector landmarks fused by a constant-gain (alpha) filter.

    Each frame's estimate is predicted from the previous estimate plus the
    flow's frame-to-frame step (precise, but its errors add up into drift)
    and corrected towards that frame's detection (no drift, but a pixel of
    jitter and its own bias):

        p_f = (1 - g) (p_{f-1} + flow_f - flow_{f-1}) + g detected_f

    This is the steady-state Kalman filter of a random walk measured twice
    (the flow's step, the detection), with ``g`` set by the ratio of their
    noises, which :func:`detector_gain` estimates from the clip. The drift
    cannot build up: an error e decays as (1 - g)^n. It is causal, so it
    works live. Unlike :func:`fuse_landmarks` (a zero-phase
    Gaussian of the difference, which leaves several frames of drift in),
    the detector corrects every frame.

    Parameters
    ----------
    tracks : TrackedCurves
        Optical-flow tracks (:func:`~sketchrig_nb.video.track_curves`).
    landmark_tracks : TrackedCurves
        :func:`~sketchrig_nb.video.curves_from_landmarks` of the detector's
        landmarks on every frame: same curve names and points per curve,
        point i the same blend of landmarks as in ``tracks`` at frame 0.
        Frames where the detector found nothing (``valid`` False, or NaN
        stable points) are predicted from the flow alone.
    gain : float or "auto"
        g in [0, 1]: 0 is the flow alone, 1 the detector alone; ``"auto"``
        (default) estimates it from the clip for each curve and for the
        stable points (:func:`detector_gain`): the flow's errors differ by
        feature (a lid in a blink, where the flow drags the lower lid along).

    Returns
    -------
    TrackedCurves
        Fused ``points`` (and ``stable`` when both carry the same stable
        points); ``valid`` unchanged; ``info["fused"]`` records the gains (one per curve with "auto").
    """
    if not isinstance(tracks, TrackedCurves) or not isinstance(landmark_tracks, TrackedCurves):
        raise InputTypeError("tracks and landmark_tracks must be TrackedCurves")
    if not (gain == "auto" or (isinstance(gain, (int, float)) and 0.0 <= gain <= 1.0)):
        raise InputError(f"gain must be 'auto' or a number in [0, 1], got {gain!r}")
    missing = [n for n in tracks.names if n not in landmark_tracks.names]
    if missing:
        raise InputError(f"landmark_tracks lack the curves {missing}")
    order = [landmark_tracks.names.index(n) for n in tracks.names]
    other, seen = landmark_tracks.points[:, order], landmark_tracks.valid[:, order]
    if other.shape != tracks.points.shape:
        raise InputError(f"landmark_tracks must match the tracks' (F, C, P, 2) = {tracks.points.shape}, "
                         f"got {other.shape}")
    if gain == "auto":                       # per curve: the flow errs most on lids in a blink
        g = np.array([detector_gain(tracks.points[:, c], other[:, c], seen[:, c]) for c in range(len(order))])
    else:
        g = np.full(len(order), float(gain))
    points = _blend(tracks.points, other, seen[..., None], g[:, None, None])
    stable, info = tracks.stable, {"detector_gain": g.tolist() if gain == "auto" else float(gain)}
    if stable is not None and landmark_tracks.stable is not None and landmark_tracks.stable.shape == stable.shape:
        ok = np.isfinite(landmark_tracks.stable).all(axis=-1)
        g_stable = detector_gain(stable, landmark_tracks.stable, ok) if gain == "auto" else float(gain)
        stable = _blend(stable, landmark_tracks.stable, ok[..., None], g_stable)
        info["stable_gain"] = g_stable
    return dataclasses.replace(tracks, points=points, stable=stable, info={**tracks.info, "fused": info})
