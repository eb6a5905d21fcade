"""Strokes like a person's: an intended curve in pixels, drawn by an imperfect hand.

Posing targets made by projecting a known pose are exactly reachable; a
person's stroke never is. :func:`person_stroke` turns an intended curve
(what the person meant, e.g. a feature curve at a pose they have in mind,
possibly beyond what the rig can do) into what a hand draws:

- an **offset**: the whole stroke a few pixels off (hand-eye error);
- **tremor**: low-frequency wobble normal to the curve (smoothed noise);
- a **bump**: one Gaussian swerve normal to the curve somewhere inside;
- **long and short ends**: each end extended along its tangent or
  trimmed, the total length changing by up to ``length`` (a fraction);
- **slow and fast spacing**: points at unequal arc-length steps, as a
  pointer samples a hand that speeds up and slows down; ``"slow"`` gives
  about one point per 2 px, ``"fast"`` one per 12 px.

:func:`intended_pose` picks the pose a person might have in mind for a
curve: one to three of the shapes that move it most (and little else), at
moderate values; ``overshoot > 1`` exaggerates its image-space motion
beyond the rig's reach.

Everything is seeded by the ``numpy.random.Generator`` passed in.
"""
from __future__ import annotations

import numpy as np

from ._validation import InputError, as_stroke

__all__ = ["person_stroke", "intended_pose", "resample_polyline", "distance_to_polyline", "SPACINGS"]

#: Mean arc-length step (px) between stroke points for each drawing speed.
SPACINGS = {"slow": 2.0, "fast": 12.0}


def resample_polyline(points, count: int) -> np.ndarray:
    """``count`` points at equal arc-length steps along an (n, 2) polyline."""
    points = as_stroke(points, "points")
    if count < 2:
        raise InputError(f"count must be >= 2, got {count}")
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    if s[-1] <= 0:
        raise InputError("the polyline has zero length: give at least two distinct points")
    u = np.linspace(0.0, s[-1], count)
    return np.column_stack([np.interp(u, s, points[:, 0]), np.interp(u, s, points[:, 1])])


def distance_to_polyline(points, polyline) -> np.ndarray:
    """Distance (px) of each of (n, 2) points to the nearest point of an (m, 2) polyline: (n,)."""
    points, polyline = as_stroke(points, "points"), as_stroke(polyline, "polyline")
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    length2 = np.maximum((ab * ab).sum(axis=1), 1e-300)
    t = np.clip(((points[:, None] - a[None]) * ab[None]).sum(axis=2) / length2, 0.0, 1.0)   # (n, m-1)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - nearest, axis=2).min(axis=1)


def _normals(points):
    tangent = np.gradient(points, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    return np.column_stack([-tangent[:, 1], tangent[:, 0]])


def _smooth_noise(rng, count, correlation):
    """Unit-variance noise on ``count`` points, Gaussian-smoothed over ``correlation`` points."""
    width = max(1.0, float(correlation))
    half = int(np.ceil(3 * width))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) / width) ** 2)
    noise = np.convolve(rng.standard_normal(count + 2 * half), kernel, mode="valid")
    return noise / max(float(noise.std()), 1e-12)


