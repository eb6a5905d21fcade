"""Polyline maths shared by posing and articulation (paper §3.1, §3.2.2).

Every function takes ``(n, k)`` float arrays (k = 2 for pixels, 3 for world
points) and returns new arrays; nothing is modified in place.
"""
from __future__ import annotations

import math

import numpy as np

from ._typing import ArrayLike, NDArray, Pixels
from ._validation import InputError, as_float_array, as_points, as_stroke, as_whole

__all__ = [
    "polyline_length", "arc_length_parameters", "resample", "sample_at",
    "orient_like", "should_reverse", "triangle_smooth", "closest_parameters", "stroke_along",
]


def _as_polyline(points, name="curve", min_count=2) -> np.ndarray:
    array = as_float_array(points, name)
    if array.ndim != 2 or array.shape[1] not in (2, 3):
        raise InputError(f"{name} must be (n, 2) pixels or (n, 3) points, got shape {array.shape}")
    if array.shape[1] == 2:
        return as_stroke(array, name, min_count)
    return as_points(array, name, 3, min_count)


def polyline_length(points: ArrayLike) -> float:
    """Total length |C| of a polyline (n, k), in its own units."""
    points = _as_polyline(points)
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def arc_length_parameters(points: ArrayLike) -> NDArray[np.float64]:
    """Normalised arc length (n,) of each vertex: 0 at the first, 1 at the last.

    A polyline of zero length gets evenly spaced parameters.
    """
    points = _as_polyline(points)
    segment = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(segment)])
    if cumulative[-1] <= 0:
        return np.linspace(0.0, 1.0, len(points))
    return cumulative / cumulative[-1]


def sample_at(points, parameters) -> np.ndarray:
    """Points on a polyline at normalised arc-length ``parameters`` (m,) in [0, 1]."""
    points = _as_polyline(points)
    s = arc_length_parameters(points)
    t = np.clip(np.asarray(parameters, dtype=np.float64), 0.0, 1.0)
    # Drop repeated vertices so interpolation is well defined.
    keep = np.concatenate([[True], np.diff(s) > 0])
    s, points = s[keep], points[keep]
    if len(s) == 1:
        return np.repeat(points, len(t), axis=0)
    return np.column_stack([np.interp(t, s, points[:, k]) for k in range(points.shape[1])])


def resample(points: ArrayLike, n: int) -> NDArray[np.float64]:
    """Reparameterise a polyline to ``n`` points evenly spaced by arc length (eq. 1).

    The paper writes r'_i = C_r((i-1)/n); we use (i-1)/(n-1) so both
    endpoints are kept, which the target curve needs to reach the drawn ends.

    Parameters
    ----------
    points : (m, k) float
        The polyline, m >= 2.
    n : int
        Number of output points, n >= 2.

    Returns
    -------
    (n, k) float64
    """
    n = as_whole(n, "n", 2, 10_000_000)
    return sample_at(points, np.linspace(0.0, 1.0, n))


def should_reverse(target, reference) -> bool:
    """The paper's reversal rule (§3.1): reverse C_t if ||t_n - r_1|| < ||t_1 - r_1||."""
    return _reversed_rule(*_same_dimension(target, reference))


def orient_like(target: ArrayLike, reference: ArrayLike) -> NDArray[np.float64]:
    """``target`` reversed when the reversal rule says so, else a copy."""
    target, reference = _same_dimension(target, reference)
    return target[::-1].copy() if _reversed_rule(target, reference) else target


def _same_dimension(target, reference):
    """Both polylines validated (float64 copies), refused if their dimensions differ."""
    target = _as_polyline(target, "target")
    reference = _as_polyline(reference, "reference")
    if target.shape[1] != reference.shape[1]:
        raise InputError(
            f"target and reference must have the same dimension, got {target.shape[1]} and {reference.shape[1]}"
        )
    return target, reference


def _reversed_rule(target, reference) -> bool:
    r1 = reference[0]
    return math.dist(target[-1], r1) < math.dist(target[0], r1)


