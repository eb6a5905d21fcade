"""The procedural demo face: geometry and blend shapes from numpy alone.

Layout (centimetres; y up, the face looks down +z, +x is the character's left):

* **Skin**: a cube-sphere (six gridded cube faces pushed onto a star-shaped
  head, so every quad is nearly square and there is no pole) around the star
  centre ``HEAD_CENTER``. The base head is a smooth union of a cranium, a
  face/jaw mass and a neck (radial functions, so the surface cannot fold);
  features are then sculpted as height-field displacements towards the viewer
  (brow ridge, eye sockets, nose, cheeks, lips, chin) and ears as sideways
  displacements. Grids are denser across the face.
* **Mouth**: one grid row of the front face is cut between the mouth corners
  (its vertices are duplicated, the lower lip uses the copies), and a closed
  pouch, the mouth cavity, is sewn to the cut so that the skin stays one
  closed surface whose lips can part.
* **Eyes**: icosphere eyeballs with a slight cornea, and for each eye an upper
  and a lower eyelid: thick partial spherical shells (inner radius
  ``LID_INNER``) around the eyeball whose margins leave an almond opening.
  The shells reach past the eye's equator, into the socket, so the skin hides
  their far edges.

Blend shapes are displacement fields evaluated at the rest vertices; the
jaw and the lids move by true rotations (jaw about ``JAW_HINGE``, lids about
the eye centre) with per-vertex angles, so distances to the hinge axis and
to the eye centre are preserved exactly at weight 1.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .eyes import _eyeball, _lid, _mirror
from .features import _features
from .fields import EYE_CENTER, EYE_RADIUS, JAW_HINGE, JAW_OPEN_DEG, LID_INNER, LID_THICKNESS
from .shapes import _Shapes
from .skin import _skin


@dataclass(frozen=True)
class DemoFace:
    """Everything :func:`build_demo_face` makes (see ``datasets.demo_face``)."""

    vertices: np.ndarray      # (V, 3) float64, cm
    faces: np.ndarray         # (F, 3) int64, counter-clockwise seen from outside
    names: tuple              # (d,) shape names
    deltas: np.ndarray        # (d, V, 3) shape - neutral
    features: dict            # name -> (k,) int64 vertex ids
    anatomy: dict             # hinge, eye centres, part ranges


def _assemble():
    """All parts in one vertex list: skin, eyeballs, lids (L upper, L lower, R upper, R lower)."""
    skin = _skin()
    parts, points, faces = {}, [], []

    def add(name, part_points, part_faces):
        start = sum(len(p) for p in points)
        parts[name] = (start, start + len(part_points))
        points.append(part_points)
        faces.append(part_faces + start)

    add("skin", skin["points"], skin["faces"])
    ball, ball_faces = _eyeball()
    add("eyeball_L", ball, ball_faces)
    add("eyeball_R", _mirror(ball), ball_faces[:, [0, 2, 1]])
    lids = {}
    for upper, name in ((True, "upper_lid"), (False, "lower_lid")):
        r_in = LID_INNER + (0.02 if upper else 0.0)
        lids[name] = _lid(upper, r_in, r_in + LID_THICKNESS - (0.0 if upper else 0.02))
    for side in ("L", "R"):
        for name in ("upper_lid", "lower_lid"):
            lid_points, lid_faces = lids[name][0], lids[name][1]
            if side == "R":  # mirror image: reflect x and reverse the winding
                lid_points, lid_faces = _mirror(lid_points), lid_faces[:, [0, 2, 1]]
            add(f"{name}_{side}", lid_points, lid_faces)
    vertices = np.concatenate(points)
    return vertices, np.concatenate(faces).astype(np.int64), parts, skin, lids


def build_demo_face() -> DemoFace:
    """Generate the demo face: geometry, 29 shapes, features and anatomy."""
    vertices, faces, parts, skin, lids = _assemble()
    shapes = _Shapes(vertices, parts, skin, lids).all()
    names = tuple(shapes)
    deltas = np.stack([shapes[name] for name in names])
    anatomy = {
        "jaw_hinge_point": JAW_HINGE.copy(),
        "jaw_hinge_axis": np.array([1.0, 0.0, 0.0]),
        "jaw_open_degrees": JAW_OPEN_DEG,
        "eye_center_L": EYE_CENTER.copy(),
        "eye_center_R": EYE_CENTER * np.array([-1.0, 1.0, 1.0]),
        "eye_radius": EYE_RADIUS,
        "lid_radius": LID_INNER,
        "parts": dict(parts),
        "mouth_cavity": skin["cavity"],
    }
    features = _features(vertices, parts, skin, lids)
    return DemoFace(vertices, faces, names, deltas, features, anatomy)
