"""Notebook tools: sketch on a 3D face to pose a rig or build one.

``PosingTool`` and ``ArticulationTool`` are displayed like any widget; a
``Viewport`` is the pythreejs view with its ipycanvas sketch layer, and a
``Player`` plays an ``Animation`` beside its video, and a ``Webcam`` sends the
browser's camera frames to the kernel for a ``PuppetTool``, whose rig follows
the face in them. Constructors never call ``display()``.
"""
from .articulation_tool import ArticulationTool
from .player import Player
from .posing_tool import PosingTool
from .puppet_tool import PuppetTool
from .viewport import Overlay, Viewport
from .webcam import Webcam

__all__ = ["PosingTool", "ArticulationTool", "PuppetTool", "Player", "Viewport", "Overlay", "Webcam"]
