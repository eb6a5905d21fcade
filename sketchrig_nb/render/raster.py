"""The z-buffered rasteriser behind :func:`~sketchrig_nb.render.snapshot`: triangles to per-pixel fragments."""
from __future__ import annotations

import numpy as np

from .._validation import as_faces, as_points
from ..camera import as_camera

_BATCH_SAMPLES = 1 << 20  # samples per edge-function batch: ~25 MB of float64 temporaries
_SHIFT = 4  # cv2 drawing with 4 fractional bits: sub-pixel placement of anti-aliased lines
_EMPTY_KEY = np.iinfo(np.int64).max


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
