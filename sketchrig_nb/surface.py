"""Picking on a mesh and curves anchored to its surface (paper §3.1, Figure 2).

A stroke's pixels become rays; each ray keeps only its nearest hit, so a
point can never land on a face hidden behind another. A hit is stored as a
face index plus barycentric weights of that face's three vertices, so the
curve follows the surface through any deformation of the same mesh.
"""
from __future__ import annotations

import collections
import hashlib
import threading
from dataclasses import dataclass

import numpy as np
import trimesh

from ._typing import ArrayLike
from ._validation import (
    InputError,
    InputTypeError,
    as_faces,
    as_float_array,
    as_int_array,
    as_pixels,
    as_points,
    as_stroke,
    as_whole,
)
from .camera import Camera, as_camera
from .curves import polyline_length, resample

__all__ = ["Surface", "SurfaceCurve", "PickResult", "project_stroke"]


@dataclass(frozen=True)
class PickResult:
    """Nearest visible hits of pixel rays.

    Attributes
    ----------
    hit : (n,) bool
        Whether each ray met the mesh. Misses are reported, never invented.
    face_ids : (n,) int64
        Triangle hit, -1 for a miss.
    barycentric : (n, 3) float64
        Weights of the triangle's vertices (NaN for a miss).
    points : (n, 3) float64
        World hit points (NaN for a miss).
    """

    hit: np.ndarray
    face_ids: np.ndarray
    barycentric: np.ndarray
    points: np.ndarray


class Surface:
    """A triangle mesh prepared for picking.

    The ray-casting acceleration structure (Embree through trimesh where it
    is installed, an R-tree otherwise) is built once here and reused by every
    :meth:`pick`.

    Parameters
    ----------
    vertices : (V, 3) float
        World positions.
    faces : (f, 3) int
        Triangles.
    """

    def __init__(self, vertices, faces):
        self.vertices = as_points(vertices, "vertices", min_count=3)
        self.faces = as_faces(faces, len(self.vertices))
        if len(self.faces) == 0:
            raise InputError("faces must hold at least one triangle, got none")
        self.vertices.setflags(write=False)
        self.faces.setflags(write=False)
        self._mesh = trimesh.Trimesh(self.vertices, self.faces, process=False, validate=False)
        self._intersector = self._mesh.ray

    @classmethod
    def shared(cls, vertices, faces) -> Surface:
        """A Surface over this mesh, the same object as earlier calls on an equal mesh got.

        Its ray-casting structure is built on the first :meth:`pick` and
        kept, so code that places
        curves on one rest mesh again and again (a video's reference curves,
        clip after clip) pays for it once. Meshes are matched by content
        (a hash of the vertices and faces), so a rig edited in place
        gets a new Surface. The :data:`SHARED_SURFACES` most recent are kept.
        """
        vertices = as_points(vertices, "vertices", min_count=3)
        faces = as_faces(faces, len(vertices))
        digest = hashlib.blake2b(digest_size=16)
        for array in (vertices, faces):
            digest.update(str(array.shape).encode())
            digest.update(np.ascontiguousarray(array).tobytes())
        key = digest.digest()
        with _SHARED_LOCK:
            surface = _SHARED.pop(key, None)
            if surface is None:
                surface = cls(vertices, faces)
            _SHARED[key] = surface
            while len(_SHARED) > SHARED_SURFACES:
                _SHARED.popitem(last=False)
        return surface

    def updated(self, vertices) -> Surface:
        """A surface over the same faces with new (posed) vertex positions."""
        return Surface(vertices, self.faces)

    def pick(self, camera: Camera, pixels: ArrayLike) -> PickResult:
        """Cast pixel rays and keep each ray's nearest hit.

        Parameters
        ----------
        camera : Camera
        pixels : (n, 2) float
            Canvas pixels, origin top-left, y down.

        Returns
        -------
        PickResult
        """
        camera = as_camera(camera)
        pixels = as_pixels(pixels, "pixels")
        origins, directions = camera.rays(pixels)
        face_ids = np.asarray(self._intersector.intersects_first(origins, directions), dtype=np.int64)
        hit = face_ids >= 0
        barycentric = np.full((len(pixels), 3), np.nan)
        points = np.full((len(pixels), 3), np.nan)
        if hit.any():
            bary, point = _ray_triangle_barycentric(
                origins[hit], directions[hit], self.vertices[self.faces[face_ids[hit]]]
            )
            barycentric[hit] = bary
            points[hit] = point
        return PickResult(hit, face_ids, barycentric, points)

    def depth_behind(self, camera: Camera, points) -> np.ndarray:
        """How far (n,) world units each world point (n, 3) lies behind the surface seen along its pixel ray.

        The distance from the eye to the point less the distance to the ray's
        nearest hit; 0 for a point on the seen surface (and where the ray
        misses, which only round-off at a silhouette does for a point on the mesh).
        """
        points = as_points(points, "points")
        result = self.pick(camera, camera.project(points)[0])
        distance = camera.distances(points)
        seen = np.where(result.hit, np.linalg.norm(np.nan_to_num(result.points) - camera.position, axis=1), distance)
        return np.maximum(distance - seen, 0.0)

    def visible(self, camera: Camera, points, tolerance: float = 1e-3) -> np.ndarray:
        """Whether each world point (n, 3) is the nearest surface along its pixel ray.

        ``tolerance`` is relative to the point's distance from the eye.
        """
        points = as_points(points, "points")
        pixels, depth = camera.project(points)
        result = self.pick(camera, pixels)
        distance = camera.distances(points)
        hit_distance = np.where(result.hit, np.linalg.norm(result.points - camera.position, axis=1), np.inf)
        return (depth > 0) & (hit_distance >= distance * (1 - tolerance))


