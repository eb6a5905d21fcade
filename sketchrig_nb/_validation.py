"""Input validation shared by every public function.

Each helper returns a clean, owned ``float64``/``int64`` copy of its input or
raises :class:`InputError` (a ``ValueError``) or :class:`InputTypeError` (an
``InputError`` and a ``TypeError``) with a sentence that names what was
expected and what arrived, so that callers never change anything on bad input.

Every check of what a caller passed raises one of these two, and nothing else
does: the notebook tools show an ``InputError`` as the user's mistake, in one
sentence, and let any other exception surface with its traceback as the bug
it is.
"""
from __future__ import annotations

import numbers

import numpy as np

__all__ = ["InputError", "InputTypeError", "as_points", "as_stroke", "as_strokes", "as_faces", "as_vector", "as_bounds",
           "as_landmark_ids",
           "as_index_array", "as_float_array", "as_pixels", "as_int_array", "as_number", "as_whole"]


class InputError(ValueError):
    """A caller passed bad input; the message says what was expected and what arrived.

    A ``ValueError``, so ``except ValueError`` keeps working; the widgets show
    it as a sentence without a traceback.
    """


class InputTypeError(InputError, TypeError):
    """A caller passed input of the wrong type (an :class:`InputError` and a ``TypeError``)."""


def as_float_array(value, name: str) -> np.ndarray:
    """A float64 copy of any array of numbers (shape and finiteness unchecked)."""
    if isinstance(value, (str, bytes)) or value is None:
        raise InputTypeError(f"{name} must be an array of numbers, got {type(value).__name__}")
    try:
        raw = np.asarray(value)
        if np.iscomplexobj(raw):    # a cast to float64 would silently drop the imaginary parts
            raise InputTypeError(f"{name} must hold real numbers, got complex values")
        array = np.array(raw, dtype=np.float64, copy=True)
    except (TypeError, ValueError, OverflowError) as error:
        if isinstance(error, InputTypeError):
            raise
        raise InputTypeError(f"{name} must be an array of numbers, got {_describe(value)}") from error
    return array


def _describe(value) -> str:
    """A short phrase for what arrived: the type, with shape and dtype for arrays."""
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    return type(value).__name__


def as_int_array(value, name: str) -> np.ndarray:
    """An int64 copy of an array of whole numbers; fractional, NaN, boolean or non-numeric input refused."""
    if isinstance(value, (str, bytes)) or value is None:
        raise InputTypeError(f"{name} must be an array of whole numbers, got {type(value).__name__}")
    try:
        array = np.array(value, copy=True)
    except (TypeError, ValueError, OverflowError) as error:
        raise InputTypeError(f"{name} must be an array of whole numbers, got {_describe(value)}") from error
    if array.size == 0:
        return array.astype(np.int64).reshape(array.shape)
    if array.dtype == bool or not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)):
        raise InputTypeError(f"{name} must hold whole numbers, got dtype {array.dtype}")
    if np.issubdtype(array.dtype, np.floating):
        with np.errstate(invalid="ignore"):          # mod of inf or NaN: refused just below
            whole = np.isfinite(array) & (np.mod(array, 1) == 0) & (np.abs(array) < 2.0**62)
        if not whole.all():
            bad = array[~whole].ravel()[0]
            raise InputTypeError(f"{name} must hold whole numbers, got {bad!r} (dtype {array.dtype})")
    elif array.dtype == np.uint64 and array.max() > np.iinfo(np.int64).max:
        raise InputError(f"{name} holds an index too large for int64: {array.max()}")
    return array.astype(np.int64)


