"""ICT-FaceKit (USC ICT, MIT licence): its neutral face and 53 expression shapes as a BlendShapeRig."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .._validation import InputError, InputTypeError, as_int_array
from ..io.reading import FileFormatError, check_budget, inside_folder, read_json_file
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
        raise InputTypeError(f"path must be a str or os.PathLike folder, got {type(path).__name__}")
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
    """``vertex_indices.json``, checked: expression names of files in the folder, whole landmark ids."""
    source = model_dir / _ICT_INDICES
    indices = read_json_file(source, "ICT-FaceKit's vertex_indices.json")
    if not isinstance(indices, dict):
        raise FileFormatError(f"{source} must hold a JSON object, got a {type(indices).__name__}")
    for key in ("expressions", "idx_to_landmark_verts"):
        if key not in indices:
            raise FileFormatError(f"{source} must have a {key!r} entry, got keys {sorted(indices)[:20]}")
    names = indices["expressions"]
    if not isinstance(names, list) or not all(isinstance(name, str) for name in names):
        raise FileFormatError(f"{source}: 'expressions' must be a list of names, got {names!r:.80}")
    for k, name in enumerate(names):
        _expression_file(model_dir, name, f"expression {k}")
    if len(set(names)) != len(names):
        twice = sorted({name for name in names if names.count(name) > 1})
        raise FileFormatError(f"{source}: 'expressions' names {twice[:5]} more than once")
    try:
        indices["idx_to_landmark_verts"] = as_int_array(indices["idx_to_landmark_verts"], "idx_to_landmark_verts")
    except InputError as error:
        raise FileFormatError(f"{source}: {error}") from None
    if indices["idx_to_landmark_verts"].ndim != 1:
        raise FileFormatError(f"{source}: 'idx_to_landmark_verts' must be a list of vertex ids")
    return indices


def _expression_file(model_dir: Path, name: str, what: str) -> Path:
    """``model_dir/<name>.obj``, refused unless it is a plain name of a file in that folder."""
    source = model_dir / _ICT_INDICES
    if "/" in name or "\\" in name or name in ("", ".", ".."):
        raise FileFormatError(f"{source}: {what} is {name!r:.80}, which is not the name of a file in "
                              f"{model_dir}; only files in that folder are read")
    return inside_folder(model_dir, f"{name}.obj", source, what)


def _checked_landmarks(indices: dict, vertex_count: int, model_dir: Path) -> np.ndarray:
    """The landmark ids, read-only, refused unless each indexes one of ``vertex_count`` vertices."""
    landmarks = indices["idx_to_landmark_verts"]
    if landmarks.size and (landmarks.min() < 0 or landmarks.max() >= vertex_count):
        raise FileFormatError(f"{model_dir / _ICT_INDICES}: 'idx_to_landmark_verts' holds ids in "
                              f"{landmarks.min()}..{landmarks.max()}, expected ids of the {vertex_count} vertices "
                              f"0..{vertex_count - 1}")
    landmarks = landmarks.copy()
    landmarks.setflags(write=False)
    return landmarks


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
    model_dir = _ict_model_dir(path)
    indices = _ict_indices(model_dir)
    neutral, _ = read_obj(model_dir / _ICT_NEUTRAL, faces=False)
    return _checked_landmarks(indices, len(neutral), model_dir)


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
        Threads reading the expression files; numpy's text parsing holds
        the GIL, so more than one helps only on slow storage.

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
    InputError
        An unknown expression name.
    FileFormatError
        An InputError: ``vertex_indices.json`` names an expression outside
        the folder (``../x``) or a landmark id past the vertices; a shape's
        vertex count differs from the neutral's; the shapes exceed
        :data:`~sketchrig_nb.io.reading.MAX_READ_BYTES`; :func:`read_obj` refuses a file.
    """
    model_dir = _ict_model_dir(path)
    indices = _ict_indices(model_dir)
    available = list(indices["expressions"])
    if expressions is None:
        names = available
    else:
        if isinstance(expressions, str):
            raise InputTypeError(f"expressions must be a sequence of names, got the single string {expressions!r}")
        names = [str(name) for name in expressions]
        unknown = [name for name in names if name not in available]
        if unknown:
            raise InputError(f"unknown ICT-FaceKit expressions {unknown}; the model has {available}")
    missing = [name for name in names if not _expression_file(model_dir, name, repr(name)).is_file()]
    if missing:
        raise FileNotFoundError(
            f"expected one OBJ per expression in {model_dir}; missing {[m + '.obj' for m in missing]}"
        )
    neutral, faces = read_obj(model_dir / _ICT_NEUTRAL)
    check_budget(len(names) * neutral.size * 8, model_dir, f"{len(names)} shapes of {len(neutral)} vertices")

    def read_shape(name):
        shape, _ = read_obj(_expression_file(model_dir, name, repr(name)), faces=False)
        if shape.shape != neutral.shape:
            raise FileFormatError(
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
    rig.landmarks = _checked_landmarks(indices, len(neutral), model_dir)
    return rig
