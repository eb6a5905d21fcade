"""Input validation shared by every public function.

Each helper returns a clean, owned ``float64``/``int64`` copy of its input or
raises ``ValueError``/``TypeError`` with a sentence that names what was
expected and what arrived, so that callers never change anything on bad input.
"""
from __future__ import annotations

import numpy as np

__all__ = ["as_points", "as_stroke", "as_faces", "as_vector", "as_bounds", "as_index_array"]


def _as_float_array(value, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be an array of numbers, got {type(value).__name__}")
    try:
        array = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be an array of numbers, got {type(value).__name__}") from error
    return array


def _check_finite(array: np.ndarray, name: str) -> None:
    if not np.isfinite(array).all():
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise ValueError(f"{name} must be finite, got {bad} NaN or infinite value(s)")


def as_points(value, name: str = "points", dim: int = 3, min_count: int = 0) -> np.ndarray:
    """Validate an ``(n, dim)`` array of finite points and return a float64 copy."""
    array = _as_float_array(value, name)
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"{name} must be an (n, {dim}) array, got shape {array.shape}")
    if array.shape[0] < min_count:
        raise ValueError(f"{name} needs at least {min_count} points, got {array.shape[0]}")
    _check_finite(array, name)
    return array


def as_stroke(value, name: str = "stroke", min_count: int = 2) -> np.ndarray:
    """Validate a stroke: ``(n, 2)`` finite pixels (origin top-left, y down), n >= 2."""
    array = _as_float_array(value, name)
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"{name} must be (n, 2) pixels, got shape {array.shape}")
    if array.shape[0] < min_count:
        raise ValueError(
            f"{name} needs at least {min_count} points, got {array.shape[0]}: "
            "draw a line rather than a dot"
        )
    _check_finite(array, name)
    return array


def as_faces(value, vertex_count: int, name: str = "faces") -> np.ndarray:
    """Validate ``(f, 3)`` triangle indices into ``vertex_count`` vertices; int64 copy."""
    array = np.array(value, copy=True)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must be an (f, 3) array of triangle indices, got shape {array.shape}")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        if not np.all(np.mod(array, 1) == 0):
            raise TypeError(f"{name} must hold integer vertex indices, got dtype {array.dtype}")
    array = array.astype(np.int64)
    if array.size and (array.min() < 0 or array.max() >= vertex_count):
        raise ValueError(
            f"{name} index vertices 0..{vertex_count - 1}, got indices in "
            f"{array.min()}..{array.max()}"
        )
    return array


def as_vector(value, length: int | None = None, name: str = "x") -> np.ndarray:
    """Validate a finite 1-D float vector, optionally of a given length."""
    array = _as_float_array(value, name)
    if array.ndim != 1:
        raise ValueError(f"{name} must be a 1-D vector, got shape {array.shape}")
    if length is not None and array.shape[0] != length:
        raise ValueError(f"{name} must have length {length}, got {array.shape[0]}")
    _check_finite(array, name)
    return array


def as_bounds(value, length: int, name: str = "bounds") -> np.ndarray:
    """Validate ``(d, 2)`` bounds with ``lo <= hi`` per row."""
    array = _as_float_array(value, name)
    if array.shape != (length, 2):
        raise ValueError(f"{name} must be a ({length}, 2) array of (lo, hi), got shape {array.shape}")
    if np.any(np.isnan(array)):
        raise ValueError(f"{name} must not contain NaN")
    bad = np.flatnonzero(array[:, 0] > array[:, 1])
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{name} must have lo <= hi, got lo={array[i, 0]} > hi={array[i, 1]} for parameter {i}"
        )
    return array


def as_index_array(value, upper: int, name: str = "vertex_ids") -> np.ndarray:
    """Validate a 1-D array of indices in ``[0, upper)``; int64 copy."""
    array = np.array(value, copy=True)
    if array.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of indices, got shape {array.shape}")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        raise TypeError(f"{name} must hold integers, got dtype {array.dtype}")
    array = array.astype(np.int64)
    if array.size and (array.min() < 0 or array.max() >= upper):
        raise ValueError(f"{name} must lie in 0..{upper - 1}, got {array.min()}..{array.max()}")
    return array