def as_number(value, name: str, *, low: float | None = None, high: float | None = None,
              low_open: bool = False, high_open: bool = False, finite: bool = True) -> float:
    """Validate one real number, optionally within ``[low, high]`` (open ends on request).

    NaN is always refused, infinity unless ``finite=False``; booleans and
    strings are refused as the wrong type. Returns a Python ``float``.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InputTypeError(f"{name} must be a number, got {type(value).__name__} {value!r}"[:200])
    try:
        number = float(value)
    except OverflowError:
        raise InputError(f"{name} is too large for a float, got {value}") from None
    if np.isnan(number):
        raise InputError(f"{name} must be a number, got NaN")
    if finite and np.isinf(number):
        raise InputError(f"{name} must be finite, got {number}")
    below = low is not None and (number <= low if low_open else number < low)
    above = high is not None and (number >= high if high_open else number > high)
    if below or above:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        span = f"{left}{'-inf' if low is None else low}, {'inf' if high is None else high}{right}"
        raise InputError(f"{name} must lie in {span}, got {number}")
    return number


def as_whole(value, name: str, minimum: int | None = None, maximum: int | None = None) -> int:
    """Validate a whole number (an int, or a float such as 3.0) within ``[minimum, maximum]``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InputTypeError(f"{name} must be a whole number, got {type(value).__name__} {value!r}"[:200])
    if isinstance(value, numbers.Integral):
        whole = int(value)
    else:
        number = float(value)
        if not np.isfinite(number) or number != int(number):
            raise InputError(f"{name} must be a whole number, got {number}")
        whole = int(number)
    if (minimum is not None and whole < minimum) or (maximum is not None and whole > maximum):
        span = f"{'' if minimum is None else minimum}..{'' if maximum is None else maximum}"
        raise InputError(f"{name} must be a whole number in {span}, got {whole}")
    return whole


def _check_finite(array: np.ndarray, name: str) -> None:
    if not np.isfinite(array).all():
        bad = int(np.count_nonzero(~np.isfinite(array)))
        raise InputError(f"{name} must be finite, got {bad} NaN or infinite value(s)")


def as_points(value, name: str = "points", dim: int = 3, min_count: int = 0) -> np.ndarray:
    """Validate an ``(n, dim)`` array of finite points and return a float64 copy."""
    array = as_float_array(value, name)
    if array.ndim != 2 or array.shape[1] != dim:
        raise InputError(f"{name} must be an (n, {dim}) array, got shape {array.shape}")
    if array.shape[0] < min_count:
        raise InputError(f"{name} needs at least {min_count} points, got {array.shape[0]}")
    _check_finite(array, name)
    return array


#: Largest pixel coordinate a stroke may hold: a million pixels is far off any canvas, and
#: squared distances of larger values lose every digit of a sub-pixel fit.
MAX_PIXEL = 1e6


def as_pixels(value, name: str = "pixels", min_count: int = 0) -> np.ndarray:
    """Validate ``(n, 2)`` finite canvas pixels within ``MAX_PIXEL`` of the origin; float64 copy."""
    array = as_points(value, name, dim=2, min_count=min_count)
    if array.size and np.abs(array).max() > MAX_PIXEL:
        raise InputError(f"{name} must lie within {MAX_PIXEL:.0e} px of the canvas, got a coordinate of "
                         f"{np.abs(array).max():.3g} px")
    return array


def as_stroke(value, name: str = "stroke", min_count: int = 2) -> np.ndarray:
    """Validate a stroke: ``(n, 2)`` finite pixels (origin top-left, y down), n >= 2, |pixel| <= 1e6."""
    array = as_float_array(value, name)
    if array.ndim != 2 or array.shape[1] != 2:
        raise InputError(f"{name} must be (n, 2) pixels, got shape {array.shape}")
    if array.shape[0] < min_count:
        raise InputError(
            f"{name} needs at least {min_count} points, got {array.shape[0]}: "
            "draw a line rather than a dot"
        )
    # One test for the usual stroke (finite, within MAX_PIXEL: NaN fails every comparison); as_pixels
    # names what is wrong otherwise. Posing validates every stroke of every video frame.
    if (np.abs(array) <= MAX_PIXEL).all():
        return array
    return as_pixels(array, name)


