"""Every field of a tool's ``session.json`` checked, sizes capped, before a restore uses any of it.

An autosave folder may have been edited by someone else, or come from
another machine: each field must be of the kind the tool wrote, within the
sizes below, or the restore stops with a :class:`FileFormatError` naming the
file, the field, what was expected and what is there.
"""
from __future__ import annotations

import numbers

import numpy as np

from .._validation import InputError
from ..camera import Camera
from ..io import FileFormatError
from ..posing.live import MAX_HISTORY

__all__ = ["MAX_HISTORY", "MAX_STROKE_POINTS", "MAX_CAMERA_PIXELS", "SessionFields"]

#: Most points of one stroke, lasso or curve a session file may hold.
MAX_STROKE_POINTS = 100_000
#: Largest camera width or height, in pixels, a session file may give.
MAX_CAMERA_PIXELS = 16_384
#: Longest status text kept from a session file.
_MAX_TEXT = 10_000
_CAMERA_FIELDS = ("position", "quaternion", "fov", "width", "height", "near", "far", "zoom", "target")


class SessionFields:
    """Checked reads of a session dict: each method returns a field's clean value or raises FileFormatError.

    Parameters
    ----------
    session : dict
        The parsed ``session.json``.
    source : Path
        The file, for the messages.
    """

    def __init__(self, session: dict, source):
        self.session, self.source = session, source

    def fail(self, key: str, expected: str, got=None) -> FileFormatError:
        """The error for field ``key``: what was expected and what is there."""
        shown = repr(got)
        shown = shown if len(shown) <= 60 else shown[:60] + "..."
        return FileFormatError(f"{self.source}: {key!r} must be {expected}, got {type(got).__name__} {shown}")

    def get(self, key: str, default=None):
        return self.session.get(key, default)

    def format(self, version: int) -> None:
        """The ``format`` field, when present, must be ``version``."""
        value = self.get("format", version)
        if value != version or isinstance(value, bool):
            raise self.fail("format", f"{version} (this version's session files)", value)

    def number(self, key: str, low=None, high=None, optional: bool = True):
        """A finite number within ``[low, high]``, or None when absent and ``optional``."""
        value = self.get(key)
        if value is None and optional:
            return None
        number = _real(value)
        good = number is not None and (low is None or number >= low) and (high is None or number <= high)
        if not good:
            raise self.fail(key, f"a finite number in [{low}, {high}]", value)
        return float(value)

    def whole(self, key: str, low: int, high: int) -> int:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise self.fail(key, f"a whole number in {low}..{high}", value)
        return value

    def flag(self, key: str) -> bool:
        value = self.get(key, False)
        if not isinstance(value, bool):
            raise self.fail(key, "true or false", value)
        return value

    def text(self, key: str, optional: bool = True):
        value = self.get(key)
        if value is None and optional:
            return None
        if not isinstance(value, str) or len(value) > _MAX_TEXT:
            raise self.fail(key, f"a text of at most {_MAX_TEXT} characters", value)
        return value

    def choice(self, key: str, options, default=None) -> str:
        value = self.get(key, default)
        if not isinstance(value, str) or value not in options:
            raise self.fail(key, f"one of {list(options)}", value)
        return value

    def names(self, key: str) -> list:
        value = self.get(key, [])
        if not isinstance(value, list) or not all(isinstance(name, str) for name in value):
            raise self.fail(key, "a list of names", value)
        return value

    def vector(self, key: str, length: int, value=None) -> np.ndarray:
        """``length`` finite numbers as float64 (``value`` instead of the field when given)."""
        value = self.get(key) if value is None else value
        array = _numeric(value, 1)
        if array is None or array.shape != (length,) or not np.isfinite(array).all():
            raise self.fail(key, f"a list of {length} finite numbers (one per shape of the rig)", value)
        return array

    def points(self, key: str, columns=(2,), container=None, optional: bool = True):
        """``(n, c)`` finite float64 with ``c`` in ``columns`` and ``n <= MAX_STROKE_POINTS``, or None."""
        value = (self.session if container is None else container).get(key)
        if value is None and optional:
            return None
        array = _numeric(value, 2)
        if array is None or array.shape[1] not in columns or len(array) > MAX_STROKE_POINTS \
                or not np.isfinite(array).all():
            raise self.fail(key, f"a list of at most {MAX_STROKE_POINTS} points of {' or '.join(map(str, columns))} "
                                 f"finite numbers", value)
        return array

    def mapping(self, key: str, keys, default=None) -> dict:
        """A JSON object whose keys are among ``keys`` ({} or ``default`` when absent)."""
        value = self.get(key, {} if default is None else default)
        if not isinstance(value, dict) or not set(value) <= set(keys):
            raise self.fail(key, f"an object with keys among {list(keys)}", value)
        return value

    def history(self, length: int) -> tuple:
        """(poses (n, length), position) of the undo history, n <= MAX_HISTORY."""
        rows = self.get("history")
        if not isinstance(rows, list) or not 1 <= len(rows) <= MAX_HISTORY:
            raise self.fail("history", f"a list of 1..{MAX_HISTORY} poses", rows)
        poses = [self.vector(f"history[{k}]", length, row) for k, row in enumerate(rows)]
        return poses, self.whole("position", 0, len(poses) - 1)

    def camera(self, key: str = "camera", value=None) -> Camera:
        """A Camera from its ``to_dict`` form, each entry checked by the Camera."""
        value = self.get(key) if value is None else value
        if not isinstance(value, dict) or not set(value) <= set(_CAMERA_FIELDS):
            raise self.fail(key, f"a camera: an object with keys among {list(_CAMERA_FIELDS)}", value)
        for side in ("width", "height"):
            size = _real(value.get(side, 1))
            if size is None or not 0 < size <= MAX_CAMERA_PIXELS:
                raise self.fail(f"{key}.{side}", f"a size in 1..{MAX_CAMERA_PIXELS} pixels", size)
        try:
            return Camera(**value)
        except (InputError, TypeError, ValueError) as error:
            raise FileFormatError(f"{self.source}: {key!r} does not hold a valid camera: {error}") from None

    def parts(self) -> dict:
        """``parts``: file name -> the sha256 session.json vouches for."""
        value = self.get("parts", {})
        good = isinstance(value, dict) and all(
            isinstance(k, str) and isinstance(v, str) and len(v) == 64 for k, v in value.items())
        if not good:
            raise self.fail("parts", "an object of file name -> sha256 (64 hex digits)", value)
        return value


def _numeric(value, ndim: int):
    """``value`` as a float64 array of ``ndim`` dimensions when it is lists of real numbers; else None."""
    if not isinstance(value, list):
        return None
    rows = value if ndim == 2 else [value]
    if not all(isinstance(row, list) and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in row)
               for row in rows):
        return None
    if ndim == 2 and (not rows or len({len(row) for row in rows}) != 1):
        return None if rows else np.zeros((0, 0))
    try:
        return np.array(value, dtype=np.float64)
    except OverflowError:                       # a JSON integer past float64
        return None


def _real(value):
    """``value`` as a finite float when it is a real number (not a bool); else None."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if np.isfinite(number) else None
