"""Static snapshots of a mesh, without a browser or a GPU.

``snapshot`` draws a shaded, z-buffered picture of a triangle mesh exactly as a
:class:`~sketchrig_nb.camera.Camera` sees it, and overlays curves, strokes and
points as the paper's figures do (curves on top, never hidden by the surface).

Pixel convention: the same as ``Camera.project``. Pixel ``(i, j)`` (row,
column) covers ``[j, j+1) x [i, i+1)`` in projected coordinates and is sampled
at its centre ``(j + 0.5, i + 0.5)``; a vertex that projects to ``(x, y)`` is
drawn in pixel ``(floor(y), floor(x))``.

How the rasteriser works (all numpy, no Python loop over triangles):

1. Vertices go through ``camera.project``; triangles with a vertex in front of
   the near plane (or wholly beyond the far plane) are culled.
2. Each triangle gets the box of pixel centres it may cover. Triangles are
   grouped by box size, rounded up to a short ladder of sizes (1, 2, 3, 4, 6,
   8, 12, ...), so one group is a dense ``(triangles, box pixels)`` array on
   which the three edge functions (the screen-space barycentric coordinates)
   are evaluated at once. Groups are cut into batches of about a million
   samples to bound memory. Covered samples become *fragments*.
3. Depth is interpolated perspective-correctly (``1/depth`` is linear in
   screen space). The z-buffer keeps, per pixel, the fragment with the least
   depth: depth (float32 bits, which order like the floats for positive
   values) and fragment number are packed into one int64 key and reduced with
   ``np.minimum.at``, which also breaks exact ties deterministically.
4. The winners' perspective-correct barycentrics interpolate normals and
   colours; shading is Lambert from a headlight plus ambient, two-sided.
"""
from __future__ import annotations

import colorsys
from pathlib import Path

import cv2
import numpy as np

from ._validation import InputError, InputTypeError, as_camera, as_faces, as_points, as_stroke, as_vector
from .normals import VertexNormals, face_normals

__all__ = [
    "snapshot", "render_buffers", "id_buffer", "weight_colors", "region_colors", "side_by_side",
    "REFERENCE_COLOR", "TARGET_COLOR", "CONSTRAINT_COLOR",
]

#: Overlay colours (RGB, 0..255), cycled in this order when none is given.
REFERENCE_COLOR = (0, 170, 0)
TARGET_COLOR = (0, 90, 255)
CONSTRAINT_COLOR = (255, 140, 0)
_PALETTE = (REFERENCE_COLOR, TARGET_COLOR, CONSTRAINT_COLOR)
_POINT_COLOR = (220, 30, 30)

_BATCH_SAMPLES = 1 << 20  # samples per edge-function batch: ~25 MB of float64 temporaries
_SHIFT = 4  # cv2 drawing with 4 fractional bits: sub-pixel placement of anti-aliased lines
_EMPTY_KEY = np.iinfo(np.int64).max


# ---------------------------------------------------------------- validation
def _as_rgb255(value, name: str) -> tuple:
    """One colour given as three numbers in 0..255 (RGB); returned as a tuple of floats."""
    colour = as_vector(value, 3, name)
    if colour.min() < 0 or colour.max() > 255:
        raise InputError(f"{name} must be RGB in 0..255, got {tuple(colour.tolist())}")
    return tuple(float(c) for c in colour)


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