def _ray_triangle_barycentric(origins, directions, triangles):
    """Barycentric weights (n, 3) and points (n, 3) where rays meet their triangles.

    Moller-Trumbore on the one triangle per ray that the intersector chose,
    so the weights are exact for that triangle and clipped into it against
    round-off at edges.
    """
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    edge1, edge2 = b - a, c - a
    p = np.cross(directions, edge2)
    det = np.einsum("ij,ij->i", edge1, p)
    det = np.where(np.abs(det) < 1e-300, 1e-300, det)
    s = origins - a
    u = np.einsum("ij,ij->i", s, p) / det
    q = np.cross(s, edge1)
    v = np.einsum("ij,ij->i", directions, q) / det
    bary = np.clip(np.column_stack([1 - u - v, u, v]), 0.0, 1.0)
    bary /= bary.sum(axis=1, keepdims=True)
    points = np.einsum("ij,ijk->ik", bary, triangles)
    return bary, points


#: How many meshes :meth:`Surface.shared` keeps (each holds its ray-casting structure, a few MB).
SHARED_SURFACES = 4
_SHARED: collections.OrderedDict = collections.OrderedDict()
_SHARED_LOCK = threading.Lock()


class SurfaceCurve:
    """An ordered set of surface anchors: the paper's reference or constraint curve.

    Parameters
    ----------
    corners : (n, 3) int
        The three vertex ids of the face each anchor lies on.
    barycentric : (n, 3) float
        Weights of those vertices; rows sum to 1.
    face_ids : (n,) int, optional
        The face of each anchor, kept for display and files.
    stroke : (m, 2) float, optional
        The pixels the curve was drawn as, kept for display and files.
    """

    def __init__(self, corners, barycentric, face_ids=None, stroke=None):
        corners = as_int_array(corners, "corners (vertex ids)")
        if corners.ndim != 2 or corners.shape[1] != 3 or len(corners) < 2:
            raise InputError(f"corners must be (n, 3) vertex ids with n >= 2, got shape {corners.shape}")
        if corners.min() < 0:
            raise InputError(f"corners must be vertex ids >= 0, got {corners.min()}")
        barycentric = as_points(barycentric, "barycentric", dim=3)
        if len(barycentric) != len(corners):
            raise InputError(f"need one barycentric row per anchor: {len(corners)} anchors, got {len(barycentric)}")
        # A point on a triangle has weights in [0, 1] summing to 1; others lie off the surface.
        outside = (barycentric < -1e-9).any(axis=1) | (barycentric > 1 + 1e-9).any(axis=1)
        if outside.any() or np.any(np.abs(barycentric.sum(axis=1) - 1) > 1e-6):
            row = int(np.flatnonzero(outside | (np.abs(barycentric.sum(axis=1) - 1) > 1e-6))[0])
            raise InputError(f"barycentric rows must be weights in [0, 1] that sum to 1, got "
                             f"{barycentric[row].tolist()} for anchor {row}")
        self.corners = corners
        self.barycentric = barycentric
        if face_ids is not None:
            face_ids = as_int_array(face_ids, "face_ids")
            if face_ids.shape != (len(corners),) or (face_ids.size and face_ids.min() < 0):
                raise InputError(f"face_ids must be ({len(corners)},) face indices >= 0, got shape {face_ids.shape}")
        self.face_ids = face_ids
        self.stroke = None if stroke is None else as_stroke(stroke, "stroke")
        # Build once: the unique vertices under the curve and where each
        # corner sits among them, so posing evaluates only those vertices.
        self.vertex_ids, inverse = np.unique(corners, return_inverse=True)
        self._local = inverse.reshape(corners.shape)
        for array in (self.corners, self.barycentric, self.vertex_ids, self._local):
            array.setflags(write=False)

    def __len__(self):
        return len(self.corners)

    def points(self, vertices) -> np.ndarray:
        """3D anchor positions (n, 3) on a mesh with these (V, 3) vertex positions."""
        vertices = as_float_array(vertices, "vertices")
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) <= self.corners.max():
            raise InputError(
                f"vertices must be (V, 3) with V > {self.corners.max()}, got shape {vertices.shape}"
            )
        return np.einsum("ij,ijk->ik", self.barycentric, vertices[self.corners])

    def points_from_subset(self, subset_vertices) -> np.ndarray:
        """Anchor positions (n, 3) from the positions of ``self.vertex_ids`` only (k, 3)."""
        return np.einsum("ij,ijk->ik", self.barycentric, subset_vertices[self._local])

    def subset_matrix(self) -> np.ndarray:
        """(n, k) matrix W with points = W @ vertices[vertex_ids]: the curve is linear in the mesh."""
        matrix = np.zeros((len(self), len(self.vertex_ids)))
        rows = np.repeat(np.arange(len(self)), 3)
        np.add.at(matrix, (rows, self._local.reshape(-1)), self.barycentric.reshape(-1))
        return matrix

    def reversed(self) -> SurfaceCurve:
        stroke = None if self.stroke is None else self.stroke[::-1]
        faces = None if self.face_ids is None else self.face_ids[::-1]
        return SurfaceCurve(self.corners[::-1], self.barycentric[::-1], faces, stroke)

    def __repr__(self):
        return f"SurfaceCurve({len(self)} anchors over {len(self.vertex_ids)} vertices)"


