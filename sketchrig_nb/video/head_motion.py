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

__all__ = ["HEAD_MODELS", "fit_head_motion", "remove_head_motion"]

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
        raise ValueError(model)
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
        raise ValueError(f"model must be one of {HEAD_MODELS}, got {model!r}")
    stable = np.asarray(stable, dtype=np.float64)
    if stable.ndim != 3 or stable.shape[2] != 2:
        raise ValueError(f"stable must be (F, k, 2) pixels, got shape {stable.shape}")
    valid = np.isfinite(stable).all(axis=2) if valid is None else np.asarray(valid, bool) & np.isfinite(stable).all(2)
    if valid.shape != stable.shape[:2]:
        raise ValueError(f"valid must be {stable.shape[:2]}, got {valid.shape}")
    if int(reference) != reference or not 0 <= reference < len(stable):
        raise ValueError(f"reference must be a frame index in 0..{len(stable) - 1}, got {reference}")
    need = _MIN_POINTS[model]
    if valid[reference].sum() < need:
        raise ValueError(f"the {model} model needs {need} stable points measured in frame {reference}, "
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
        raise ValueError(f"transforms must be ({len(points)}, 3, 3), got shape {transforms.shape}")
    if points.shape[-1] != 2:
        raise ValueError(f"points must end in 2 pixel coordinates, got shape {points.shape}")
    out = np.empty_like(points)
    for f in range(len(points)):
        out[f] = _apply(np.linalg.inv(transforms[f]), points[f])
    return out
