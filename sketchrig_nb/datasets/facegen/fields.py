"""The demo face's dimensions and the small smooth functions its geometry and shapes are made of."""
from __future__ import annotations

import numpy as np

HEAD_CENTER = np.array([0.0, 0.5, -2.5])
EYE_CENTER = np.array([3.15, 3.0, 4.75])      # the left eye; the right one is mirrored
EYE_RADIUS = 1.2
LID_INNER = 1.33                              # > EYE_RADIUS / cos(blink / 2): no penetration
LID_THICKNESS = 0.13
JAW_HINGE = np.array([0.0, 1.0, -2.0])        # jawOpen rotates about x through this point
JAW_OPEN_DEG = 7.6
MOUTH_Y = -3.3                                # target height of the mouth line
MOUTH_HALF_WIDTH = 2.45
GRID = (64, 72, 40)                            # cube-sphere segments along x, y, z


def _smoothstep(e0, e1, x):
    """0 below e0, 1 above e1 (either order), C1 cubic in between."""
    t = np.clip((np.asarray(x, dtype=float) - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _bump(x, y, cx, cy, rx, ry):
    """Compact C2 bump ``(1 - d^2)^3`` on an axis-aligned ellipse; 0 outside it."""
    u = (x - cx) / rx
    v = (y - cy) / ry
    t = np.maximum(1.0 - (u * u + v * v), 0.0)
    return t * t * t


def _segment_distance(x, y, a, b):
    """Distance in the plane from points (x, y) to the segment a-b."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(x - ax - t * dx, y - ay - t * dy)


def _ridge(x, y, a, b, radius):
    """Compact bump along the segment a-b (a capsule), 1 on the segment."""
    d = _segment_distance(x, y, a, b) / radius
    t = np.maximum(1.0 - d * d, 0.0)
    return t * t * t


def _profile(t, knots, values):
    """Smooth (cubic Hermite, Catmull-Rom slopes) interpolation, clamped outside."""
    knots = np.asarray(knots, dtype=float)
    values = np.asarray(values, dtype=float)
    slopes = np.zeros_like(values)
    slopes[1:-1] = (values[2:] - values[:-2]) / (knots[2:] - knots[:-2])
    t = np.clip(np.asarray(t, dtype=float), knots[0], knots[-1])
    i = np.clip(np.searchsorted(knots, t) - 1, 0, len(knots) - 2)
    h = knots[i + 1] - knots[i]
    s = (t - knots[i]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * values[i] + h10 * h * slopes[i] + h01 * values[i + 1] + h11 * h * slopes[i + 1]


def _rotation_delta(points, center, angles, axis):
    """Displacements rotating points about the axis-parallel line through ``center``.

    ``axis`` is 0 (x) or 1 (y); ``angles`` (rad) may differ per point. Written
    with ``cos - 1 = -2 sin^2(a/2)`` so that a zero angle gives exactly zero
    and small angles lose no precision.
    """
    rel = points - center
    s = np.sin(angles)
    c1 = -2.0 * np.sin(0.5 * np.asarray(angles)) ** 2
    out = np.zeros_like(points)
    if axis == 0:  # y, z turn; positive angles tip +z towards -y
        out[:, 1] = c1 * rel[:, 1] - s * rel[:, 2]
        out[:, 2] = s * rel[:, 1] + c1 * rel[:, 2]
    else:          # z, x turn; positive angles tip +z towards +x
        out[:, 0] = c1 * rel[:, 0] + s * rel[:, 2]
        out[:, 2] = -s * rel[:, 0] + c1 * rel[:, 2]
    return out


def _warp(segments, bumps, symmetric=False):
    """Cube coordinates in [-1, 1], denser where ``bumps`` say.

    ``bumps`` is a sequence of ``(gain, centre, width)``: the sample density
    over the face's angle parameter is ``1 + sum gain * exp(-((t - centre) /
    width)^2)``; samples follow its inverse CDF, and ``tan`` then maps angle to
    the cube so that spacing is even on the sphere.
    """
    fine = np.linspace(-1.0, 1.0, 4001)
    density = np.ones_like(fine)
    for gain, centre, width in bumps:
        density += gain * np.exp(-(((fine - centre) / width) ** 2))
    cdf = np.concatenate([[0.0], np.cumsum((density[1:] + density[:-1]) * 0.5 * np.diff(fine))])
    cdf = cdf / cdf[-1] * 2.0 - 1.0
    t = np.interp(np.linspace(-1.0, 1.0, segments + 1), cdf, fine)
    if symmetric:  # exact mirror symmetry so that _L and _R shapes mirror exactly
        t = 0.5 * (t - t[::-1])
    cube = np.tan(np.pi / 4.0 * t)
    cube[0], cube[-1] = -1.0, 1.0  # tan(pi/4) is not exactly 1 in floating point
    return cube