def default_anchor_count(stroke_length_px: float) -> int:
    """How many anchors a stroke of this length gets: one per ~4 px, 8 to 64."""
    return int(np.clip(round(stroke_length_px / 4.0) + 1, 8, 64))


def project_stroke(surface: Surface, camera: Camera, stroke, count: int | None = None) -> SurfaceCurve:
    """Project a drawn stroke onto the nearest visible faces (paper Figure 2).

    Parameters
    ----------
    surface : Surface
        The mesh as currently shown.
    camera : Camera
        The camera the stroke was drawn through.
    stroke : (m, 2) float
        Canvas pixels, m >= 2.
    count : int, optional
        Number of anchors to sample evenly along the stroke before
        projecting; by default one per ~4 px (8 to 64).

    Returns
    -------
    SurfaceCurve
        The anchors of the samples that hit the mesh, in stroke order.

    Raises
    ------
    ValueError
        When fewer than two samples of the stroke land on the mesh.
    """
    if not isinstance(surface, Surface):
        raise InputTypeError(f"surface must be a Surface, got {type(surface).__name__}")
    stroke = as_stroke(stroke)
    length = polyline_length(stroke)
    if length <= 0:
        raise InputError("stroke has zero length: draw a line rather than a dot")
    count = default_anchor_count(length) if count is None else as_whole(count, "count (anchors)", 2, 100_000)
    samples = resample(stroke, count)
    picked = surface.pick(camera, samples)
    if picked.hit.sum() < 2:
        raise InputError(
            f"the stroke missed the mesh ({int(picked.hit.sum())} of {count} samples landed on it): "
            "draw over the face itself"
        )
    faces = picked.face_ids[picked.hit]
    return SurfaceCurve(surface.faces[faces], picked.barycentric[picked.hit], faces, stroke)
