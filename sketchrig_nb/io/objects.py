"""Saving and loading rigs (any registered kind) and named sets of surface curves."""
from __future__ import annotations

from pathlib import Path

# Importing rigs/ (its __init__ imports every rig module) registers every kind.
from ..rigs.registry import RIG_KINDS as _RIG_KINDS
from ..surface import SurfaceCurve
from .atomic import _paths
from .bundle import FileFormatError, built_from, load_bundle, save_bundle


def save_rig(path, rig) -> Path:
    """Save any registered rig; returns the JSON path."""
    kind = getattr(type(rig), "file_kind", None)
    if kind is None or not hasattr(rig, "to_state"):
        raise TypeError(f"{type(rig).__name__} cannot be saved: it is not a registered rig kind")
    meta, arrays = rig.to_state()
    return save_bundle(path, kind, meta, arrays)


def load_rig(path):
    """Load a rig saved by :func:`save_rig`.

    Raises
    ------
    FileNotFoundError, FileFormatError
        See :func:`load_bundle`; also an unknown kind or contents the rig
        class refuses.
    """
    meta, arrays = load_bundle(path, "rig")
    kind = meta["kind"]
    if kind not in _RIG_KINDS:
        raise FileFormatError(f"unknown rig kind {kind!r} in {_paths(path)[0]}; known kinds are {sorted(_RIG_KINDS)}")
    with built_from(path, f"{kind} rig"):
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
    """The name -> SurfaceCurve mapping :func:`curves_to_state` describes."""
    names = meta["names"]
    if not isinstance(names, list):
        raise TypeError(f"'names' must be a list of curve names, got {type(names).__name__}")
    result = {}
    for index, name in enumerate(names):
        result[str(name)] = SurfaceCurve(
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
    with built_from(path, "set of curves"):
        return curves_from_state(meta, arrays)