# ---------------------------------------------------------------- rasteriser
def _size_ladder(limit: int) -> np.ndarray:
    """Box sizes 1, 2, 3, 4, 6, 8, 12, 16, ... up to at least ``limit``: at most 1.5x waste per axis."""
    sizes, power = [1, 2, 3], 4
    while sizes[-1] < limit:
        sizes += [power, power * 3 // 2]
        power *= 2
    return np.asarray(sizes)


def _edge_coefficients(tri: np.ndarray):
    """Screen barycentrics as linear functions of pixel position.

    Parameters
    ----------
    tri : (f, 3, 2) float
        Projected triangle corners, pixels.

    Returns
    -------
    a, b, c : (f, 3) float
        ``lambda_k(x, y) = a[:, k] x + b[:, k] y + c[:, k]`` (sums to 1).
    area : (f,) float
        Twice the signed area, pixels squared (zero for degenerate triangles).
    """
    x, y = tri[..., 0], tri[..., 1]
    x1, y1, x2, y2 = np.roll(x, -1, 1), np.roll(y, -1, 1), np.roll(x, -2, 1), np.roll(y, -2, 1)
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (y[:, 1] - y[:, 0]) * (x[:, 2] - x[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / area[:, None]
    return (y1 - y2) * inverse, (x2 - x1) * inverse, (x1 * y2 - x2 * y1) * inverse, area


def _fragments(pixels, depth, faces, width, height, near, far):
    """Every (triangle, pixel) sample covered by the mesh, before the depth test.

    Returns
    -------
    face : (m,) int64
        Triangle of each fragment.
    pixel : (m,) int64
        Flat pixel index ``row * width + column``.
    lam : (m, 2) float
        Screen-space barycentrics of the first two corners (the third is 1 - sum).
    """
    z = depth[faces]
    # Elementwise column ops: several times faster than reductions over a length-3 axis.
    z0, z1, z2 = z[:, 0], z[:, 1], z[:, 2]
    keep = (z0 > near) & (z1 > near) & (z2 > near) & ((z0 < far) | (z1 < far) | (z2 < far))
    index = np.flatnonzero(keep)
    tri = pixels[faces[index]]
    p0, p1, p2 = tri[:, 0], tri[:, 1], tri[:, 2]
    lo, hi = np.minimum(np.minimum(p0, p1), p2), np.maximum(np.maximum(p0, p1), p2)
    # Columns whose centre j + 0.5 lies in [xmin, xmax], clipped to the view.
    x0 = np.maximum(np.ceil(lo[:, 0] - 0.5), 0).astype(np.int64)
    x1 = np.minimum(np.floor(hi[:, 0] - 0.5), width - 1).astype(np.int64)
    y0 = np.maximum(np.ceil(lo[:, 1] - 0.5), 0).astype(np.int64)
    y1 = np.minimum(np.floor(hi[:, 1] - 0.5), height - 1).astype(np.int64)
    a, b, c, area = _edge_coefficients(tri)
    box_w, box_h = x1 - x0 + 1, y1 - y0 + 1
    keep = (box_w > 0) & (box_h > 0) & (np.abs(area) > 1e-12)
    index, x0, y0, box_w, box_h, a, b, c = (v[keep] for v in (index, x0, y0, box_w, box_h, a, b, c))
    # Evaluate at offsets from the box corner: keeps the constants small (precision).
    c = c + a * (x0[:, None] + 0.5) + b * (y0[:, None] + 0.5)

    ladder = _size_ladder(max(width, height))
    bucket_w = np.searchsorted(ladder, box_w)
    bucket_h = np.searchsorted(ladder, box_h)
    key = bucket_w * len(ladder) + bucket_h
    order = np.argsort(key, kind="stable")
    bounds = np.flatnonzero(np.diff(key[order])) + 1
    out_face, out_pixel, out_lam = [], [], []
    for group in np.split(order, bounds):
        if not group.size:
            continue
        gw, gh = int(ladder[bucket_w[group[0]]]), int(ladder[bucket_h[group[0]]])
        ox = np.tile(np.arange(gw), gh)
        oy = np.repeat(np.arange(gh), gw)
        step = max(1, _BATCH_SAMPLES // (gw * gh))
        for start in range(0, group.size, step):
            g = group[start:start + step]
            l0 = a[g, 0, None] * ox + b[g, 0, None] * oy + c[g, 0, None]
            l1 = a[g, 1, None] * ox + b[g, 1, None] * oy + c[g, 1, None]
            # Inclusive edges (tiny tolerance): pixel centres on a shared edge are
            # covered by both neighbours, never by neither; the z-buffer picks one.
            inside = (l0 >= -1e-9) & (l1 >= -1e-9) & (l0 + l1 <= 1 + 1e-9)
            if gw > 1 or gh > 1:
                inside &= (ox < box_w[g, None]) & (oy < box_h[g, None])
            t, p = np.nonzero(inside)
            gt = g[t]
            out_face.append(index[gt])
            out_pixel.append((y0[gt] + oy[p]) * width + x0[gt] + ox[p])
            out_lam.append(np.column_stack([l0[t, p], l1[t, p]]))
    if not out_face:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2))
    return np.concatenate(out_face), np.concatenate(out_pixel), np.concatenate(out_lam)


def _rasterize(vertices, faces, camera):
    """Visible triangle, depth and perspective-correct barycentrics of every pixel (flat arrays)."""
    width, height = camera.width, camera.height
    pixels, depth = camera.project(vertices)
    face, pixel, lam = _fragments(pixels, depth, faces, width, height, camera.near, camera.far)
    # Perspective-correct: 1/depth is linear in screen space, so weight by it.
    inverse = 1.0 / depth[faces[face]]
    screen = np.column_stack([lam, 1.0 - lam[:, 0] - lam[:, 1]])
    weighted = screen * inverse
    frag_inverse_depth = weighted.sum(axis=1)
    with np.errstate(divide="ignore"):
        frag_depth = 1.0 / frag_inverse_depth
    inside = (frag_depth >= camera.near) & (frag_depth <= camera.far)
    face, pixel, weighted, frag_depth, frag_inverse_depth = (
        v[inside] for v in (face, pixel, weighted, frag_depth, frag_inverse_depth))

    # z-buffer: pack (depth, fragment number) into one sortable int64 key.
    bits = frag_depth.astype(np.float32).view(np.int32).astype(np.int64)
    key = (bits << 32) | np.arange(face.size, dtype=np.int64)
    zbuffer = np.full(width * height, _EMPTY_KEY, dtype=np.int64)
    np.minimum.at(zbuffer, pixel, key)
    covered = np.flatnonzero(zbuffer != _EMPTY_KEY)
    winner = zbuffer[covered] & 0xFFFFFFFF

    face_id = np.full(width * height, -1, dtype=np.int64)
    face_id[covered] = face[winner]
    depth_buffer = np.full(width * height, np.inf)
    depth_buffer[covered] = frag_depth[winner]
    bary = np.zeros((width * height, 3))
    bary[covered] = weighted[winner] / frag_inverse_depth[winner, None]
    return face_id, depth_buffer, bary


def render_buffers(vertices, faces, camera):
    """Rasterise a mesh into per-pixel surface buffers (no shading).

    Parameters
    ----------
    vertices : (V, 3) float
        World positions.
    faces : (f, 3) int
        Triangle vertex indices.
    camera : Camera
        The view; the buffers are ``camera.height x camera.width``.

    Returns
    -------
    face_id : (H, W) int64
        Index of the nearest visible triangle at each pixel centre, -1 where empty.
    depth : (H, W) float64
        Its distance along the view axis (world units, as ``Camera.project``), inf where empty.
    barycentric : (H, W, 3) float64
        Perspective-correct barycentric weights of that triangle's corners:
        ``barycentric[i, j] @ vertices[faces[face_id[i, j]]]`` is the world
        point seen at pixel ``(i, j)``. Zero where empty.

    Raises
    ------
    ValueError, TypeError
        On malformed vertices, faces or camera.
    """
    camera = as_camera(camera)
    vertices = as_points(vertices, "vertices")
    faces = as_faces(faces, len(vertices))
    face_id, depth, bary = _rasterize(vertices, faces, camera)
    shape = (camera.height, camera.width)
    return face_id.reshape(shape), depth.reshape(shape), bary.reshape(shape + (3,))


def id_buffer(vertices, faces, camera) -> np.ndarray:
    """``(H, W)`` int64 index of the visible triangle at each pixel, -1 where empty."""
    return render_buffers(vertices, faces, camera)[0]


# ------------------------------------------------------------------- shading
def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


def _pixel_normals(vertices, faces, camera, face, bary, smooth):
    """Unit normals (m, 3) at covered pixels, turned to face the camera (two-sided lighting)."""
    per_face = face_normals(vertices, faces)
    flat = _unit(per_face[face])
    if smooth:
        per_vertex = VertexNormals(faces, len(vertices))(vertices, per_face)
        normals = np.einsum("mk,mkd->md", bary, per_vertex[faces[face]])
        normals = _unit(normals)
        # Where the interpolated normal vanishes (e.g. folded geometry), fall back to flat.
        normals = np.where(np.linalg.norm(normals, axis=1, keepdims=True) > 0.5, normals, flat)
    else:
        normals = flat
    # Seen from behind? Flip, so the inside of the mouth or an open mesh's back is lit too.
    points = np.einsum("mk,mkd->md", bary, vertices[faces[face]])
    facing = np.einsum("md,md->m", flat, camera.position - points)
    return np.where((facing < 0)[:, None], -normals, normals)


def _shade(normals, colour, light, ambient):
    """Lambert + ambient on sRGB colours (m, 3) in [0, 1].

    Shading the sRGB values directly (not linear light) keeps the contrast of
    a headlight on curved surfaces: the sides of a nose or a jaw darken
    visibly, which is what makes a frontal face read as a face.
    """
    lambert = np.clip(normals @ light, 0.0, 1.0)
    return colour * (ambient + (1.0 - ambient) * lambert)[:, None]


# ------------------------------------------------------------------ overlays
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
                raise InputError(f"{label} as a dict needs a 'points' entry, got keys {sorted(item)}")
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
            raise InputError(f"{label} width must be a whole number of pixels >= 1, got {width}")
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


# ------------------------------------------------------------------ snapshot
def _wireframe_mask(face_id: np.ndarray) -> np.ndarray:
    """Pixels on a boundary between different visible triangles (or the silhouette)."""
    edge = np.zeros(face_id.shape, dtype=bool)
    horizontal = face_id[:, 1:] != face_id[:, :-1]
    vertical = face_id[1:, :] != face_id[:-1, :]
    edge[:, 1:] |= horizontal
    edge[1:, :] |= vertical
    return edge & (face_id >= 0)


def snapshot(vertices, faces, camera, curves=(), path=None, *, vertex_colors=None, face_colors=None,
             background=(255, 255, 255), base_color=(205, 190, 180), light=None, curve_width=2,
             points=(), wireframe=False, strokes=(), smooth=True, ambient=0.25,
             supersample=1) -> np.ndarray:
    """A shaded, z-buffered picture of a triangle mesh as ``camera`` sees it.

    Parameters
    ----------
    vertices : (V, 3) float
        World positions.
    faces : (f, 3) int
        Triangle vertex indices.
    camera : Camera
        The view; the picture is ``camera.height x camera.width`` pixels and
        agrees pixel for pixel with ``camera.project``.
    curves : sequence
        World polylines drawn over the mesh without depth test (as the paper's
        figures do). Each item is an ``(n, 3)`` array, a ``(polyline, colour)``
        pair or a dict ``{"points", "color", "width"}``. Items without a
        colour cycle through reference green, target blue, constraint orange.
    path : str or Path, optional
        Where to write the picture as PNG.
    vertex_colors : (V, 3) uint8 in 0..255 or float in [0, 1], optional
        Per-vertex colours, interpolated across triangles, then shaded.
    face_colors : (f, 3) uint8 or float in [0, 1], optional
        Per-triangle colours (give this or ``vertex_colors``, not both).
    background, base_color : (3,) RGB in 0..255
        Empty pixels; the surface colour when no colours are given.
    light : (3,) float, optional
        World direction towards a directional light; default: from the camera
        (a headlight, ``-camera.forward``).
    curve_width : int
        Default line width of curves and strokes, pixels.
    points : sequence
        World points drawn as dots; items as for ``curves`` (``width`` sets
        the dot size); default colour red.
    wireframe : bool
        Darken the edges between visible triangles.
    strokes : sequence
        Pixel polylines ``(n, 2)`` (origin top-left, y down), items as for
        ``curves``; their default colours continue the curves' cycle, so
        ``curves=[reference], strokes=[target]`` gives green then blue.
    smooth : bool
        Interpolate vertex normals (Phong-style smooth shading); ``False``
        shades each triangle flat.
    ambient : float
        Light that reaches every surface, fraction of full brightness in [0, 1].
    supersample : int
        Render the surface at this many samples per pixel side and average
        (anti-aliased silhouettes); overlays are drawn after.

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


# ------------------------------------------------------------------- colours
def weight_colors(weights, selected=None) -> np.ndarray:
    """Articulation-weight colours of the paper's §3.2.1 (Figure 10).

    Selected vertices go from blue (weight 1) to black (weight 0); unselected
    vertices are white.

    Parameters
    ----------
    weights : (V,) float in [0, 1]
        Articulation weights (eq. 4).
    selected : (V,) bool, optional
        Vertices in the region of general interest; default ``weights > 0``.

    Returns
    -------
    colors : (V, 3) uint8
        RGB, ready for ``snapshot(..., vertex_colors=...)``.
    """
    weights = as_vector(weights, None, "weights")
    if weights.size and (weights.min() < 0 or weights.max() > 1):
        raise InputError(f"weights must lie in [0, 1], got {weights.min():.3g}..{weights.max():.3g}")
    selected = weights > 0 if selected is None else _as_mask(selected, weights.size, "selected")
    colours = np.full((weights.size, 3), 255, dtype=np.uint8)
    colours[selected] = 0
    colours[selected, 2] = np.round(255 * weights[selected]).astype(np.uint8)
    return colours


def _as_mask(value, count: int, name: str) -> np.ndarray:
    mask = np.asarray(value)
    if mask.shape != (count,):
        raise InputError(f"{name} must be a ({count},) boolean mask, got shape {mask.shape}")
    if mask.dtype != bool:
        raise InputTypeError(f"{name} must be a boolean mask, got dtype {mask.dtype}")
    return mask


def _region_hues(count: int) -> np.ndarray:
    """(count, 3) float distinct saturated colours in [0, 1] (golden-ratio hue steps)."""
    hues = (np.arange(count) * 0.618033988749895 + 0.58) % 1.0
    return np.array([colorsys.hsv_to_rgb(h, 0.85, 1.0) for h in hues]).reshape(count, 3)


def region_colors(weights, selected=None) -> np.ndarray:
    """Each deformer's region in its own hue, fading to black with weight (Figure 10).

    A vertex takes the hue of the deformer with the largest weight on it,
    scaled by that weight; vertices in no region are white.

    Parameters
    ----------
    weights : sequence of (V,) float in [0, 1]
        One articulation-weight array per deformer.
    selected : sequence of (V,) bool, optional
        Each deformer's region of general interest; default ``weights > 0``.

    Returns
    -------
    colors : (V, 3) uint8
        RGB.
    """
    if isinstance(weights, np.ndarray) and weights.ndim == 1:
        weights = [weights]
    arrays = [as_vector(w, None, f"weights[{k}]") for k, w in enumerate(weights)]
    if not arrays:
        raise InputError("region_colors needs at least one weight array, got none")
    count = arrays[0].size
    stack = np.vstack([as_vector(w, count, f"weights[{k}]") for k, w in enumerate(arrays)])
    if stack.min() < 0 or stack.max() > 1:
        raise InputError(f"weights must lie in [0, 1], got {stack.min():.3g}..{stack.max():.3g}")
    if selected is None:
        masks = stack > 0
    else:
        if len(selected) != len(arrays):
            raise InputError(f"selected needs one mask per weight array ({len(arrays)}), got {len(selected)}")
        masks = np.vstack([_as_mask(m, count, f"selected[{k}]") for k, m in enumerate(selected)])
    best = np.argmax(np.where(masks, stack, -1.0), axis=0)
    columns = np.arange(count)
    inside = masks[best, columns]
    colours = np.ones((count, 3))
    colours[inside] = _region_hues(len(arrays))[best[inside]] * stack[best, columns][inside, None]
    return np.round(colours * 255).astype(np.uint8)


# -------------------------------------------------------------------- tiling
def side_by_side(images, labels=None, *, gap=4, background=(255, 255, 255), font_scale=0.5) -> np.ndarray:
    """Tile pictures left to right, each with an optional label underneath.

    Parameters
    ----------
    images : sequence of (H_k, W_k, 3) uint8
        Pictures, e.g. from ``snapshot``; shorter ones are padded at the bottom.
    labels : sequence of str, optional
        One caption per picture, drawn centred below it.
    gap : int
        Pixels between pictures.
    background : (3,) RGB in 0..255
        Fill of gaps, padding and the label strip.
    font_scale : float
        OpenCV Hershey font scale of the labels (shrunk to fit narrow pictures).

    Returns
    -------
    image : (H, W, 3) uint8
    """
    images = [_as_image(image, f"images[{k}]") for k, image in enumerate(images)]
    if not images:
        raise InputError("side_by_side needs at least one image, got none")
    if labels is not None:
        labels = [str(label) for label in labels]
        if len(labels) != len(images):
            raise InputError(f"need one label per image ({len(images)}), got {len(labels)}")
    if int(gap) != gap or gap < 0:
        raise InputError(f"gap must be a whole number of pixels >= 0, got {gap}")
    fill = np.asarray(_as_rgb255(background, "background")).astype(np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    strip = 0 if labels is None else int(round(30 * font_scale / 0.5))
    height = max(image.shape[0] for image in images) + strip
    width = sum(image.shape[1] for image in images) + gap * (len(images) - 1)
    canvas = np.empty((height, width, 3), dtype=np.uint8)
    canvas[:] = fill
    left = 0
    for k, image in enumerate(images):
        h, w = image.shape[:2]
        canvas[:h, left:left + w] = image
        if labels is not None and labels[k]:
            _put_label(canvas, labels[k], left, w, height - strip, strip, font, font_scale)
        left += w + gap
    return canvas


def _put_label(canvas, text, left, width, top, strip, font, font_scale):
    """Centre ``text`` in the strip ``[top, top + strip)`` under a picture of ``width`` pixels."""
    (text_w, text_h), _ = cv2.getTextSize(text, font, font_scale, 1)
    if text_w > width - 4:
        font_scale *= max(width - 4, 1) / text_w
        (text_w, text_h), _ = cv2.getTextSize(text, font, font_scale, 1)
    origin = (left + max((width - text_w) // 2, 0), top + (strip + text_h) // 2)
    cv2.putText(canvas, text, origin, font, font_scale, (0, 0, 0), 1, cv2.LINE_AA)


def _as_image(value, name: str) -> np.ndarray:
    image = np.asarray(value)
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)  # greyscale: show it as such
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise InputError(f"{name} must be an (H, W, 3) RGB image, got shape {image.shape}")
    if image.dtype != np.uint8:
        raise InputTypeError(f"{name} must be uint8, got dtype {image.dtype}")
    return np.ascontiguousarray(image[..., :3])
