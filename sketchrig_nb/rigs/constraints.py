"""Surfaces a deformer keeps its vertices a fixed distance from (paper §3.2.4, Figure 7).

A constraint has ``prepare(rest_points) -> state`` (per-vertex constants,
computed once when a deformer is made), ``apply(state, points) -> points``
(put moved vertices back at their rest distance) and ``to_state()`` /
``from_state`` for files. The paper uses a sphere at the eye; it notes that
other surfaces work by projecting along the normal of the closest point,
which :class:`MeshConstraint` does.
"""
from __future__ import annotations

import numpy as np
import trimesh

from .._validation import InputError, InputTypeError, as_faces, as_number, as_points, as_vector

__all__ = ["SphereConstraint", "MeshConstraint", "CONSTRAINT_KINDS", "as_constraint", "check_spheres"]


class SphereConstraint:
    """Keep vertices at their rest distance from a sphere (an eyeball; paper Figure 7).

    Parameters
    ----------
    center : (3,) float
        World position of the sphere's centre.
    radius : float
        World units, > 0. Keeping the distance to the surface is keeping
        the distance to the centre, so the radius only documents the sphere.
    """

    kind = "sphere"

    def __init__(self, center, radius):
        self.center = as_vector(center, 3, "sphere center")
        radius = as_number(radius, "the sphere's radius")
        if radius <= 0:
            raise InputError(f"the sphere's radius must be a positive length in world units, got {radius}")
        self.radius = radius

    def prepare(self, rest_points) -> np.ndarray:
        """Per-vertex state (k,): rest distance from the centre."""
        return np.linalg.norm(rest_points - self.center, axis=1)

    def apply(self, state, points) -> np.ndarray:
        """Project points (k, 3) radially back to their rest distances ``state`` (k,)."""
        offset = points - self.center
        length = np.sqrt(np.einsum("ij,ij->i", offset, offset))
        scale = np.divide(state, length, out=np.ones_like(length), where=length > 0)
        return self.center + offset * scale[:, None]

    def to_state(self):
        return {"center": self.center.tolist(), "radius": self.radius}, {}

    @classmethod
    def from_state(cls, meta, arrays):
        return cls(meta["center"], meta["radius"])


class MeshConstraint:
    """Keep vertices at their rest distance from a closed surface (§3.2.4's generalisation).

    Each moved vertex is placed along the line from its closest point on the
    surface, at the distance and on the side it had at rest.

    Parameters
    ----------
    vertices : (m, 3) float
    faces : (f, 3) int
    """

    kind = "mesh"

    def __init__(self, vertices, faces):
        self.vertices = as_points(vertices, "constraint vertices", min_count=3)
        self.faces = as_faces(faces, len(self.vertices), "constraint faces")
        self._mesh = trimesh.Trimesh(self.vertices, self.faces, process=False)

    def _closest(self, points):
        closest, _, triangle = trimesh.proximity.closest_point(self._mesh, points)
        normal = self._mesh.face_normals[triangle]
        return closest, normal

    def prepare(self, rest_points) -> np.ndarray:
        """Per-vertex state (k,): signed rest distance from the surface."""
        closest, normal = self._closest(rest_points)
        side = np.sign(np.einsum("ij,ij->i", rest_points - closest, normal))
        return np.where(side == 0, 1.0, side) * np.linalg.norm(rest_points - closest, axis=1)

    def apply(self, state, points) -> np.ndarray:
        closest, normal = self._closest(points)
        offset = points - closest
        length = np.linalg.norm(offset, axis=1)
        direction = np.where(length[:, None] > 1e-12, offset / np.maximum(length, 1e-300)[:, None], normal)
        # Put the vertex back on the side of the surface it started on.
        side = np.sign(np.einsum("ij,ij->i", direction, normal))
        direction *= np.where(side * np.sign(state) < 0, -1.0, 1.0)[:, None]
        return closest + direction * np.abs(state)[:, None]

    def to_state(self):
        return {}, {"vertices": self.vertices, "faces": self.faces}

    @classmethod
    def from_state(cls, meta, arrays):
        return cls(arrays["vertices"], arrays["faces"])


CONSTRAINT_KINDS = {"sphere": SphereConstraint, "mesh": MeshConstraint}


def as_constraint(sphere, constraint):
    """The constraint of a deformer from its ``sphere=(center, radius)`` or ``constraint=`` argument."""
    if sphere is not None and constraint is not None:
        raise InputError("give sphere=(center, radius) or constraint=..., not both")
    if sphere is not None:
        if isinstance(sphere, SphereConstraint):
            return sphere
        try:
            center, radius = sphere
        except (TypeError, ValueError) as error:
            raise InputTypeError(f"sphere must be (center (3,), radius), got {sphere!r}") from error
        return SphereConstraint(center, radius)
    if constraint is not None and not all(hasattr(constraint, m) for m in ("prepare", "apply", "to_state")):
        raise InputTypeError(f"constraint must provide prepare, apply and to_state, got {type(constraint).__name__}")
    return constraint


def check_spheres(spheres) -> dict:
    """``{name: (center (3,), radius)}`` checked once, so a bad sphere is refused before it can be chosen."""
    if spheres is None:
        return {}
    if not isinstance(spheres, dict):
        raise InputTypeError(f"spheres must be a dict of name -> (center (3,), radius), got {type(spheres).__name__}")
    checked = {}
    for name, sphere in spheres.items():
        if str(name) == "none":
            raise InputError("a sphere cannot be named 'none': the dropdown uses it for no sphere")
        try:
            constraint = as_constraint(sphere, None)
        except InputError as error:
            raise type(error)(f"sphere {name!r}: {error}") from None
        checked[str(name)] = (constraint.center, constraint.radius)
    return checked