def as_strokes(values, name: str = "stroke", indexed: bool = True) -> tuple:
    """Validate a sequence of strokes as :func:`as_stroke` does: a tuple of ``(n, 2)`` float64 copies.

    Strokes given as numeric arrays of one shape (a video frame's curves)
    are copied and checked together, in one array (rows of it are
    returned): posing validates every frame's strokes, and one check of
    all of them costs what one stroke's does. Any other input, or one that
    fails, is checked stroke by stroke, so the error names the stroke:
    ``name[i]`` (``name`` alone with ``indexed=False``).
    """
    values = list(values)
    if len(values) > 1 and all(isinstance(v, np.ndarray) and v.dtype.kind in "fiu" for v in values) \
            and len({v.shape for v in values}) == 1:
        stacked = np.array(values, dtype=np.float64)
        if stacked.ndim == 3 and stacked.shape[2] == 2 and stacked.shape[1] >= 2 \
                and (np.abs(stacked) <= MAX_PIXEL).all():
            return tuple(stacked)
    return tuple(as_stroke(v, f"{name}[{i}]" if indexed else name) for i, v in enumerate(values))


def as_faces(value, vertex_count: int, name: str = "faces") -> np.ndarray:
    """Validate ``(f, 3)`` triangle indices into ``vertex_count`` vertices; int64 copy."""
    array = as_int_array(value, name)
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{name} must be an (f, 3) array of triangle indices, got shape {array.shape}")
    if array.size and (array.min() < 0 or array.max() >= vertex_count):
        raise InputError(
            f"{name} index vertices 0..{vertex_count - 1}, got indices in "
            f"{array.min()}..{array.max()}"
        )
    return array


def as_vector(value, length: int | None = None, name: str = "x") -> np.ndarray:
    """Validate a finite 1-D float vector, optionally of a given length."""
    array = as_float_array(value, name)
    if array.ndim != 1:
        raise InputError(f"{name} must be a 1-D vector, got shape {array.shape}")
    if length is not None and array.shape[0] != length:
        raise InputError(f"{name} must have length {length}, got {array.shape[0]}")
    _check_finite(array, name)
    return array


def as_bounds(value, length: int, name: str = "bounds") -> np.ndarray:
    """Validate ``(d, 2)`` finite bounds with ``lo <= hi`` per row."""
    array = as_float_array(value, name)
    if array.shape != (length, 2):
        raise InputError(f"{name} must be a ({length}, 2) array of (lo, hi), got shape {array.shape}")
    if np.any(np.isnan(array)):
        raise InputError(f"{name} must not contain NaN")
    if np.any(np.isinf(array)):
        # Posing measures each parameter against its range (which parameters can move the
        # curves, the simplex's first steps, the finite-difference steps): an unbounded
        # parameter has none, so give a wide finite range instead.
        raise InputError(f"{name} must be finite (a wide range such as (-100, 100) rather than ±inf), "
                         f"got {array[np.isinf(array).any(axis=1)][0].tolist()}")
    bad = np.flatnonzero(array[:, 0] > array[:, 1])
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{name} must have lo <= hi, got lo={array[i, 0]} > hi={array[i, 1]} for parameter {i}"
        )
    return array


def as_index_array(value, upper: int, name: str = "vertex_ids") -> np.ndarray:
    """Validate a 1-D array of indices in ``[0, upper)``; int64 copy."""
    array = as_int_array(value, name)
    if array.ndim != 1:
        raise InputError(f"{name} must be a 1-D array of indices, got shape {array.shape}")
    if array.size and (array.min() < 0 or array.max() >= upper):
        raise InputError(f"{name} must lie in 0..{upper - 1}, got {array.min()}..{array.max()}")
    return array


def as_landmark_ids(value, vertex_count: int, name: str = "landmark_vertices") -> np.ndarray:
    """Validate 68 face-landmark vertex ids (the Multi-PIE markup), each a vertex in ``[0, vertex_count)``."""
    try:
        ids = as_index_array(value, vertex_count, name)
    except InputError as error:
        raise type(error)(f"{name} must be 68 vertex ids in 0..{vertex_count - 1}: {error}") from None
    if ids.shape != (68,):
        raise InputError(f"{name} must be 68 vertex ids in 0..{vertex_count - 1}, got shape {ids.shape}")
    return ids
