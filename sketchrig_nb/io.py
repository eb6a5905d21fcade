"""Our files: a JSON description beside an ``.npz`` of arrays.

``save_rig("face")`` writes ``face.json`` (format version, kind, names and
every scalar setting, readable by a person) and ``face.npz`` (the arrays).
Nothing is pickled: arrays load with ``allow_pickle=False``. Both files are
written to temporary names and renamed into place, so a crash mid-write
leaves the previous save intact. A round trip is exact.

A rig class takes part by providing ``to_state() -> (meta: dict, arrays:
dict)`` and ``from_state(meta, arrays)`` and registering under a kind with
:func:`register_rig`.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .surface import SurfaceCurve

__all__ = ["save_rig", "load_rig", "save_curves", "load_curves", "register_rig", "atomic_write",
           "FORMAT_VERSION", "save_bundle", "load_bundle"]

FORMAT_VERSION = 1
_RIG_KINDS: dict = {}


def register_rig(kind: str):
    """Class decorator: save and load instances of this rig class under ``kind``."""
    def decorate(cls):
        _RIG_KINDS[kind] = cls
        cls.file_kind = kind
        return cls
    return decorate


def _paths(path) -> tuple[Path, Path]:
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    return stem.with_suffix(".json"), stem.with_suffix(".npz")


def atomic_write(path, write) -> None:
    """Call ``write(file_object)`` on a temporary file, then rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def save_bundle(path, kind: str, meta: dict, arrays: dict) -> Path:
    """Write ``meta`` (JSON-ready) and ``arrays`` (name -> ndarray) as path.json + path.npz."""
    json_path, npz_path = _paths(path)
    document = {"format": FORMAT_VERSION, "kind": kind, **meta, "arrays": sorted(arrays)}
    text = json.dumps(document, indent=1, allow_nan=False).encode()
    for name, array in arrays.items():
        if np.asarray(array).dtype == object:
            raise TypeError(f"array {name!r} has dtype object, which cannot be saved without pickle")
    atomic_write(npz_path, lambda stream: np.savez(stream, **{k: np.asarray(v) for k, v in arrays.items()}))
    atomic_write(json_path, lambda stream: stream.write(text))
    return json_path


def load_bundle(path, kind: str | None = None) -> tuple[dict, dict]:
    """Read path.json + path.npz; returns (meta, arrays). Checks format and kind."""
    json_path, npz_path = _paths(path)
    for file in (json_path, npz_path):
        if not file.exists():
            raise FileNotFoundError(f"expected {file} (saved by sketchrig_nb), but it does not exist")
    meta = json.loads(json_path.read_text())
    if meta.get("format") != FORMAT_VERSION:
        raise ValueError(f"{json_path} has format {meta.get('format')!r}; this version reads format {FORMAT_VERSION}")
    if kind is not None and meta.get("kind") != kind and not (kind == "rig" and meta.get("kind") in _RIG_KINDS):
        raise ValueError(f"{json_path} holds a {meta.get('kind')!r}, expected a {kind!r}")
    with np.load(npz_path, allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    missing = set(meta.get("arrays", [])) - set(arrays)
    if missing:
        raise ValueError(f"{npz_path} lacks arrays {sorted(missing)} that {json_path} lists")
    return meta, arrays


def _ensure_kinds_registered():
    # Importing the rig modules registers their kinds.
    from .rigs import blendshape  # noqa: F401
    try:
        from .rigs import sketch  # noqa: F401
    except ImportError:
        pass


def save_rig(path, rig) -> Path:
    """Save any registered rig; returns the JSON path."""
    _ensure_kinds_registered()
    kind = getattr(type(rig), "file_kind", None)
    if kind is None or not hasattr(rig, "to_state"):
        raise TypeError(f"{type(rig).__name__} cannot be saved: it is not a registered rig kind")
    meta, arrays = rig.to_state()
    return save_bundle(path, kind, meta, arrays)


def load_rig(path):
    """Load a rig saved by :func:`save_rig`."""
    _ensure_kinds_registered()
    meta, arrays = load_bundle(path, "rig")
    kind = meta["kind"]
    if kind not in _RIG_KINDS:
        raise ValueError(f"unknown rig kind {kind!r}; known kinds are {sorted(_RIG_KINDS)}")
    return _RIG_KINDS[kind].from_state(meta, arrays)


def curves_to_state(curves: dict) -> tuple[dict, dict]:
    """(meta, arrays) for a name -> SurfaceCurve mapping."""
    arrays, names = {}, []
    for index, (name, curve) in enumerate(curves.items()):
        if not isinstance(curve, SurfaceCurve):
            raise TypeError(f"curve {name!r} must be a SurfaceCurve, got {type(curve).__name__}")
        names.append(str(name))
        arrays[f"c{index}_corners"] = curve.corners
        arrays[f"c{index}_barycentric"] = curve.barycentric
        if curve.face_ids is not None:
            arrays[f"c{index}_faces"] = curve.face_ids
        if curve.stroke is not None:
            arrays[f"c{index}_stroke"] = curve.stroke
    return {"names": names}, arrays


def curves_from_state(meta: dict, arrays: dict) -> dict:
    result = {}
    for index, name in enumerate(meta["names"]):
        result[name] = SurfaceCurve(
            arrays[f"c{index}_corners"], arrays[f"c{index}_barycentric"],
            arrays.get(f"c{index}_faces"), arrays.get(f"c{index}_stroke"),
        )
    return result


def save_curves(path, curves) -> Path:
    """Save a name -> SurfaceCurve mapping (or a list, named "0", "1", ...)."""
    if not isinstance(curves, dict):
        curves = {str(i): curve for i, curve in enumerate(curves)}
    meta, arrays = curves_to_state(curves)
    return save_bundle(path, "curves", meta, arrays)


def load_curves(path) -> dict:
    """Load the mapping saved by :func:`save_curves`."""
    meta, arrays = load_bundle(path, "curves")
    return curves_from_state(meta, arrays)
