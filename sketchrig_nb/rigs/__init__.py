"""Articulation spaces: the Rig protocol and its implementations."""
from .base import Rig
from .blendshape import BlendShapeRig
from .constraints import MeshConstraint, SphereConstraint
from .sketch import SketchDeformer, SketchRig

__all__ = ["Rig", "BlendShapeRig", "SketchDeformer", "SketchRig", "SphereConstraint", "MeshConstraint"]
