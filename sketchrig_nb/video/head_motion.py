"""Head motion fitted to points that do not move with expression, and removed before eq. 8.

The paper's eq. 8 applies a tracked curve's change from frame 0 to the
mesh's curve. In real footage that change holds the head's motion as well
as the expression: a speaker's nose drifts ten pixels over three seconds,
and eq. 8 turns that into lip and brow motion. Here a 2-D transform per
frame is fitted to *stable* points (the nose and the eye corners, from the
detector or tracked with the curves) and undone on every curve point before
its change is taken, so that only motion relative to the head is retargeted.

Models (``model=``):

``"similarity"``
    rotation in the image plane, uniform scale, translation (4 parameters):
    a head moving in and across the view, rolling.
``"affine"``
    adds the first-order effect of turning (yaw) and nodding (pitch) in
    perspective: the face's plane foreshortens along one direction, which a
    similarity cannot express and which shows as the mouth narrowing or the
    lip gap shrinking. Six parameters.
``"homography"``
    the face as a plane seen in full perspective (8 parameters); needs the
    stable points to be well spread, and over-fits with few of them.

The stable points are not coplanar (the nose tip stands out of the eye
corners' plane), so a nod also moves the nose tip against the eyes; a
robust fit (dropping, one by one, points the others predict badly) keeps
the fit from following one bad point.
"""
from __future__ import annotations

import numpy as np

from .._validation import InputError

__all__ = ["HEAD_MODELS", "fit_head_motion", "remove_head_motion", "fit_head_pose", "remove_head_motion_perspective",
           "stabilise_perspective", "HEAD_POSE_LANDMARKS_68"]

#: Transform models :func:`fit_head_motion` fits.
HEAD_MODELS = ("similarity", "affine", "homography")

_MIN_POINTS = {"similarity": 2, "affine": 3, "homography": 4}


def _design(src, model):
    """Linear system A p = b for one frame's transform parameters."""
    x, y = src[:, 0], src[:, 1]
    one, zero = np.ones_like(x), np.zeros_like(x)
    if model == "similarity":         # [a -b tx; b a ty]
        rows = [np.stack([x, -y, one, zero], 1), np.stack([y, x, zero, one], 1)]
    elif model == "affine":
        rows = [np.stack([x, y, one, zero, zero, zero], 1), np.stack([zero, zero, zero, x, y, one], 1)]
    else:
        raise InputError(model)
    return np.concatenate(rows)


def _matrix(p, model):
    if model == "similarity":
        a, b, tx, ty = p
        return np.array([[a, -b, tx], [b, a, ty], [0.0, 0.0, 1.0]])
    return np.array([[p[0], p[1], p[2]], [p[3], p[4], p[5]], [0.0, 0.0, 1.0]])


def _fit(src, dst, model):
    """3x3 transform taking src (k, 2) to dst (k, 2) by least squares."""
    if model == "homography":
        import cv2
        matrix, _ = cv2.findHomography(src, dst, 0)
        return np.eye(3) if matrix is None else matrix / matrix[2, 2]
    a = _design(src, model)
    b = np.concatenate([dst[:, 0], dst[:, 1]])
    p, *_ = np.linalg.lstsq(a, b, rcond=None)
    return _matrix(p, model)


def _apply(matrix, points):
    """Apply a 3x3 transform to (..., 2) pixels."""
    h = points @ matrix[:2, :2].T + matrix[:2, 2]
    w = points @ matrix[2, :2] + matrix[2, 2]
    return h / w[..., None]


