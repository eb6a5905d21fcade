"""``snapshot``: a shaded, z-buffered picture of a mesh through a camera, with overlays, as an array or a PNG."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .._validation import InputError, InputTypeError, as_faces, as_points, as_vector
from ..camera import as_camera
from .overlays import _as_rgb255, _draw_overlays, _overlay_items, _wireframe_mask
from .raster import _rasterize
from .shading import _pixel_normals, _shade


def _as_colors(value, count: int, name: str) -> np.ndarray:
    """Per-item colours ``(count, 3)``: uint8/integers in 0..255 or floats in [0, 1]; float [0, 1] copy."""
    if isinstance(value, (str, bytes)) or value is None:
        raise InputTypeError(f"{name} must be a ({count}, 3) array of RGB colours, got {type(value).__name__}")
    try:
        array = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as error:
        raise InputTypeError(f"{name} must be a ({count}, 3) array of RGB colours, got {type(value).__name__}") \
            from error
    if array.shape != (count, 3):
        raise InputError(f"{name} must be a ({count}, 3) array of RGB colours, got shape {array.shape}")
    if np.issubdtype(array.dtype, np.integer):
        if array.size and (array.min() < 0 or array.max() > 255):
            raise InputError(f"{name} as integers must lie in 0..255, got {array.min()}..{array.max()}")
        return array.astype(np.float64) / 255.0
    array = as_points(array, name)  # finite float64 copy
    if array.size and (array.min() < 0 or array.max() > 1):
        raise InputError(
            f"{name} as floats must lie in [0, 1], got {array.min():.3g}..{array.max():.3g} "
            "(pass uint8 for 0..255 colours)"
        )
    return array


def snapshot(vertices, faces, camera, curves=(), path=None, *, vertex_colors=None, face_colors=None,
             background=(255, 255, 255), base_color=(205, 190, 180), light=None, curve_width=2,
             points=(), wireframe=False, strokes=(), smooth=True, ambient=0.25,
             supersample=1) -> np.ndarray:
    """A shaded, z-buffered picture of a triangle mesh as ``camera`` sees it.

    Parameters
    ----------
    vertices, faces : (V, 3) float, (f, 3) int
        World positions and triangle vertex indices.
    camera : Camera
        The view; the picture is ``camera.height x camera.width`` pixels, pixel for pixel ``camera.project``'s.
    curves, points, strokes : sequence
        World polylines (n, 3) drawn over the mesh without depth test (as the paper's figures), world
        points drawn as dots, and pixel polylines (n, 2) (origin top-left, y down). Each item is an
        array, an ``(array, colour)`` pair or a dict ``{"points", "color", "width"}``; uncoloured curves
        and then strokes cycle through reference green, target blue, constraint orange (points: red).
    path : str or Path, optional
        Where to write the picture as PNG.
    vertex_colors, face_colors : (V, 3) or (f, 3) uint8 in 0..255 or float in [0, 1], optional
        Per-vertex colours (interpolated, then shaded) or per-triangle ones; not both.
    background, base_color : (3,) RGB in 0..255
        Empty pixels; the surface colour when no colours are given.
    light : (3,) float, optional
        World direction towards a directional light; a headlight (``-camera.forward``) by default.
    curve_width : int
        Default line width of curves and strokes (and dot size), pixels.
    wireframe, smooth : bool
        Darken the edges between visible triangles; interpolate vertex normals (False: flat shading).
    ambient : float
        Light that reaches every surface, fraction of full brightness in [0, 1].
    supersample : int
        Samples per pixel side for the surface, averaged (anti-aliased silhouettes); overlays after.

    Returns
    -------
    image : (H, W, 3) uint8
        RGB picture.

    Raises
    ------
    ValueError, TypeError
        On malformed input; the message says what was expected and what arrived.
    """
    camera = as_camera(camera)
    vertices = as_points(vertices, "vertices")
    faces = as_faces(faces, len(vertices))
    if vertex_colors is not None and face_colors is not None:
        raise InputError("give vertex_colors or face_colors, not both")
    colours_v = None if vertex_colors is None else _as_colors(vertex_colors, len(vertices), "vertex_colors")
    colours_f = None if face_colors is None else _as_colors(face_colors, len(faces), "face_colors")
    background = _as_rgb255(background, "background")
    base = np.asarray(_as_rgb255(base_color, "base_color")) / 255.0
    light = -camera.forward if light is None else as_vector(light, 3, "light")
    if np.linalg.norm(light) == 0:
        raise InputError("light must be a non-zero direction, got (0, 0, 0)")
    light = light / np.linalg.norm(light)
    if not 0 <= ambient <= 1:
        raise InputError(f"ambient must lie in [0, 1], got {ambient}")
    if int(supersample) != supersample or supersample < 1:
        raise InputError(f"supersample must be a whole number >= 1, got {supersample}")
    if int(curve_width) != curve_width or curve_width < 1:
        raise InputError(f"curve_width must be a whole number of pixels >= 1, got {curve_width}")
    curves = _overlay_items(curves, 3, "curves", curve_width)
    strokes = _overlay_items(strokes, 2, "strokes", curve_width)
    points = _overlay_items(points, 3, "points", curve_width)

    supersample = int(supersample)
    view = camera.with_size(camera.width * supersample, camera.height * supersample)
    face_id, _, bary = _rasterize(vertices, faces, view)
    covered = np.flatnonzero(face_id >= 0)
    face, bary = face_id[covered], bary[covered]
    if colours_v is not None:
        colour = np.einsum("mk,mkc->mc", bary, colours_v[faces[face]])
    elif colours_f is not None:
        colour = colours_f[face]
    else:
        colour = np.broadcast_to(base, (face.size, 3))
    image = np.empty((view.width * view.height, 3))
    image[:] = np.asarray(background) / 255.0
    if covered.size:
        normals = _pixel_normals(vertices, faces, view, face, bary, smooth)
        image[covered] = _shade(normals, colour, light, ambient)
    image = image.reshape(view.height, view.width, 3)
    if wireframe:
        image[_wireframe_mask(face_id.reshape(view.height, view.width))] *= 0.35
    image = np.clip(np.round(image * 255.0), 0, 255).astype(np.uint8)
    if supersample > 1:
        image = cv2.resize(image, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    image = np.ascontiguousarray(image)
    _draw_overlays(image, camera, curves, strokes, points, curve_width)
    if path is not None:
        _write_png(image, path)
    return image


def _write_png(image: np.ndarray, path) -> None:
    from PIL import Image  # Pillow only when a file is asked for

    Image.fromarray(image, mode="RGB").save(Path(path), format="PNG")
