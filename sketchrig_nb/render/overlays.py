"""Curves, strokes and points drawn over a snapshot, as the paper's figures show them (on top, never hidden)."""
from __future__ import annotations

import cv2
import numpy as np

from .._validation import as_points, as_stroke, as_vector
from .raster import _SHIFT

#: Overlay colours (RGB, 0..255), cycled in this order when none is given.
REFERENCE_COLOR = (0, 170, 0)
TARGET_COLOR = (0, 90, 255)
CONSTRAINT_COLOR = (255, 140, 0)
_PALETTE = (REFERENCE_COLOR, TARGET_COLOR, CONSTRAINT_COLOR)
_POINT_COLOR = (220, 30, 30)


def _as_rgb255(value, name: str) -> tuple:
    """One colour given as three numbers in 0..255 (RGB); returned as a tuple of floats."""
    colour = as_vector(value, 3, name)
    if colour.min() < 0 or colour.max() > 255:
        raise ValueError(f"{name} must be RGB in 0..255, got {tuple(colour.tolist())}")
    return tuple(float(c) for c in colour)


def _overlay_items(items, dim, name, default_width):
    """Normalise overlay items to ``(points, colour or None, width)`` triples.

    An item is an ``(n, dim)`` polyline, a ``(polyline, colour)`` pair or a
    dict ``{"points": ..., "color": ..., "width": ...}``.
    """
    if isinstance(items, np.ndarray) and items.ndim == 2:
        items = [items]  # one polyline given bare
    parsed = []
    for i, item in enumerate(items):
        label = f"{name}[{i}]"
        colour, width = None, default_width
        if isinstance(item, dict):
            if "points" not in item:
                raise ValueError(f"{label} as a dict needs a 'points' entry, got keys {sorted(item)}")
            points = item["points"]
            colour = item.get("color", item.get("colour"))
            width = item.get("width", default_width)
        elif (isinstance(item, (tuple, list)) and len(item) == 2
              and np.ndim(item[0]) == 2 and np.ndim(item[1]) == 1):
            points, colour = item
        else:
            points = item
        if dim == 3:
            points = as_points(points, label, dim=3, min_count=1)
        else:
            points = as_stroke(points, label, min_count=1)
        if colour is not None:
            colour = _as_rgb255(colour, f"{label} colour")
        if int(width) != width or width < 1:
            raise ValueError(f"{label} width must be a whole number of pixels >= 1, got {width}")
        parsed.append((points, colour, int(width)))
    return parsed


def _to_cv(pixels: np.ndarray) -> np.ndarray:
    """Projected pixels to cv2 fixed-point coordinates (cv2 puts integer coordinates at pixel centres)."""
    # Clamp keeps far-off-screen points inside int32 after the shift.
    return np.round(np.clip(pixels - 0.5, -1e6, 1e6) * (1 << _SHIFT)).astype(np.int32)


def _draw_polyline(image, pixels, colour, width):
    if len(pixels) == 1:
        radius = max(1, width // 2) << _SHIFT
        cv2.circle(image, tuple(int(v) for v in _to_cv(pixels)[0]), radius, colour, -1, cv2.LINE_AA, _SHIFT)
    else:
        cv2.polylines(image, [_to_cv(pixels).reshape(-1, 1, 2)], False, colour, width, cv2.LINE_AA, _SHIFT)


def _visible_runs(pixels, depth, near):
    """Split a projected polyline where it passes behind the near plane (such points cannot be drawn)."""
    front = np.r_[False, depth > near, False]
    starts = np.flatnonzero(~front[:-1] & front[1:])
    stops = np.flatnonzero(front[:-1] & ~front[1:])
    return [pixels[a:b] for a, b in zip(starts, stops)]


def _draw_overlays(image, camera, curves, strokes, points, curve_width):
    palette = iter(range(1 << 30))  # curves take palette colours first, strokes continue the cycle

    def next_colour(colour):
        return colour if colour is not None else _PALETTE[next(palette) % len(_PALETTE)]

    for world, colour, width in curves:
        colour = next_colour(colour)
        pixels, depth = camera.project(world)
        for run in _visible_runs(pixels, depth, camera.near):
            _draw_polyline(image, run, colour, width)
    for pixels, colour, width in strokes:
        _draw_polyline(image, pixels, next_colour(colour), width)
    for world, colour, width in points:
        colour = colour if colour is not None else _POINT_COLOR
        pixels, depth = camera.project(world)
        radius = (width + 1) << _SHIFT
        for centre in _to_cv(pixels[depth > camera.near]):
            cv2.circle(image, (int(centre[0]), int(centre[1])), radius, colour, -1, cv2.LINE_AA, _SHIFT)


def _wireframe_mask(face_id: np.ndarray) -> np.ndarray:
    """Pixels on a boundary between different visible triangles (or the silhouette)."""
    edge = np.zeros(face_id.shape, dtype=bool)
    horizontal = face_id[:, 1:] != face_id[:, :-1]
    vertical = face_id[1:, :] != face_id[:-1, :]
    edge[:, 1:] |= horizontal
    edge[1:, :] |= vertical
    return edge & (face_id >= 0)
