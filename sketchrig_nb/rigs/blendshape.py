"""Blend-shape rigs: ``neutral + sum_k x_k * delta_k``."""
from __future__ import annotations

import numpy as np

from .._validation import InputError, as_bounds, as_faces, as_float_array, as_landmark_ids, as_points
from .base import Rig
from .registry import register_rig

__all__ = ["BlendShapeRig"]


@register_rig("blendshape")
class BlendShapeRig(Rig):
    """A linear rig of blend-shape deltas.

    Parameters
    ----------
    neutral : (V, 3) float
        The rest mesh, world units.
    deltas : (d, V, 3) float
        Per-shape displacements ``shape - neutral``.
    faces : (f, 3) int
        Triangles.
    names : sequence of d str
        Shape names (ARKit-style where the source has them).
    bounds : (d, 2) float, optional
        Parameter ranges; ``[0, 1]`` for every shape by default.

    Notes
    -----
    Deltas are kept twice, prepared once: dense float64 ``(V, 3, d)`` for
    subset evaluation (a gather of the k vertices under a curve, then a
    (3k, d) matrix product: exact, used by posing) and as a float32 ``(d,
    3V)`` matrix for full-mesh evaluation (display, video, export), where
    only the shapes with a non-zero weight are summed. Full-mesh positions
    therefore carry float32 rounding of the displacement, about 1e-7 of a
    shape's largest motion (far below a pixel); the rest pose is exact.
    """

    is_linear = True

    def __init__(self, neutral, deltas, faces, names, bounds=None):
        neutral = as_points(neutral, "neutral", min_count=3)
        vertex_count = len(neutral)
        deltas = as_float_array(deltas, "deltas")
        if deltas.ndim != 3 or deltas.shape[1:] != (vertex_count, 3):
            raise InputError(
                f"deltas must be (d, {vertex_count}, 3) to match the neutral mesh's "
                f"{vertex_count} vertices, got shape {deltas.shape}"
            )
        if not np.all(np.isfinite(deltas)):
            raise InputError("deltas must be finite, got NaN or infinite values")
        names = tuple(str(name) for name in names)
        if len(names) != len(deltas):
            raise InputError(f"need one name per shape: {len(deltas)} shapes, got {len(names)} names")
        if len(set(names)) != len(names):
            raise InputError("shape names must be unique")
        faces = as_faces(faces, vertex_count)
        if bounds is None:
            bounds = np.tile([0.0, 1.0], (len(names), 1))
        bounds = as_bounds(bounds, len(names))
        self.names = names
        self.rest_vertices = neutral
        self.faces = faces
        self.bounds = bounds
        self.rest = np.clip(np.zeros(len(names)), bounds[:, 0], bounds[:, 1])
        self.deltas = deltas
        # (V, 3, d): one contiguous gather per vertex subset.
        self._by_vertex = np.ascontiguousarray(np.moveaxis(deltas, 0, -1))
        self._rows32 = np.ascontiguousarray(deltas.reshape(len(names), vertex_count * 3), dtype=np.float32)
        self._flat_rest = self.rest_vertices.reshape(-1)
        for array in (self.rest_vertices, self.faces, self.bounds, self.rest, self.deltas, self._by_vertex):
            array.setflags(write=False)

    def _deform(self, x, vertex_ids):
        if vertex_ids is None:
            used = np.flatnonzero(x)
            if used.size == 0:
                return self.rest_vertices.copy()
            if used.size == len(x):
                motion = x.astype(np.float32) @ self._rows32
            else:
                motion = x[used].astype(np.float32) @ self._rows32[used]
            return (self._flat_rest + motion).reshape(-1, 3)
        return self.rest_vertices[vertex_ids] + self._by_vertex[vertex_ids] @ x

    def jacobian(self, x, vertex_ids):
        ids = self.check_vertex_ids(vertex_ids)
        return self._by_vertex[ids].copy()

    def subset_basis(self, vertex_ids):
        ids = self.check_vertex_ids(vertex_ids)
        return self.rest_vertices[ids].copy(), self._by_vertex[ids].copy()

    def influence(self, vertex_ids):
        ids = self.check_vertex_ids(vertex_ids)
        span = np.abs(self.bounds).max(axis=1)
        return np.abs(self._by_vertex[ids]).max(axis=(0, 1), initial=0.0) * span

    def to_state(self):
        """(meta, arrays) for :func:`sketchrig_nb.io.save_rig`."""
        meta = {"names": list(self.names)}
        arrays = {"neutral": self.rest_vertices, "deltas": self.deltas, "faces": self.faces, "bounds": self.bounds}
        landmarks = getattr(self, "landmarks", None)
        if landmarks is not None:           # the 68 landmark vertices, shipped or found (video.rig_landmarks)
            arrays["landmarks"] = np.asarray(landmarks, dtype=np.int64)
        return meta, arrays

    @classmethod
    def from_state(cls, meta, arrays):
        rig = cls(arrays["neutral"], arrays["deltas"], arrays["faces"], meta["names"], arrays["bounds"])
        if "landmarks" in arrays:
            rig.landmarks = _checked_landmarks(arrays["landmarks"], rig.n_vertices)
        return rig

    def subset(self, names) -> BlendShapeRig:
        """A rig of only the named shapes, in the given order."""
        missing = [name for name in names if name not in self.names]
        if missing:
            raise InputError(f"unknown shape names {missing}; this rig has {list(self.names)}")
        index = [self.names.index(name) for name in names]
        rig = BlendShapeRig(self.rest_vertices, self.deltas[index], self.faces, names, self.bounds[index])
        if getattr(self, "landmarks", None) is not None:      # the same mesh: the same landmark vertices
            rig.landmarks = self.landmarks
        return rig

    def __repr__(self):
        return (f"BlendShapeRig({len(self.names)} shapes, {self.n_vertices} vertices, "
                f"{len(self.faces)} faces)")


def _checked_landmarks(ids, n_vertices) -> np.ndarray:
    """(68,) read-only int64 landmark vertex ids, each a vertex of the mesh; InputError otherwise."""
    ids = as_landmark_ids(ids, n_vertices, "landmarks")
    ids.setflags(write=False)
    return ids
