"""Per-pixel normals and Lambert shading from a headlight, for the rasteriser's winning fragments."""
from __future__ import annotations

import numpy as np

from ..normals import VertexNormals, face_normals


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
