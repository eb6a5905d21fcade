"""Faces to work on: the generated demo face, the ICT-FaceKit loader, data paths.

Coordinate convention shared by both faces (and by ICT-FaceKit itself): units
are about centimetres, ``y`` is up, the face looks down ``+z`` (the viewer sits
at ``+z``), and ``+x`` is the character's left, so a ``_L`` shape moves
vertices with ``x > 0``, which a front camera shows on the right of the image.

Real data is never copied into the project: it is reached through an explicit
path or the ``SKETCHRIG_DATA`` environment variable (a folder holding
``ict-facekit/`` and ``grid/``), and code falls back to :func:`demo_face` when
it is absent.

Modules: :mod:`.demo` (the generated face, built by :mod:`.facegen`),
:mod:`.demo_rig` (the paper's 15-deformer rig on it, from scripted strokes),
:mod:`.ict` and :mod:`.obj` (ICT-FaceKit), :mod:`.grid` (GRID clips),
:mod:`.paths` (where the real data is).
"""
from .demo import DEMO_FIFTEEN, demo_camera, demo_face, demo_face_anatomy, demo_face_features
from .grid import GRID_FRAME0_CURVES
from .ict import ICT_MOUTH_FIFTEEN, ICT_SKIN_VERTEX_COUNT, ict_landmarks, load_ict_facekit
from .obj import read_obj
from .paths import DATA_ENV, data_path, grid_path, ict_facekit_path

__all__ = [
    "demo_face",
    "demo_face_features",
    "demo_face_anatomy",
    "demo_camera",
    "load_ict_facekit",
    "ict_landmarks",
    "read_obj",
    "data_path",
    "ict_facekit_path",
    "grid_path",
    "ICT_SKIN_VERTEX_COUNT",
    "DEMO_FIFTEEN",
    "ICT_MOUTH_FIFTEEN",
    "GRID_FRAME0_CURVES",
    "DATA_ENV",
]
