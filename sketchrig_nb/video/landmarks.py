"""Facial-feature curves from landmark layouts (Multi-PIE 68, MediaPipe face mesh).

Side convention: ``_L`` and ``_R`` name the *subject's* left and right, as
ARKit's ``eyeBlink_L`` does. In an unmirrored frontal video the subject's
left side is on the image's right. Every named curve runs from its image-left
end to its image-right end. Landmark arrays are taken as given (package
pixels, see :mod:`sketchrig_nb.video.reading`).
"""
from __future__ import annotations

import numpy as np

from .._validation import InputError
from ..curves import arc_length_parameters
from .tracking import TrackedCurves

__all__ = ["FEATURE_NAMES", "LANDMARK_LAYOUTS", "curves_from_landmarks", "fixed_blend_weights", "inner_lip_gap",
           "INNER_LIP_PAIRS_68"]

#: The feature curves every landmark layout provides, in this order.
FEATURE_NAMES = ("brow_R", "brow_L", "upper_lid_R", "lower_lid_R", "upper_lid_L", "lower_lid_L",
                 "outer_upper_lip", "outer_lower_lip", "inner_upper_lip", "inner_lower_lip", "chin")

#: Landmark index lists per layout; each curve runs image-left to image-right.
#:
#: ``"68"``: the Multi-PIE 68-point markup (iBUG 300-W; dlib, OpenFace, FAN
#: and ICT-FaceKit's ``idx_to_landmark_verts``), 0-based: jaw 0-16, the
#: subject's right brow 17-21 (outer to inner), left brow 22-26 (inner to
#: outer), nose 27-35, right eye 36-41 (36 outer corner, 37-38 upper lid,
#: 39 inner corner, 40-41 lower lid), left eye 42-47 (42 inner corner, 43-44
#: upper, 45 outer corner, 46-47 lower), outer lips 48-59 (48 and 54 the
#: corners, 49-53 upper, 55-59 lower), inner lips 60-67 (60 and 64 the
#: corners, 61-63 upper, 65-67 lower). ``"chin"`` is the jaw line's lower
#: part, 5-11 (8 the chin's tip): it follows the jaw's rotation, which the
#: lips alone cannot tell from the lips' own motion (on ICT, for the same
#: lower-lip motion, jawOpen moves the chin 0.64 as far, mouthLowerDown
#: 0.35).
#:
#: ``"mediapipe"``: MediaPipe Face Mesh (468 points, 478 with irises), from
#: the edge lists ``FACEMESH_LIPS``, ``FACEMESH_LEFT_EYE``,
#: ``FACEMESH_RIGHT_EYE``, ``FACEMESH_LEFT_EYEBROW`` and
#: ``FACEMESH_RIGHT_EYEBROW`` of ``mediapipe/python/solutions/
#: face_mesh_connections.py``, chained into polylines. MediaPipe's LEFT is the
#: subject's left, as here. Brows use the upper edge of each brow's two rows
#: (70-63-105-66-107 and 336-296-334-293-300); the chin is the stretch of
#: ``FACEMESH_FACE_OVAL`` between 136 and 365 (the 68-point 5 and 11).
LANDMARK_LAYOUTS = {
    "68": {
        "count": (68,),
        # Nose bridge, tip, nostrils and eye corners: they do not move with expression.
        "stable": [27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45],
        "curves": {
            "brow_R": [17, 18, 19, 20, 21],
            "brow_L": [22, 23, 24, 25, 26],
            "upper_lid_R": [36, 37, 38, 39],
            "lower_lid_R": [36, 41, 40, 39],
            "upper_lid_L": [42, 43, 44, 45],
            "lower_lid_L": [42, 47, 46, 45],
            "outer_upper_lip": [48, 49, 50, 51, 52, 53, 54],
            "outer_lower_lip": [48, 59, 58, 57, 56, 55, 54],
            "inner_upper_lip": [60, 61, 62, 63, 64],
            "inner_lower_lip": [60, 67, 66, 65, 64],
            "chin": [5, 6, 7, 8, 9, 10, 11],
        },
    },
    "mediapipe": {
        "count": (468, 478),
        "stable": [6, 197, 195, 5, 4, 1, 98, 327, 33, 133, 362, 263],
        "curves": {
            "brow_R": [70, 63, 105, 66, 107],
            "brow_L": [336, 296, 334, 293, 300],
            "upper_lid_R": [33, 246, 161, 160, 159, 158, 157, 173, 133],
            "lower_lid_R": [33, 7, 163, 144, 145, 153, 154, 155, 133],
            "upper_lid_L": [362, 398, 384, 385, 386, 387, 388, 466, 263],
            "lower_lid_L": [362, 382, 381, 380, 374, 373, 390, 249, 263],
            "outer_upper_lip": [61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291],
            "outer_lower_lip": [61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291],
            "inner_upper_lip": [78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308],
            "inner_lower_lip": [78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308],
            "chin": [136, 150, 149, 176, 148, 152, 377, 400, 378, 379, 365],
        },
    },
}



