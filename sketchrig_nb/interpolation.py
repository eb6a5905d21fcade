"""Curve interpolation between a reference and a target curve (paper §3.2.3).

Two curves with the same number of points ``n`` are interpolated by a
partial transformation α:

``"rotation"``
    Each segment j of the reference is carried onto the matching segment of
    the target by a rotation φ_j (axis from the cross product of the two
    segments, angle between them) and a scale s_j (eq. 6). The rotations are
    *relative*: φ_j assumes φ_1..φ_{j-1} have already been applied, so a
    partial transform applies α·φ_j (same axis, α times the angle) to every
    segment and 1 + α(s_j − 1) to its length, and the curve bends by α of its
    total turning (Figure 5b).
``"linear"``
    Points move straight to their targets, ``r_i + α (t_i − r_i)``, without
    regard to the segments' scale or rotation (Figure 5c): right for a blink,
    where the rotation method would stretch the curve (Figure 5a).

The paper picks ``"linear"`` when both endpoint pairs of the curves are within
10 pixels of each other (:func:`choose_method`) and lets the user override it.
"""
from __future__ import annotations

import numpy as np

from ._validation import InputError, as_points

__all__ = [
    "METHODS", "AUTO_THRESHOLD_PX", "rotation_between", "axis_angle_matrices", "rotate",
    "segment_rotations", "segment_scales", "choose_method", "CurveInterpolation",
]

METHODS = ("auto", "linear", "rotation")

#: The paper's rule: linear interpolation when both endpoint pairs are this close (pixels).
AUTO_THRESHOLD_PX = 10.0


