"""Triangle and vertex normals of a mesh, for shading (render.py, the browser view, glTF export).

One implementation for all three: face normals by the cross product of two
edges (their length is twice the triangle's area, so summing them weights
each face by its area), vertex normals as the normalised sum over the faces
around each vertex. The face-to-vertex sum is a sparse (V, f) incidence
matrix prepared once per triangulation, because the browser view recomputes
normals for every pose it shows (the site's design notes have the figures).
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

from ._typing import ArrayLike, Points

__all__ = ["face_normals", "VertexNormals", "vertex_normals", "folded_faces"]


def face_normals(vertices: ArrayLike, faces: ArrayLike) -> Points:
    """(f, 3) area-weighted (unnormalised) triangle normals, right-hand winding.

    Parameters
    ----------
    vertices : (V, 3) float
    faces : (f, 3) int
    """
    return _face_normals(np.asarray(vertices, dtype=np.float64), np.ascontiguousarray(np.asarray(faces).T))


def _face_normals(vertices, corners) -> np.ndarray:
    # ``corners`` is faces transposed, (3, f) contiguous: np.take on a contiguous
    # index array gathers faster than fancy indexing with a column of faces.
    a, b, c = (np.take(vertices, corners[k], axis=0) for k in range(3))
    e, g = b - a, c - a
    normals = np.empty((corners.shape[1], 3))
    np.subtract(e[:, 1] * g[:, 2], e[:, 2] * g[:, 1], out=normals[:, 0])
    np.subtract(e[:, 2] * g[:, 0], e[:, 0] * g[:, 2], out=normals[:, 1])
    np.subtract(e[:, 0] * g[:, 1], e[:, 1] * g[:, 0], out=normals[:, 2])
    return normals


class VertexNormals:
    """Unit vertex normals of a fixed triangulation, with the face-to-vertex sum prepared once.

    Parameters
    ----------
    faces : (f, 3) int
    vertex_count : int

    Calling it with vertices (V, 3) (and optionally their ``per_face``
    normals, if already computed) returns (V, 3) float64 unit normals; a
    vertex no face uses gets +z.
    """

    def __init__(self, faces, vertex_count: int):
        self.faces = np.asarray(faces, dtype=np.int64)
        self._corners = np.ascontiguousarray(self.faces.T)
        rows = self.faces.ravel()
        columns = np.repeat(np.arange(len(self.faces)), 3)
        self.incidence = sparse.csr_matrix((np.ones(len(rows)), (rows, columns)),
                                           shape=(int(vertex_count), len(self.faces)))

    def __call__(self, vertices, per_face=None) -> np.ndarray:
        if per_face is None:
            per_face = _face_normals(np.asarray(vertices, dtype=np.float64), self._corners)
        summed = self.incidence @ per_face
        length = np.sqrt(np.einsum("ij,ij->i", summed, summed))
        unused = length == 0
        summed[unused] = (0.0, 0.0, 1.0)
        length[unused] = 1.0
        return summed / length[:, None]


def vertex_normals(vertices: ArrayLike, faces: ArrayLike) -> Points:
    """(V, 3) unit vertex normals, area-weighted; +z for vertices no face uses."""
    return VertexNormals(faces, len(vertices))(vertices)


def folded_faces(before: ArrayLike, after: ArrayLike, faces: ArrayLike) -> np.ndarray:
    """Indices (k,) int64 of the triangles whose normal turns by more than 90 degrees from ``before`` to ``after``.

    A smooth deformation bends triangles; one that turns a triangle past a
    right angle has folded the surface over onto itself there (a deformer
    that compresses the skin between its lassos by more than their gap).
    Triangles of no area in either position are left out.

    Parameters
    ----------
    before, after : (V, 3) float
        Two positions of the same mesh, world units.
    faces : (f, 3) int
    """
    faces = np.asarray(faces)
    first, second = face_normals(before, faces), face_normals(after, faces)
    scale = np.linalg.norm(first, axis=1) * np.linalg.norm(second, axis=1)
    turned = np.einsum("ij,ij->i", first, second) < 0
    return np.flatnonzero(turned & (scale > 0)).astype(np.int64)