def curves_from_landmarks(landmarks, layout: str = "68", n_points: int = 16, fps: float = 25.0,
                          image_size=None, names=None) -> TrackedCurves:
    """Named feature curves from per-frame landmarks another tool produced.

    Each curve of :data:`LANDMARK_LAYOUTS` is resampled to ``n_points``
    points at fixed positions between its landmarks (arc-length spacing of
    frame 0), so a point is the same blend of the same two landmarks in
    every frame and its change from frame 0 is a real motion (eq. 8).

    Parameters
    ----------
    landmarks : (F, N, 2) or (F, N, 3) float
        Pixels per frame (a third coordinate, depth, is dropped). N = 68 for
        ``layout="68"``, 468 or 478 for ``"mediapipe"``. NaN marks a
        landmark the detector missed; its curves are lost in that frame and
        carry their previous positions.
    layout : {"68", "mediapipe"}
    n_points : int
        Points per curve, P.
    fps : float
    image_size : (width, height), optional
        When given, coordinates are taken as normalised to [0, 1]
        (MediaPipe's output) and scaled to pixels.
    names : sequence of str, optional
        A subset of :data:`FEATURE_NAMES`; all by default.

    Returns
    -------
    TrackedCurves
        With ``stable`` set to the layout's nose and eye-corner landmarks,
        so that :func:`~sketchrig_nb.video.retarget` removes head motion.

    Raises
    ------
    ValueError
        For an unknown layout or landmark arrays of the wrong shape.
    """
    if layout not in LANDMARK_LAYOUTS:
        raise InputError(f"layout must be one of {sorted(LANDMARK_LAYOUTS)}, got {layout!r}")
    spec = LANDMARK_LAYOUTS[layout]
    array = np.array(landmarks, dtype=np.float64)
    if array.ndim == 2:
        array = array[None]
    if array.ndim != 3 or array.shape[1] not in spec["count"] or array.shape[2] not in (2, 3):
        raise InputError(f"layout {layout!r} needs landmarks of shape (F, {' or '.join(map(str, spec['count']))}, "
                         f"2 or 3), got {np.shape(landmarks)}")
    if int(n_points) != n_points or n_points < 2:
        raise InputError(f"n_points must be a whole number >= 2, got {n_points}")
    array = array[..., :2]
    if image_size is not None:
        array = array * np.asarray(image_size, dtype=np.float64)
    names = FEATURE_NAMES if names is None else tuple(names)
    unknown = [n for n in names if n not in spec["curves"]]
    if unknown:
        raise InputError(f"unknown curve names {unknown}; layouts provide {list(FEATURE_NAMES)}")
    frames = len(array)
    points = np.empty((frames, len(names), int(n_points), 2))
    valid = np.zeros((frames, len(names), int(n_points)), dtype=bool)
    for c, name in enumerate(names):
        chain = array[:, spec["curves"][name]]                                   # (F, k, 2)
        points[:, c], valid[:, c] = _fixed_blend(chain, int(n_points), name)
    # Stable points (nose, eye corners) let retarget remove head motion; NaN where missed.
    stable = array[:, spec["stable"]]
    return TrackedCurves(points, valid, names, fps,
                         None if image_size is None else tuple(int(v) for v in image_size),
                         {"method": f"landmarks, layout {layout}"}, stable, np.isfinite(stable).all(axis=2))


def fixed_blend_weights(reference, n_points):
    """Where n_points at even arc length lie on a landmark chain (k, 2): (segment (P,) int, weight (P, 1)).

    Point i is ``(1 - weight[i]) chain[segment[i]] + weight[i] chain[segment[i] + 1]``
    in every frame, so it stays the same blend of the same two landmarks
    (:func:`curves_from_landmarks`, and the live pipeline's detections).
    """
    knots = arc_length_parameters(reference)
    t = np.linspace(0.0, 1.0, n_points)
    segment = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    span = np.maximum(knots[segment + 1] - knots[segment], 1e-12)
    return segment, np.clip((t - knots[segment]) / span, 0.0, 1.0)[:, None]


def _fixed_blend(chain, n_points, name):
    """Sample a landmark chain (F, k, 2) at frame-0 arc-length fractions; carry missing frames."""
    ok = np.all(np.isfinite(chain), axis=(1, 2))
    if not ok.any():
        raise InputError(f"curve {name!r} has no frame in which all its landmarks are finite")
    segment, weight = fixed_blend_weights(chain[int(np.argmax(ok))], n_points)
    sampled = (1 - weight) * chain[:, segment] + weight * chain[:, segment + 1]
    # Missing frames carry the last good curve (or the first good one at the start).
    last = int(np.argmax(ok))
    for f in range(len(chain)):
        if ok[f]:
            last = f
        else:
            sampled[f] = sampled[last]
    return sampled, np.repeat(ok[:, None], n_points, axis=1)


#: The inner lips' facing landmarks of the 68-point markup: 61-63 above, 67-65 below.
INNER_LIP_PAIRS_68 = ((61, 67), (62, 66), (63, 65))


def inner_lip_gap(points) -> np.ndarray:
    """(F,) the mean distance of the facing inner-lip landmarks (:data:`INNER_LIP_PAIRS_68`).

    ``points`` is (F, 68, 2) pixels from a detector or (F, 68, 3) vertices
    of a face at its landmarks (``rig.deform(x)[ids]``); units are theirs.
    The measure a lip-sync is judged by: it opens when the mouth does, whatever shapes open it.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3 or points.shape[1] != 68 or points.shape[2] not in (2, 3):
        raise InputError(f"points must be (F, 68, 2 or 3) landmarks, got shape {points.shape}")
    upper, lower = [a for a, _ in INNER_LIP_PAIRS_68], [b for _, b in INNER_LIP_PAIRS_68]
    return np.linalg.norm(points[:, upper] - points[:, lower], axis=-1).mean(axis=1)