# ----------------------------------------------------------------- rotations
def rotation_between(a, b) -> tuple[np.ndarray, float]:
    """The smallest rotation taking direction ``a`` (3,) onto direction ``b`` (3,).

    Returns
    -------
    axis : (3,) float
        Unit axis, ``a x b`` normalised (any perpendicular axis when the two
        are opposite; +z when either is zero or they are parallel).
    angle : float
        Radians in [0, π].
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        # A zero-length segment has no direction: it neither turns nor
        # passes a turn on.
        return np.array([0.0, 0.0, 1.0]), 0.0
    a, b = a / na, b / nb
    cross = np.cross(a, b)
    sine, cosine = np.linalg.norm(cross), float(np.dot(a, b))
    angle = float(np.arctan2(sine, cosine))
    if sine > 1e-12:
        return cross / sine, angle
    if cosine > 0:
        return np.array([0.0, 0.0, 1.0]), 0.0
    # Opposite directions: half a turn about any axis perpendicular to a.
    helper = np.eye(3)[np.argmin(np.abs(a))]
    axis = np.cross(a, helper)
    return axis / np.linalg.norm(axis), float(np.pi)


def axis_angle_matrices(axes, angles) -> np.ndarray:
    """Rotation matrices (m, 3, 3) from unit axes (m, 3) and angles (m,) radians (Rodrigues)."""
    axes = np.asarray(axes, dtype=np.float64).reshape(-1, 3)
    angles = np.asarray(angles, dtype=np.float64).reshape(-1)
    x, y, z = axes[:, 0], axes[:, 1], axes[:, 2]
    c, s = np.cos(angles), np.sin(angles)
    t = 1.0 - c
    matrices = np.empty((len(angles), 3, 3))
    matrices[:, 0, 0] = c + x * x * t
    matrices[:, 0, 1] = x * y * t - z * s
    matrices[:, 0, 2] = x * z * t + y * s
    matrices[:, 1, 0] = y * x * t + z * s
    matrices[:, 1, 1] = c + y * y * t
    matrices[:, 1, 2] = y * z * t - x * s
    matrices[:, 2, 0] = z * x * t - y * s
    matrices[:, 2, 1] = z * y * t + x * s
    matrices[:, 2, 2] = c + z * z * t
    return matrices


def rotate(vectors, axes, angles) -> np.ndarray:
    """Rotate vectors (k, 3) about unit axes (k, 3) by angles (k,) radians (Rodrigues).

    Cheaper than building matrices when each vector has its own rotation.
    """
    c = np.cos(angles)[:, None]
    s = np.sin(angles)[:, None]
    a, v = axes, vectors
    # a x v by components: np.cross costs several times more on small arrays.
    cross = np.column_stack([a[:, 1] * v[:, 2] - a[:, 2] * v[:, 1], a[:, 2] * v[:, 0] - a[:, 0] * v[:, 2],
                             a[:, 0] * v[:, 1] - a[:, 1] * v[:, 0]])
    dot = np.einsum("ij,ij->i", a, v)[:, None]
    return v * c + cross * s + a * (dot * (1.0 - c))


def _prefix_products(matrices: np.ndarray) -> np.ndarray:
    """Cumulative products P_j = M_j M_{j-1} ... M_0 of (m, 3, 3) matrices.

    A Hillis-Steele scan: log2(m) vectorised steps instead of m Python-level
    products, which is what makes a change of α cheap.
    """
    prefix = matrices.copy()
    step = 1
    while step < len(prefix):
        prefix[step:] = prefix[step:] @ prefix[:-step]
        step *= 2
    return prefix


def _check_pair(reference, target):
    reference = as_points(reference, "reference", min_count=2)
    target = as_points(target, "target", min_count=2)
    if reference.shape != target.shape:
        raise InputError(
            f"reference and target must have the same number of points, got {len(reference)} and "
            f"{len(target)}: resample the target to the reference's count first"
        )
    return reference, target


def segment_rotations(reference, target) -> tuple[np.ndarray, np.ndarray]:
    """Relative segment rotations φ_j of §3.2.3.

    φ_j rotates reference segment j, after φ_1..φ_{j-1} have been applied to
    it, onto the direction of target segment j.

    Parameters
    ----------
    reference, target : (n, 3) float
        Corresponding curves, world units.

    Returns
    -------
    axes : (n-1, 3) float
        Unit rotation axes (world frame).
    angles : (n-1,) float
        Radians.
    """
    reference, target = _check_pair(reference, target)
    edges_r, edges_t = np.diff(reference, axis=0), np.diff(target, axis=0)
    axes = np.zeros_like(edges_r)
    angles = np.zeros(len(edges_r))
    applied = np.eye(3)
    for j, (edge_r, edge_t) in enumerate(zip(edges_r, edges_t)):
        axes[j], angles[j] = rotation_between(applied @ edge_r, edge_t)
        applied = axis_angle_matrices(axes[j], angles[j])[0] @ applied
    return axes, angles


def segment_scales(reference, target) -> np.ndarray:
    """Segment scale changes s_j = ||t_{j+1} − t_j|| / ||r_{j+1} − r_j|| (eq. 6), shape (n-1,).

    Raises
    ------
    ValueError
        When a reference segment has zero length.
    """
    reference, target = _check_pair(reference, target)
    length_r = np.linalg.norm(np.diff(reference, axis=0), axis=1)
    if np.any(length_r <= 0):
        raise InputError("the reference curve has repeated points: resample it to regular spacing first")
    return np.linalg.norm(np.diff(target, axis=0), axis=1) / length_r


def choose_method(reference_pixels, target_pixels, threshold: float = AUTO_THRESHOLD_PX) -> str:
    """The paper's automatic choice: ``"linear"`` if both endpoint pairs are within ``threshold`` px.

    Parameters
    ----------
    reference_pixels, target_pixels : (n, 2) float
        The two curves projected to the image, in corresponding order.
    threshold : float
        Pixels (10 in the paper).
    """
    reference_pixels = as_points(reference_pixels, "reference_pixels", dim=2, min_count=2)
    target_pixels = as_points(target_pixels, "target_pixels", dim=2, min_count=2)
    start = np.linalg.norm(reference_pixels[0] - target_pixels[0])
    end = np.linalg.norm(reference_pixels[-1] - target_pixels[-1])
    return "linear" if max(start, end) <= threshold else "rotation"


# -------------------------------------------------------------- the facade
class CurveInterpolation:
    """The interpolated curve C(α) between a reference and a target (§3.2.3).

    Parameters
    ----------
    reference, target : (n, 3) float
        Corresponding curves, world units, n >= 2; reference segments must
        have non-zero length.
    method : {"linear", "rotation"}
        See the module docstring. ``"auto"`` is resolved by the caller with
        :func:`choose_method`, which needs a camera.

    Notes
    -----
    Everything that does not depend on α (segments, φ_j, s_j) is computed
    here; :meth:`frames` caches its result for the last α, so evaluating many
    vertices, or the same α twice, builds the chain once.
    """

    def __init__(self, reference, target, method: str = "rotation"):
        if method not in ("linear", "rotation"):
            raise InputError(f"method must be 'linear' or 'rotation' here, got {method!r}")
        self.reference, self.target = _check_pair(reference, target)
        self.method = method
        self.edges = np.diff(self.reference, axis=0)
        self.scales = segment_scales(self.reference, self.target)
        if method == "rotation":
            self.axes, self.angles = segment_rotations(self.reference, self.target)
        else:
            self.axes = np.tile([0.0, 0.0, 1.0], (len(self.edges), 1))
            self.angles = np.zeros(len(self.edges))
        # Rodrigues' parts that do not depend on the angle: R = I + sin·K + (1 − cos)·K².
        x, y, z = self.axes.T
        zero = np.zeros_like(x)
        self._skew = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                               np.stack([-y, x, zero], -1)], axis=1)
        self._skew2 = self._skew @ self._skew
        self._identity = np.broadcast_to(np.eye(3), self._skew.shape)
        self._edge_columns = self.edges[:, :, None]
        self._stretch = (self.scales - 1.0)[:, None]
        self._slide = self.target[0] - self.reference[0]
        for array in (self.reference, self.target, self.edges, self.scales, self.axes, self.angles):
            array.setflags(write=False)
        self._cache_alpha = None
        self._cache = None

    @property
    def n(self) -> int:
        return len(self.reference)

    def frames(self, alpha: float):
        """The curve and rotations at α, cached for the last α.

        Returns
        -------
        curve : (n, 3) float
            C(α), world units.
        before : (n-1, 3, 3) float
            ∏_{i<j} α·φ_i: the composed rotation of the segments before
            segment j (identity for j = 0), the first factor of eq. 7.
        angles : (n-1,) float
            α·θ_j, the angle of each segment's own partial rotation.
        """
        alpha = float(alpha)
        if alpha == self._cache_alpha:
            return self._cache
        m = len(self.edges)
        if self.method == "linear":
            curve = self.reference + alpha * (self.target - self.reference)
            before = np.broadcast_to(np.eye(3), (m, 3, 3))
            angles = self.angles
        else:
            angles = alpha * self.angles
            turns = self._identity + np.sin(angles)[:, None, None] * self._skew \
                + (1.0 - np.cos(angles))[:, None, None] * self._skew2
            upto = _prefix_products(turns)                                    # rotation through segment j
            before = np.empty_like(upto)
            before[0] = np.eye(3)
            before[1:] = upto[:-1]
            # Segment j of C(α): reference segment j rotated by ∏_{i<=j} α·φ_i
            # and scaled by 1 + α(s_j − 1); the start point slides linearly.
            steps = (upto @ self._edge_columns)[:, :, 0] * (1.0 + alpha * self._stretch)
            curve = np.empty((m + 1, 3))
            curve[0] = self.reference[0] + alpha * self._slide
            np.cumsum(steps, axis=0, out=curve[1:])
            curve[1:] += curve[0]
        self._cache_alpha, self._cache = alpha, (curve, before, angles)
        return self._cache

    def curve(self, alpha: float) -> np.ndarray:
        """C(α): (n, 3) world points; C(0) = reference, C(1) = target (to round-off)."""
        return self.frames(alpha)[0].copy()
