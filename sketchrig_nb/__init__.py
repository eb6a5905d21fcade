"""sketchrig_nb: sketch facial rigs and poses in Jupyter.

An implementation of E. Chang and O. C. Jenkins, "Sketching Articulation and
Pose for Facial Animation" (SCA 2006): reference and target curves sketched
over a mesh pose any rig (§3.1), build deformers (§3.2) and animate a face
from video (§4).

The core (this package, minus ``widgets``) needs only numpy, scipy, trimesh
and OpenCV; the notebook tools live in :mod:`sketchrig_nb.widgets`.
"""
import sys as _sys

from . import datasets, io, posing, render, video
from ._version import __version__  # noqa: F401  (sketchrig_nb.__version__)
from .articulation import estimate_reference_curve, select_regions
from .camera import Camera
from .datasets import demo_rig as _demo_rig
from .gltf import export_glb, load_gltf_rig
from .posing import PoseResult, pose
from .rigs import BlendShapeRig, Rig, SketchDeformer, SketchRig, SphereConstraint
from .surface import Surface, SurfaceCurve, project_stroke
from .video import (
    Animation,
    TrackedCurves,
    Video,
    animate,
    curves_from_landmarks,
    read_video,
    reference_strokes,
    retarget,
    track_curves,
)

# Module paths from before the posing/, video/ and datasets/ subpackages (0.1)
# stay importable: ``from sketchrig_nb.retargeting import retarget`` still works.
_MOVED = {"retargeting": video.retargeting, "animation": video.sequence, "pose_problem": posing.problem,
          "correspondence": posing.correspondence, "solvers": posing.qp, "_kernels": posing._kernels,
          "demo_rig": _demo_rig, "_facegen": datasets.facegen}
for _old, _module in _MOVED.items():
    _sys.modules[f"{__name__}.{_old}"] = _module

__all__ = [
    "Camera", "Surface", "SurfaceCurve", "project_stroke",
    "Rig", "BlendShapeRig", "SketchDeformer", "SketchRig", "SphereConstraint",
    "pose", "PoseResult", "select_regions", "estimate_reference_curve",
    "read_video", "Video", "track_curves", "TrackedCurves", "curves_from_landmarks",
    "retarget", "reference_strokes", "animate", "Animation", "export_glb", "load_gltf_rig",
    "datasets", "io", "render",
]