def _robust_fit(src, dst, model):
    """Least squares, dropping one by one the point that the others predict worst.

    A least-squares fit spreads one bad point's error over all, so residuals
    of the full fit hide it; each point is instead judged by the fit to the
    other points (leave one out). The worst is dropped while its error
    exceeds 1 px and twice the median of the others', at most a third
    of the points.
    """
    keep = np.ones(len(src), dtype=bool)
    for _ in range(len(src) // 3):
        if keep.sum() <= _MIN_POINTS[model] + 1:
            break
        kept = np.flatnonzero(keep)
        error = np.empty(len(kept))
        for j, i in enumerate(kept):
            others = kept[kept != i]
            error[j] = np.linalg.norm(_apply(_fit(src[others], dst[others], model), src[i]) - dst[i])
        worst = int(np.argmax(error))
        if error[worst] <= max(2.0 * np.median(np.delete(error, worst)), 1.0):
            break
        keep[kept[worst]] = False
    return _fit(src[keep], dst[keep], model)


def fit_head_motion(stable, valid=None, model: str = "similarity", reference: int = 0) -> np.ndarray:
    """Per-frame transforms taking the reference frame's stable points to each frame's.

    Parameters
    ----------
    stable : (F, k, 2) float
        Pixels of k stable points per frame (nose, eye corners).
    valid : (F, k) bool, optional
        Which points were measured in each frame; all by default. A frame
        with too few measured points (2 for a similarity, 3 affine, 4
        homography) repeats the previous frame's transform.
    model : {"similarity", "affine", "homography"}
        See the module docstring.
    reference : int
        The frame whose transform is the identity.

    Returns
    -------
    (F, 3, 3) float64
        M_f with p_f ~ M_f p_reference for a point fixed on the head.

    Raises
    ------
    ValueError
        For an unknown model, bad shapes or too few points in the reference frame.
    """
    if model not in HEAD_MODELS:
        raise InputError(f"model must be one of {HEAD_MODELS}, got {model!r}")
    stable = np.asarray(stable, dtype=np.float64)
    if stable.ndim != 3 or stable.shape[2] != 2:
        raise InputError(f"stable must be (F, k, 2) pixels, got shape {stable.shape}")
    valid = np.isfinite(stable).all(axis=2) if valid is None else np.asarray(valid, bool) & np.isfinite(stable).all(2)
    if valid.shape != stable.shape[:2]:
        raise InputError(f"valid must be {stable.shape[:2]}, got {valid.shape}")
    if int(reference) != reference or not 0 <= reference < len(stable):
        raise InputError(f"reference must be a frame index in 0..{len(stable) - 1}, got {reference}")
    need = _MIN_POINTS[model]
    if valid[reference].sum() < need:
        raise InputError(f"the {model} model needs {need} stable points measured in frame {reference}, "
                         f"got {int(valid[reference].sum())}")
    out = np.repeat(np.eye(3)[None], len(stable), axis=0)
    previous = np.eye(3)
    for f in range(len(stable)):
        both = valid[f] & valid[reference]
        if f != reference and both.sum() >= need:
            previous = _robust_fit(stable[reference, both], stable[f, both], model)
        out[f] = np.eye(3) if f == reference else previous
    return out


def remove_head_motion(points, transforms) -> np.ndarray:
    """Points of every frame carried back into the reference frame's head position.

    Parameters
    ----------
    points : (F, ..., 2) float
        Pixels per frame (e.g. ``TrackedCurves.points``, (F, C, P, 2)).
    transforms : (F, 3, 3) float
        From :func:`fit_head_motion`.

    Returns
    -------
    (F, ..., 2) float64
        M_f^-1 p_f: where each point would be had the head stayed as in the
        reference frame; only expression moves them.
    """
    points = np.asarray(points, dtype=np.float64)
    transforms = np.asarray(transforms, dtype=np.float64)
    if transforms.ndim != 3 or transforms.shape[1:] != (3, 3) or len(transforms) != len(points):
        raise InputError(f"transforms must be ({len(points)}, 3, 3), got shape {transforms.shape}")
    if points.shape[-1] != 2:
        raise InputError(f"points must end in 2 pixel coordinates, got shape {points.shape}")
    out = np.empty_like(points)
    for f in range(len(points)):
        out[f] = _apply(np.linalg.inv(transforms[f]), points[f])
    return out


# ------------------------------------------------------------------ the head as a 3-D body, seen in perspective
def _pinhole(width, height, focal):
    return np.array([[focal, 0.0, width / 2.0], [0.0, focal, height / 2.0], [0.0, 0.0, 1.0]])


def fit_head_pose(stable, model, image_size, focal=None, valid=None):
    """The head's rotation and translation per frame (OpenCV camera axes: x right, y down, z forward).

    Parameters
    ----------
    stable : (F, k, 2) float
        Stable points' pixels (package convention: centres at +0.5).
    model : (k, 3) float
        The same points on a 3-D face, in any right-handed units (ICT: cm),
        x right, y up, z towards the viewer (a mesh's usual front view).
    image_size : (width, height)
    focal : float, optional
        Focal length in pixels; 2 x width by default (a 28-degree view, a
        typical talking-head shot; a wrong guess mainly scales the depth).
    valid : (F, k) bool, optional

    Returns
    -------
    rotations : (F, 3, 3), translations : (F, 3)
        X_camera = R_f X_model' + t_f, with X_model' = model in OpenCV axes.
    """
    import cv2
    stable = np.asarray(stable, dtype=np.float64)
    model = np.asarray(model, dtype=np.float64) * [1.0, -1.0, -1.0]      # to OpenCV's axes (a 180-degree turn)
    if model.shape != (stable.shape[1], 3):
        raise InputError(f"model must be ({stable.shape[1]}, 3), got shape {model.shape}")
    width, height = image_size
    matrix = _pinhole(width, height, 2.0 * width if focal is None else float(focal))
    valid = np.isfinite(stable).all(axis=2) if valid is None else np.asarray(valid, bool) & np.isfinite(stable).all(2)
    rotations, translations = np.empty((len(stable), 3, 3)), np.empty((len(stable), 3))
    guess = None
    for f in range(len(stable)):
        guess = head_pose_step(model, stable[f], valid[f], matrix, guess)
        if guess is None:
            raise InputError(f"frame {f}: fewer than 6 stable points measured before any pose was found")
        rotations[f], translations[f] = cv2.Rodrigues(guess[0])[0], guess[1].ravel()
    return rotations, translations, matrix


def head_pose_step(model, stable, valid, matrix, guess):
    """One frame of :func:`fit_head_pose`: the head's (rvec, tvec) from the previous frame's.

    ``model`` (k, 3) in OpenCV axes, ``stable`` (k, 2) package pixels,
    ``valid`` (k,) bool, ``matrix`` (3, 3) the pinhole, ``guess`` the
    previous (rvec, tvec) or None. With fewer than 6 points measured the
    guess is kept (None before any pose). The offline fit and the live
    pipeline share it: causal, one frame at a time.
    """
    import cv2
    keep = valid
    if keep.sum() < 6:
        return guess
    pixels = stable[keep] - 0.5
    if guess is None:
        _, rvec, tvec = cv2.solvePnP(model[keep], pixels, matrix, None, flags=cv2.SOLVEPNP_SQPNP)
    else:
        rvec, tvec = guess
    _, rvec, tvec = cv2.solvePnP(model[keep], pixels, matrix, None, rvec.copy(), tvec.copy(),
                                 useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
    return rvec, tvec


def remove_head_motion_perspective(points, depth_points, rotations, translations, matrix, reference: int = 0):
    """Tracked points with the image motion a rigid 3-D head would cause removed.

    Each point of the reference frame is lifted onto the head (its ray cut at
    its own depth, interpolated along its curve's 3-D points: a mouth corner
    lies a centimetre behind the lips' middle, which a turn of 6 degrees
    shows as 2 px of false motion at a single depth), carried by the head's motion
    to frame f and projected: the image motion that head motion alone gives
    it, with the perspective (a turn moves the near mouth corner more than
    the far one, a nod shortens the lip gap). That motion is subtracted.

    Parameters
    ----------
    points : (F, C, P, 2) float
        Tracked pixels.
    depth_points : list of C (m_c, 3) float
        Points of each curve on the 3-D face (model axes, as for :func:`fit_head_pose`).
    rotations, translations, matrix
        From :func:`fit_head_pose`.
    reference : int

    Returns
    -------
    (F, C, P, 2) float64
        p_f - (head-only position in frame f) + p_reference.
    """
    points = np.asarray(points, dtype=np.float64)
    out = np.empty_like(points)
    for c in range(points.shape[1]):
        on_head = lift_to_head(points[reference, c], depth_points[c], rotations[reference], translations[reference],
                               matrix)
        for f in range(len(points)):
            out[f, c] = points[f, c] - head_only_pixels(on_head, rotations[f], translations[f], matrix) \
                + points[reference, c]
    return out


def lift_to_head(pixels, depth_points, rotation, translation, matrix) -> np.ndarray:
    """(P, 3) points on the head (model frame, OpenCV axes) under a curve's reference pixels.

    Each pixel's ray is cut at its own depth, interpolated along the
    curve's 3-D points ``depth_points`` (m, 3), model axes, seen at the head
    pose (``rotation`` (3, 3), ``translation`` (3,)); see
    :func:`remove_head_motion_perspective`. Done once per curve, offline or live.
    """
    depth = _depths_along(((np.asarray(depth_points, dtype=np.float64) * [1.0, -1.0, -1.0]) @ rotation.T
                           + translation)[:, 2], len(pixels))
    rays = np.c_[pixels - 0.5, np.ones(len(pixels))] @ np.linalg.inv(matrix).T
    return (rays * (depth[:, None] / rays[:, 2:3]) - translation) @ rotation   # rows: R^T (X - t)


def head_only_pixels(on_head, rotation, translation, matrix) -> np.ndarray:
    """(P, 2) package pixels where head motion alone (``rotation``, ``translation``) puts ``on_head``."""
    projected = (on_head @ rotation.T + translation) @ matrix.T
    return projected[:, :2] / projected[:, 2:3] + 0.5


def stabilise_perspective(tracks, landmarks_3d, reference: int = 0, focal=None):
    """Tracks (68-point names) with a rigid 3-D head's motion removed (:func:`remove_head_motion_perspective`).

    Parameters
    ----------
    tracks : TrackedCurves
        With ``stable`` holding the :data:`~sketchrig_nb.video.STABLE_LANDMARKS_68`
        points and curve names of :data:`~sketchrig_nb.video.FEATURE_NAMES`.
    landmarks_3d : (68, 3) float
        The 68 landmarks on a 3-D face (e.g. ICT's ``rig.rest_vertices[rig.landmarks]``).
    reference : int
    focal : float, optional
        Focal length in pixels (see :func:`fit_head_pose`).

    Returns
    -------
    TrackedCurves
        The corrected points, ``stable`` dropped (so ``retarget``'s default
        does not remove the motion twice), ``info["head_motion"]`` set.
    """
    import dataclasses

    from .detect import STABLE_LANDMARKS_68
    from .landmarks import LANDMARK_LAYOUTS
    if tracks.stable is None or tracks.stable.shape[1] != len(STABLE_LANDMARKS_68):
        raise InputError("tracks need the 13 stable points of STABLE_LANDMARKS_68 (automatic_curves gives them)")
    landmarks_3d = np.asarray(landmarks_3d, dtype=np.float64)
    if landmarks_3d.shape != (68, 3):
        raise InputError(f"landmarks_3d must be (68, 3), got shape {landmarks_3d.shape}")
    spec = LANDMARK_LAYOUTS["68"]["curves"]
    unknown = [n for n in tracks.names if n not in spec]
    if unknown:
        raise InputError(f"curves {unknown} are not 68-point layout curves")
    size = tracks.image_size
    if size is None:
        raise InputError("tracks.image_size is needed for the camera's principal point")
    rotations, translations, matrix = _head_pose(tracks, landmarks_3d, size, focal)
    depth = [landmarks_3d[spec[n]] for n in tracks.names]
    points = remove_head_motion_perspective(tracks.points, depth, rotations, translations, matrix, reference)
    return dataclasses.replace(tracks, points=points, stable=None, stable_valid=None,
                               info={**tracks.info, "head_motion": "perspective (rigid 3-D head, PnP)"})


#: The stable points the rigid head is fitted to: the nose bridge and tip
#: (27-30) and the eye corners. The nostrils (31-35), tracked with them,
#: are left out: a smile or an opening jaw moves them (on ICT by up to
#: 5 px in the mesh view at 0.8, twice as much as any point here), and a
#: head fitted to them nods with the mouth.
HEAD_POSE_LANDMARKS_68 = (27, 28, 29, 30, 36, 39, 42, 45)


def _head_pose(tracks, landmarks_3d, size, focal):
    """:func:`fit_head_pose` on the :data:`HEAD_POSE_LANDMARKS_68` among the tracks' stable points."""
    from .detect import STABLE_LANDMARKS_68
    columns = [STABLE_LANDMARKS_68.index(k) for k in HEAD_POSE_LANDMARKS_68]
    valid = None if tracks.stable_valid is None else tracks.stable_valid[:, columns]
    return fit_head_pose(tracks.stable[:, columns], landmarks_3d[list(HEAD_POSE_LANDMARKS_68)], size, focal, valid)


def _depths_along(depths, count):
    """(count,) values of a polyline's per-vertex ``depths`` at evenly spaced fractions of its vertex index.

    Tracked points sit at even arc-length fractions of their curve; the
    landmarks of the 68-point curves are about evenly spaced, so the vertex
    index stands in for arc length.
    """
    depths = np.asarray(depths, dtype=np.float64)
    return np.interp(np.linspace(0.0, len(depths) - 1.0, count), np.arange(len(depths)), depths)
