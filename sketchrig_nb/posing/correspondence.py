"""Pairing reference points with the drawn target, and its derivative.

The paper (§3.1) pairs point i of the reference with the target point at
arc-length fraction (i-1)/(n-1), placed at the reference point's distance
from the camera, once, before the solve (:func:`fixed_targets`).

``reprojected_residual`` re-establishes that pairing from the *posed*
curve: point i pairs with the target at the fraction s_i(x) of the arc
length that the posed reference has in the image at i, at the posed point's
own distance r_i(x) from the eye:

    t_i(x) = eye + r_i(x) * ray(T(s_i(x))),    f_i(x) = p_i(x) - t_i(x)

so that sum_i ||f_i|| is eq. 2 with the pairing of the current pose, and
its zero set is exactly "the posed curve lies on the drawn curve, spread as
the pose spreads it". Its Jacobian is computed in closed form through the
projection, the arc lengths and the ray directions, so Gauss-Newton on it
converges in a few steps where alternating "solve, re-pair" creeps.
"""
from __future__ import annotations

import math

import numpy as np

from .._validation import InputError
from ..camera import Camera
from . import _kernels

__all__ = ["CameraModel", "TargetCurve", "target_curves", "fixed_targets", "reprojected_residual",
           "reprojected_targets", "reprojected_distances"]


def _norms(vectors):
    """Row norms of (..., k) arrays; cheaper than np.linalg.norm on small arrays."""
    return np.sqrt(np.einsum("...k,...k->...", vectors, vectors))


class CameraModel:
    """The parts of a :class:`Camera` the pairing needs, unpacked once."""

    def __init__(self, camera: Camera):
        # A writable copy: Camera's arrays are read-only, and numba compiles (slowly) a
        # second version of every kernel for a read-only argument.
        self.eye = np.array(camera.position, dtype=np.float64)
        self.rotation = np.array(camera.rotation, dtype=np.float64, order="C")
        self.top = math.tan(math.radians(camera.fov) / 2) / camera.zoom
        self.right = self.top * camera.aspect
        self.width, self.height = float(camera.width), float(camera.height)
        self._pixel_scale = np.array([0.5 * self.width / self.right, -0.5 * self.height / self.top])
        self._pixel_offset = np.array([0.5 * self.width, 0.5 * self.height])
        self._ray_scale = np.array([2 * self.right / self.width, -2 * self.top / self.height])
        self._ray_offset = np.array([-self.right, self.top])
        #: The arguments the compiled pairing kernels take for this camera.
        self.kernel_args = (self.eye, self.rotation, self._pixel_scale, self._pixel_offset,
                            self._ray_scale, self._ray_offset)

    def project(self, points):
        """Pixels (n, 2), camera-space points (n, 3) and depth (n,) of world points."""
        local = (points - self.eye) @ self.rotation
        depth = -local[:, 2]
        pixels = local[:, :2] / depth[:, None] * self._pixel_scale + self._pixel_offset
        return pixels, local, depth

    def ray_directions(self, pixels):
        """Unit world directions (n, 3) through pixels and the unnormalised camera-space m (n, 3)."""
        m = np.empty((len(pixels), 3))
        m[:, :2] = pixels * self._ray_scale + self._ray_offset
        m[:, 2] = -1.0
        return (m / _norms(m)[:, None]) @ self.rotation.T, m


