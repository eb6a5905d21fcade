"""sketchrig_nb: sketch facial rigs and poses in Jupyter.

An implementation of E. Chang and O. C. Jenkins, "Sketching Articulation and
Pose for Facial Animation" (SCA 2006): reference and target curves sketched
over a mesh pose any rig (§3.1), build deformers (§3.2) and animate a face
from video (§4).

The core (this package, minus ``widgets``) needs only numpy, scipy, trimesh
and OpenCV; the notebook tools live in :mod:`sketchrig_nb.widgets`.
"""
from . import datasets, io, render
from .animation import Animation, animate
from .articulation import estimate_reference_curve, select_regions
from .camera import Camera
from .posing import PoseResult, pose
from .gltf import export_glb, load_gltf_rig
from .retargeting import reference_strokes, retarget
from .rigs import BlendShapeRig, Rig, SketchDeformer, SketchRig, SphereConstraint
from .surface import Surface, SurfaceCurve, project_stroke
from .video import TrackedCurves, Video, curves_from_landmarks, read_video, track_curves

__version__ = "0.1.0"

__all__ = [
    "Camera", "Surface", "SurfaceCurve", "project_stroke",
    "Rig", "BlendShapeRig", "SketchDeformer", "SketchRig", "SphereConstraint",
    "pose", "PoseResult", "select_regions", "estimate_reference_curve",
    "read_video", "Video", "track_curves", "TrackedCurves", "curves_from_landmarks",
    "retarget", "reference_strokes", "animate", "Animation", "export_glb", "load_gltf_rig",
    "datasets", "io", "render",
]