def _triangle_kernel(size: int) -> np.ndarray:
    """Weights f(j), j = -h..h, of a triangle filter of width ``size`` (eq. 5)."""
    half = max(int(size) // 2, 0)
    j = np.arange(-half, half + 1)
    weights = (half + 1 - np.abs(j)).astype(np.float64)
    return weights / weights.sum()


def triangle_smooth(points: ArrayLike, kernel_size: int, iterations: int = 1) -> NDArray[np.float64]:
    """Convolve a polyline with a triangle filter (eq. 5's filter shape), endpoints pinned.

    Near the ends the window is truncated symmetrically and its weights
    renormalised, so the endpoints stay put and a straight, evenly spaced
    line stays exactly straight (every output is a convex combination of
    collinear points): right for a drawn stroke. Eq. 5's own step, the
    v = |C_r|/3 filter over an estimated reference curve's ordered region,
    is :func:`sketchrig_nb.articulation._triangle_filter`, whose ends are not
    pinned; this function only smooths that curve lightly afterwards.

    Parameters
    ----------
    points : (n, k) float
    kernel_size : int
        Filter width v, in points. Sizes below 3 return the input unchanged.
    iterations : int
        How many times to apply the filter.

    Returns
    -------
    (n, k) float64
    """
    points = _as_polyline(points)
    kernel_size = as_whole(kernel_size, "kernel_size (points)", 0, 1_000_000)
    iterations = as_whole(iterations, "iterations", 0, 10_000)
    kernel = _triangle_kernel(kernel_size)
    half = len(kernel) // 2
    result = points.copy()
    if half == 0:
        return result
    n = len(points)
    index = np.arange(n)[:, None] + np.arange(-half, half + 1)[None, :]
    valid = (index >= 0) & (index < n)
    # Symmetric truncation: a point near an end only averages as far on each
    # side as the nearer end allows, which pins the endpoints.
    reach = np.minimum(np.arange(n), n - 1 - np.arange(n))
    valid &= np.abs(index - np.arange(n)[:, None]) <= reach[:, None]
    weights = np.where(valid, kernel[None, :], 0.0)
    weights /= weights.sum(axis=1, keepdims=True)
    clipped = np.clip(index, 0, n - 1)
    for _ in range(int(iterations)):
        result = np.einsum("ij,ijk->ik", weights, result[clipped])
    return result


def closest_parameters(points, polyline) -> tuple[np.ndarray, np.ndarray]:
    """Project points onto a polyline (the 2D projection of §3.2.4).

    Parameters
    ----------
    points : (m, k) float
    polyline : (n, k) float, n >= 2

    Returns
    -------
    parameters : (m,) float
        Normalised arc length l_i in [0, 1] of each point's closest point.
    distances : (m,) float
        Distance from each point to the polyline.
    """
    polyline = _as_polyline(polyline, "polyline")
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != polyline.shape[1]:
        raise InputError(f"points must be (m, {polyline.shape[1]}), got shape {points.shape}")
    start, end = polyline[:-1], polyline[1:]
    segment = end - start
    length2 = np.einsum("ij,ij->i", segment, segment)
    safe = np.where(length2 > 0, length2, 1.0)
    best_d = np.full(len(points), np.inf)
    best_s = np.zeros(len(points))
    cumulative = np.concatenate([[0.0], np.cumsum(np.sqrt(length2))])
    total = cumulative[-1] if cumulative[-1] > 0 else 1.0
    # Chunk over points to bound memory at m x n.
    for lo in range(0, len(points), 4096):
        chunk = points[lo:lo + 4096]
        rel = chunk[:, None, :] - start[None, :, :]
        u = np.clip(np.einsum("mnk,nk->mn", rel, segment) / safe, 0.0, 1.0)
        closest = start[None] + u[..., None] * segment[None]
        dist = np.linalg.norm(chunk[:, None, :] - closest, axis=2)
        k = np.argmin(dist, axis=1)
        rows = np.arange(len(chunk))
        best_d[lo:lo + 4096] = dist[rows, k]
        best_s[lo:lo + 4096] = (cumulative[k] + u[rows, k] * np.sqrt(length2[k])) / total
    return best_s, best_d


def stroke_along(camera, points: ArrayLike, count: int = 40, smoothing: int = 7) -> Pixels:
    """A stroke (count, 2) in pixels along world points, as a person would trace them.

    The points (a feature's vertices, say) are projected through the
    camera, resampled to ``count`` points evenly spaced by arc length
    (eq. 1) and smoothed by a triangle filter of width ``smoothing``
    (eq. 5), since mesh vertices along a feature zigzag a little. Scripts,
    tests and tutorials use it where a person would draw.

    Parameters
    ----------
    camera : Camera
    points : (n, 3) float, n >= 2
        World points in order along the feature.
    count : int
        Points in the stroke.
    smoothing : int
        Triangle filter width; 0 leaves the resampled projection as it is.

    Returns
    -------
    (count, 2) float64
        Canvas pixels.
    """
    points = as_points(points, "points", min_count=2)
    pixels = camera.project(points)[0]
    return triangle_smooth(resample(pixels, count), smoothing)