class TargetCurve:
    """A drawn target stroke (m, 2) pixels with its arc-length parameterisation."""

    def __init__(self, pixels: np.ndarray):
        pixels = np.asarray(pixels, dtype=np.float64)
        steps = pixels[1:] - pixels[:-1]
        segment = np.sqrt(steps[:, 0] ** 2 + steps[:, 1] ** 2)
        if not (segment > 0).all():                     # drop repeated points
            keep = np.concatenate([[True], segment > 0])
            pixels, steps, segment = pixels[keep], steps[keep[1:]], segment[keep[1:]]
        self.pixels = np.ascontiguousarray(pixels)
        cumulative = np.zeros(len(pixels))
        np.cumsum(segment, out=cumulative[1:])
        self.length = float(cumulative[-1])
        if len(self.pixels) < 2 or self.length <= 0:
            raise InputError("the target stroke has zero length: draw a line rather than a dot")
        self.s = cumulative / self.length
        # Pixels per unit of s on each segment: the derivative dT/ds. Stored with a
        # zero row after the last segment, so that knots and tangents of several
        # curves can be packed with the same bounds (problem.PoseProblem).
        self.padded_tangents = np.zeros((len(self.pixels), 2))
        self.padded_tangents[:-1] = steps * (self.length / segment)[:, None]
        self.tangents = self.padded_tangents[:-1]
        #: The arguments the compiled pairing kernels take for this curve.
        self.kernel_args = (self.s, self.pixels, self.padded_tangents)

    @classmethod
    def _parameterised(cls, pixels, s, padded_tangents, length):
        """A TargetCurve of arrays :func:`target_curves` computed (the same numbers ``__init__`` gives)."""
        curve = cls.__new__(cls)
        curve.pixels, curve.s, curve.length = pixels, s, length
        curve.padded_tangents, curve.tangents = padded_tangents, padded_tangents[:-1]
        curve.kernel_args = (s, pixels, padded_tangents)
        return curve

    def at(self, s):
        """Points T(s) (n, 2) and derivatives dT/ds (n, 2) at fractions s (n,)."""
        s = np.clip(s, 0.0, 1.0)
        segment = np.minimum(np.searchsorted(self.s, s, side="right") - 1, len(self.s) - 2)
        u = s - self.s[segment]
        tangent = self.tangents[segment]
        return self.pixels[segment] + u[:, None] * tangent, tangent


def target_curves(strokes) -> list:
    """:class:`TargetCurve` of each (m, 2) float64 stroke, several of one length parameterised at once.

    A video frame poses many strokes of the same point count: their arc
    lengths are one batch of the very operations ``TargetCurve`` does on
    each (elementwise, and each row's running sum in order), so the
    numbers are the same. Strokes with a repeated point, or of different
    lengths, are made one by one.
    """
    if len(strokes) < 2 or len({np.shape(stroke) for stroke in strokes}) != 1:
        return [TargetCurve(stroke) for stroke in strokes]
    pixels = np.array(strokes, dtype=np.float64)                    # (K, m, 2)
    steps = pixels[:, 1:] - pixels[:, :-1]
    segment = np.sqrt(steps[..., 0] ** 2 + steps[..., 1] ** 2)
    if not (segment > 0).all():
        return [TargetCurve(stroke) for stroke in strokes]
    cumulative = np.zeros(pixels.shape[:2])
    np.cumsum(segment, axis=1, out=cumulative[:, 1:])
    length = cumulative[:, -1]
    s = cumulative / length[:, None]
    padded = np.zeros(pixels.shape)
    padded[:, :-1] = steps * (length[:, None] / segment)[..., None]
    return [TargetCurve._parameterised(pixels[k], s[k], padded[k], float(length[k])) for k in range(len(pixels))]


def fixed_targets(model: CameraModel, target: TargetCurve, reference_points, fractions=None):
    """The paper's targets (n, 3): even arc-length fractions, at the reference's distances.

    ``fractions`` (n,) in [0, 1], increasing, gives other arc-length
    fractions of the target stroke to pair with the reference points (see
    :func:`sketchrig_nb.articulation.target_curve`).
    """
    n = len(reference_points)
    pixels, _ = target.at(np.linspace(0.0, 1.0, n) if fractions is None else fractions)
    directions, _ = model.ray_directions(pixels)
    distances = np.linalg.norm(reference_points - model.eye, axis=1)
    return model.eye + directions * distances[:, None]


def reprojected_targets(model: CameraModel, target: TargetCurve, points):
    """Targets (n, 3) re-paired to posed reference points (n, 3)."""
    return _reprojected(model, target, points, None)[0]


