"""sketchrig_nb: sketch facial rigs and poses in Jupyter.

An implementation of E. Chang and O. C. Jenkins, "Sketching Articulation and
Pose for Facial Animation" (SCA 2006): reference and target curves sketched
over a mesh pose any rig (§3.1), build deformers (§3.2) and animate a face
from video (§4).

The core (this package, minus ``widgets``) needs only numpy, scipy, trimesh
and OpenCV; the notebook tools live in :mod:`sketchrig_nb.widgets`.
"""
from . import datasets, io, render
from .camera import Camera
from .posing import PoseResult, pose
from .rigs import BlendShapeRig, Rig
from .surface import Surface, SurfaceCurve, project_stroke

__version__ = "0.1.0"

__all__ = ["Camera", "Surface", "SurfaceCurve", "project_stroke", "Rig", "BlendShapeRig", "pose", "PoseResult",
           "datasets", "io", "render"]


def _optional_exports():
    """Names from modules that other layers add (articulation, video); imported when present."""
    names = {
        "articulation": ("select_regions", "estimate_reference_curve"),
        "rigs.sketch": ("SketchDeformer", "SketchRig"),
        "video": ("track_curves", "read_video", "TrackedCurves"),
        "retarget": ("retarget",),
        "animation": ("animate", "Animation"),
    }
    import importlib
    for module, attributes in names.items():
        try:
            loaded = importlib.import_module(f".{module}", __name__)
        except ImportError:
            continue
        for attribute in attributes:
            if hasattr(loaded, attribute):
                globals()[attribute] = getattr(loaded, attribute)
                __all__.append(attribute)


_optional_exports()