def person_stroke(intended, rng: np.random.Generator, *, offset: float = 2.0, tremor: float = 0.5,
                  bump: float = 1.5, length: float = 0.08, spacing: str = "slow") -> np.ndarray:
    """What a person draws when they mean ``intended``.

    Parameters
    ----------
    intended : (n, 2) float
        The curve meant, in canvas pixels, in drawing order.
    rng : numpy.random.Generator
    offset : float
        Most distance (px) the whole stroke is shifted, in a random direction.
    tremor : float
        Standard deviation (px) of the wobble normal to the curve, correlated
        over about 6 % of its length.
    bump : float
        Most height (px) of one Gaussian swerve normal to the curve, placed
        in its middle 60 %, about 15 % of its length wide.
    length : float
        Most relative change of the stroke's length: each end is extended
        along its tangent or trimmed, together by up to ``length``.
    spacing : {"slow", "fast"}
        Point density (see :data:`SPACINGS`); steps vary by a factor of ~3
        along the stroke, as a hand's speed does.

    Returns
    -------
    (m, 2) float
        Canvas pixels, m >= 4.
    """
    intended = as_stroke(intended, "intended")
    if spacing not in SPACINGS:
        raise InputError(f"spacing must be one of {tuple(SPACINGS)}, got {spacing!r}")
    if min(offset, tremor, bump, length) < 0:
        raise InputError(f"offset, tremor, bump and length must be >= 0, got {offset}, {tremor}, {bump}, {length}")
    dense = resample_polyline(intended, 400)
    total = float(np.linalg.norm(np.diff(dense, axis=0), axis=1).sum())
    # Long and short ends: a change of up to +-length, split at random between the two ends.
    change = rng.uniform(-length, length) * total
    share = rng.uniform(0.2, 0.8)
    dense = _change_end(dense, change * share, at_start=True)
    dense = _change_end(dense, change * (1 - share), at_start=False)
    count = len(dense)
    normals = _normals(dense)
    u = np.linspace(0.0, 1.0, count)
    centre, width = rng.uniform(0.2, 0.8), 0.15 / 2
    swerve = rng.uniform(-bump, bump) * np.exp(-0.5 * ((u - centre) / width) ** 2)
    wobble = tremor * _smooth_noise(rng, count, 0.06 * count)
    angle = rng.uniform(0, 2 * np.pi)
    shift = rng.uniform(0, offset) * np.array([np.cos(angle), np.sin(angle)])
    drawn = dense + (swerve + wobble)[:, None] * normals + shift
    return _sample_like_a_hand(drawn, rng, SPACINGS[spacing])


def _change_end(points, amount, at_start):
    """Extend (amount > 0, along the end tangent) or trim (amount < 0) one end by ``amount`` px."""
    if at_start:
        return _change_end(points[::-1], amount, at_start=False)[::-1]
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    if amount >= 0:
        tangent = points[-1] - points[-6]
        tangent /= max(float(np.linalg.norm(tangent)), 1e-12)
        extra = points[-1] + np.outer(np.linspace(0, amount, 12)[1:], tangent)
        return np.vstack([points, extra])
    s = np.concatenate([[0.0], np.cumsum(steps)])
    keep = s <= s[-1] + amount
    return points[keep] if keep.sum() >= 10 else points[:10]


def _sample_like_a_hand(points, rng, step):
    """Points at arc-length steps that average ``step`` px and vary smoothly by about x3."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    count = max(4, int(round(s[-1] / step)) + 1)
    speed = np.exp(0.55 * _smooth_noise(rng, count - 1, 0.25 * count))
    u = np.concatenate([[0.0], np.cumsum(speed)])
    u *= s[-1] / u[-1]
    return np.column_stack([np.interp(u, s, points[:, 0]), np.interp(u, s, points[:, 1])])


def intended_pose(rig, curve_vertex_ids, rng, far_vertex_ids=(), most: int = 3, low: float = 0.3,
                  high: float = 0.9, opposing=()) -> np.ndarray:
    """A pose a person might mean for a curve: a few of the shapes that move it most, at moderate values.

    Candidates are the parameters that move the curve's vertices by at least
    a quarter of what the strongest does, and the vertices in
    ``far_vertex_ids`` (features far from the curve) by at most a tenth of
    that; one to ``most`` of them are picked, never both of a pair in
    ``opposing``, at values uniform in [low, high] of each one's range
    above rest.

    Parameters
    ----------
    rig : Rig
    curve_vertex_ids : (k,) int
    rng : numpy.random.Generator
    far_vertex_ids : (j,) int
    opposing : iterable of (i, j) parameter pairs

    Returns
    -------
    (d,) float
        Within the rig's bounds.
    """
    near = rig.influence(np.asarray(curve_vertex_ids, dtype=np.int64))
    far = rig.influence(np.asarray(far_vertex_ids, dtype=np.int64)) if len(far_vertex_ids) else np.zeros_like(near)
    candidates = np.flatnonzero((near >= 0.25 * near.max()) & (far <= 0.1 * near))
    if candidates.size == 0:
        raise InputError("no parameter moves this curve much without moving the far features")
    excluded = {frozenset(map(int, pair)) for pair in opposing}
    chosen = []
    for k in rng.permutation(candidates)[: int(rng.integers(1, most + 1))]:
        if not any(frozenset((int(k), c)) in excluded for c in chosen):
            chosen.append(int(k))
    x = rig.rest.copy()
    for k in chosen:
        top = rig.bounds[k, 1] if np.isfinite(rig.bounds[k, 1]) else rig.rest[k] + 1.0
        x[k] = rig.rest[k] + rng.uniform(low, high) * (top - rig.rest[k])
    return x
