"""Articulation spaces: the Rig protocol and its implementations."""
from .base import Rig
from .blendshape import BlendShapeRig

__all__ = ["Rig", "BlendShapeRig"]
