"""ICT-FaceKit (USC ICT, MIT licence): its neutral face and 53 expression shapes as a BlendShapeRig."""
from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..rigs.blendshape import BlendShapeRig
from .obj import read_obj

#: ICT-FaceKit's face plus head-and-neck skin are its first 11,248 vertices
#: (README table: "Face" [0:9408], "Head and Neck" [9409:11247]).
ICT_SKIN_VERTEX_COUNT = 11248
#: Fifteen ICT-FaceKit shapes around the mouth plus a few (brow, blink) that
#: leak into the lips: the posing tests' and benchmarks' 15-shape ICT rig.
ICT_MOUTH_FIFTEEN = ("jawOpen", "mouthSmile_L", "mouthSmile_R", "mouthFrown_L", "mouthFrown_R", "mouthPucker",
                     "mouthFunnel", "browInnerUp_L", "browDown_L", "eyeBlink_L", "eyeBlink_R", "cheekPuff_L",
                     "mouthLowerDown_L", "mouthLowerDown_R", "mouthUpperUp_L")
_ICT_NEUTRAL = "generic_neutral_mesh.obj"
_ICT_INDICES = "vertex_indices.json"


def _ict_model_dir(path) -> Path:
    """The ``FaceXModel`` folder given it or its parent; clear errors otherwise."""
    if isinstance(path, (bytes, bytearray)) or not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike folder, got {type(path).__name__}")
    root = Path(path).expanduser()
    if not root.exists():
        raise FileNotFoundError(
            f"expected an ICT-FaceKit folder (holding FaceXModel/) at {root}, but it does not exist"
        )
    if not root.is_dir():
        raise FileNotFoundError(f"expected an ICT-FaceKit folder at {root}, found a file")
    for candidate in (root, root / "FaceXModel"):
        if (candidate / _ICT_INDICES).is_file() and (candidate / _ICT_NEUTRAL).is_file():
            return candidate
    found = sorted(p.name for p in root.iterdir())[:10]
    raise FileNotFoundError(
        f"expected {_ICT_NEUTRAL} and {_ICT_INDICES} in {root} or {root / 'FaceXModel'}; "
        f"found {found if found else 'an empty folder'}"
    )


def _ict_indices(model_dir: Path) -> dict:
    with open(model_dir / _ICT_INDICES, encoding="utf-8") as handle:
        indices = json.load(handle)
    for key in ("expressions", "idx_to_landmark_verts"):
        if key not in indices:
            raise ValueError(f"{model_dir / _ICT_INDICES} must have a {key!r} entry, got keys {sorted(indices)}")
    return indices


def ict_landmarks(path) -> np.ndarray:
    """The 68 Multi-PIE landmark vertex ids of an ICT-FaceKit model.

    Parameters
    ----------
    path : str or Path
        The ICT-FaceKit folder (holding ``FaceXModel/``) or ``FaceXModel/``.

    Returns
    -------
    (68,) int64
        ``vertex_indices.json["idx_to_landmark_verts"]``, 0-based ids into the
        neutral mesh (and into a ``skin_only`` rig: all lie on the skin).
    """
    indices = _ict_indices(_ict_model_dir(path))
    return np.asarray(indices["idx_to_landmark_verts"], dtype=np.int64)


def load_ict_facekit(path, expressions=None, skin_only: bool = False, workers: int = 1) -> BlendShapeRig:
    """A blend-shape rig from an ICT-FaceKit folder.

    Reads ``generic_neutral_mesh.obj`` and one OBJ per expression, keeping
    the files' vertex order (26,719 vertices) so that deltas line up.

    Parameters
    ----------
    path : str or Path
        The ICT-FaceKit folder (holding ``FaceXModel/``) or ``FaceXModel/``.
    expressions : sequence of str, optional
        Shape names to load, in the order given; all 53 of
        ``vertex_indices.json["expressions"]`` (in that order) when omitted.
    skin_only : bool
        Keep only the face, head and neck skin (the first 11,248 vertices and
        the triangles among them), dropping eyes, teeth, mouth socket and
        lashes. Vertex ids (and the landmarks) are unchanged.
    workers : int
        Threads reading the expression files. numpy's text parsing holds
        the GIL, so more than one helps only when the files sit on slow
        storage (measured here: all 53 in about 2 s either way).

    Returns
    -------
    BlendShapeRig
        World units are ICT's centimetres. The rig also carries
        ``rig.landmarks``, the (68,) landmark vertex ids.

    Raises
    ------
    FileNotFoundError
        The folder, the neutral mesh, the index file or an expression file is
        missing.
    ValueError
        An unknown expression name, or a shape whose vertex count differs
        from the neutral mesh's.
    """
    model_dir = _ict_model_dir(path)
    indices = _ict_indices(model_dir)
    available = list(indices["expressions"])
    if expressions is None:
        names = available
    else:
        if isinstance(expressions, str):
            raise TypeError(f"expressions must be a sequence of names, got the single string {expressions!r}")
        names = [str(name) for name in expressions]
        unknown = [name for name in names if name not in available]
        if unknown:
            raise ValueError(f"unknown ICT-FaceKit expressions {unknown}; the model has {available}")
    missing = [name for name in names if not (model_dir / f"{name}.obj").is_file()]
    if missing:
        raise FileNotFoundError(
            f"expected one OBJ per expression in {model_dir}; missing {[m + '.obj' for m in missing]}"
        )
    neutral, faces = read_obj(model_dir / _ICT_NEUTRAL)

    def read_shape(name):
        shape, _ = read_obj(model_dir / f"{name}.obj", faces=False)
        if shape.shape != neutral.shape:
            raise ValueError(
                f"{name}.obj must have the neutral mesh's {len(neutral)} vertices, got {len(shape)}"
            )
        return shape

    deltas = np.empty((len(names), len(neutral), 3))
    if names:
        with ThreadPoolExecutor(max_workers=max(1, int(workers))) as pool:
            for k, shape in enumerate(pool.map(read_shape, names)):
                np.subtract(shape, neutral, out=deltas[k])
    if skin_only:
        keep = ICT_SKIN_VERTEX_COUNT
        neutral, deltas = neutral[:keep], deltas[:, :keep]
        faces = faces[np.all(faces < keep, axis=1)]
    rig = BlendShapeRig(neutral, deltas, faces, names)
    landmarks = np.asarray(indices["idx_to_landmark_verts"], dtype=np.int64)
    landmarks.setflags(write=False)
    rig.landmarks = landmarks
    return rig
