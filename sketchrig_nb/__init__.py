"""sketchrig_nb: sketch facial rigs and poses in Jupyter.

An implementation of E. Chang and O. C. Jenkins, "Sketching Articulation and
Pose for Facial Animation" (SCA 2006): reference and target curves sketched
over a mesh pose any rig (§3.1), build deformers (§3.2) and animate a face
from video (§4).

The core (this package, minus ``widgets``) needs only numpy, scipy, trimesh
and OpenCV; the notebook tools live in :mod:`sketchrig_nb.widgets`.
"""
from .camera import Camera
from .rigs import BlendShapeRig, Rig

__version__ = "0.1.0"

__all__ = ["Camera", "Rig", "BlendShapeRig"]