def reprojected_distances(model: CameraModel, target: TargetCurve, points):
    """||p_i - t_i(x)|| for a batch of posed curves: points (m, n, 3) -> (m, n).

    The same pairing as :func:`reprojected_residual`, for m candidate poses
    (the cleanup stage tries one per parameter).
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    curve_bounds = np.array([0, points.shape[1]], dtype=np.int64)
    knot_bounds = np.array([0, len(target.s)], dtype=np.int64)
    targets = (curve_bounds, knot_bounds, *target.kernel_args)
    return _kernels.current().curve_distances(points, model.kernel_args, targets, np.empty((0, 3)))


def reprojected_residual(model: CameraModel, target: TargetCurve, points, jacobian=None, out=None):
    """f_i(x) = p_i - t_i(x) (n, 3) and, given dp/dx (n, 3, d), df/dx (n, 3, d).

    Computed by one compiled pass (:func:`sketchrig_nb.posing._kernels.pairing`);
    :func:`_reprojected` is the same maths in numpy, kept as the readable
    reference the tests compare it with. ``out`` optionally gives the
    (residual, Jacobian) arrays to write into.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = len(points)
    wanted = jacobian is not None
    jacobian = np.ascontiguousarray(jacobian, dtype=np.float64) if wanted else np.empty((n, 3, 0))
    residual, d_residual = (None, None) if out is None else out
    residual = np.empty((n, 3)) if residual is None else residual
    d_residual = np.empty(jacobian.shape) if d_residual is None else d_residual
    work = np.empty((n, _kernels.WORK_COLUMNS))
    _kernels.current().pairing(points, jacobian, model.kernel_args, target.kernel_args, (residual, d_residual, work))
    return residual, (d_residual if wanted else None)


def _reprojected(model, target, points, jacobian):
    """Targets t_i (n, 3) and dt/dx (n, 3, d) in numpy: the reference implementation of the kernel."""
    pixels, local, depth = model.project(points)
    edges = pixels[1:] - pixels[:-1]
    lengths = _norms(edges)
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
    total = cumulative[-1] if cumulative[-1] > 0 else 1.0
    s = cumulative / total
    target_pixels, d_target_ds = target.at(s)
    directions, m = model.ray_directions(target_pixels)
    distance = _norms(points - model.eye)
    targets = model.eye + directions * distance[:, None]
    if jacobian is None:
        return targets, None
    d_pixels = _pixel_jacobian(model, local, depth, jacobian)                       # (n, 2, d)
    units = edges / np.maximum(lengths, 1e-300)[:, None]
    d_lengths = np.sum(units[:, :, None] * (d_pixels[1:] - d_pixels[:-1]), axis=1)  # (n-1, d)
    d_cumulative = np.vstack([np.zeros((1, d_lengths.shape[1])), np.cumsum(d_lengths, axis=0)])
    d_s = (d_cumulative - s[:, None] * d_cumulative[-1][None, :]) / total           # (n, d)
    d_target_pixels = d_target_ds[:, :, None] * d_s[:, None, :]                     # (n, 2, d)
    d_directions = _direction_jacobian(model, m, d_target_pixels)                   # (n, 3, d)
    unit_offset = (points - model.eye) / np.maximum(distance, 1e-300)[:, None]
    d_distance = np.sum(unit_offset[:, :, None] * jacobian, axis=1)                 # (n, d)
    d_targets = directions[:, :, None] * d_distance[:, None, :] + distance[:, None, None] * d_directions
    return targets, d_targets


def _pixel_jacobian(model, local, depth, jacobian):
    """d(pixels)/dx (n, 2, d) from d(world points)/dx (n, 3, d)."""
    d_local = model.rotation.T @ jacobian                                           # R^T dp, (n, 3, d)
    inv = (1.0 / depth)[:, None, None]
    # pixel = local_xy / depth * scale + offset, depth = -local_z
    d_xy = (d_local[:, :2] + local[:, :2, None] * inv * d_local[:, 2:3]) * inv
    return d_xy * model._pixel_scale[None, :, None]


def _direction_jacobian(model, m, d_pixels):
    """d(unit world ray)/dx (n, 3, d) from d(pixels)/dx (n, 2, d)."""
    norm = _norms(m)[:, None, None]
    unit = m[:, :, None] / norm                                                      # (n, 3, 1)
    d_m_xy = d_pixels * model._ray_scale[None, :, None]                              # dm_z = 0
    along = np.sum(unit[:, :2] * d_m_xy, axis=1, keepdims=True)                      # (n, 1, d)
    d_unit = -unit * along
    d_unit[:, :2] += d_m_xy
    return model.rotation @ (d_unit / norm)
