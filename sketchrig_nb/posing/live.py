"""Posing while the pen moves, and the pose history: the parts of an interactive posing session without widgets.

:func:`partial_reference` decides which part of the reference curve a
half-drawn target stands for; :class:`PoseHistory` is the undo stack.
:class:`sketchrig_nb.widgets.PosingTool` is a thin layer over these;
scripts and tests use them directly.
"""
from __future__ import annotations

import numpy as np

from .._validation import InputError
from ..curves import polyline_length
from ..surface import SurfaceCurve

__all__ = ["partial_reference", "PoseHistory", "MIN_PARTIAL_FRACTION"]

#: A partial target stroke stands for at least this fraction of the reference.
MIN_PARTIAL_FRACTION = 0.2


def partial_reference(curve: SurfaceCurve, pixels, partial) -> SurfaceCurve:
    """The part of the reference that a partial target stroke stands for (live posing, §3.1).

    A half-drawn target is half of the target: pairing it with the whole
    reference would squeeze the whole curve onto it and the face would
    lurch. So the stroke takes the reference's anchors from the end nearer
    its first point, as many as its length covers of the reference's length
    on screen (at least :data:`MIN_PARTIAL_FRACTION`, at most all).

    Parameters
    ----------
    curve : SurfaceCurve
        The reference curve.
    pixels : (n, 2) float
        The reference's anchors on screen at the pose the stroke started
        from, pixels, in the curve's order.
    partial : (m, 2) float
        The target stroke drawn so far, pixels (m >= 1).

    Returns
    -------
    SurfaceCurve
        ``curve`` itself when the stroke covers it all, else its first
        anchors from the end the stroke starts at (reversed if that is its
        end), at least 2.

    Raises
    ------
    ValueError
        When ``pixels`` is not one pixel per anchor or ``partial`` is empty.
    """
    pixels = np.asarray(pixels, dtype=np.float64)
    partial = np.asarray(partial, dtype=np.float64).reshape(-1, 2)
    if pixels.shape != (len(curve), 2):
        raise InputError(f"pixels must be ({len(curve)}, 2), one per anchor of the curve, got {pixels.shape}")
    if len(partial) == 0:
        raise InputError("the partial stroke is empty: give at least one pixel")
    if np.linalg.norm(partial[0] - pixels[-1]) < np.linalg.norm(partial[0] - pixels[0]):
        curve, pixels = curve.reversed(), pixels[::-1]
    fraction = np.clip(polyline_length(partial) / max(polyline_length(pixels), 1e-9), MIN_PARTIAL_FRACTION, 1.0)
    count = max(2, int(np.ceil(fraction * len(curve))))
    if count >= len(curve):
        return curve
    return SurfaceCurve(curve.corners[:count], curve.barycentric[:count])


#: Most poses a history keeps: past it, the oldest is forgotten (a session file holds at most this many).
MAX_HISTORY = 10_000


class PoseHistory:
    """Undo and redo over poses, each with the kind of change that made it.

    Consecutive changes of one kind that is a tuple (``("slider", k)``)
    merge into one step, so dragging a slider is undone at once. At most
    :data:`MAX_HISTORY` poses are kept; past it the oldest is forgotten.

    Parameters
    ----------
    start : (d,) float
        The first pose (kind ``"rest"`` unless given).
    kind : str
    """

    def __init__(self, start, kind="rest"):
        self._entries = [(self._as_pose(start, None), kind)]
        self.position = 0

    def _as_pose(self, x, size):
        x = np.array(x, dtype=np.float64)
        if x.ndim != 1 or (size is not None and x.shape != (size,)):
            raise InputError(f"a pose must be ({size if size is not None else 'd'},) floats, got shape {x.shape}")
        return x

    @property
    def current(self) -> np.ndarray:
        """The pose at the current position (a copy)."""
        return self._entries[self.position][0].copy()

    @property
    def can_undo(self) -> bool:
        return self.position > 0

    @property
    def can_redo(self) -> bool:
        return self.position < len(self._entries) - 1

    def __len__(self):
        return len(self._entries)

    def poses(self) -> list:
        """Every pose in the history, oldest first (copies)."""
        return [x.copy() for x, _ in self._entries]

    def record(self, x, kind) -> bool:
        """Make ``x`` the current pose, dropping the redo branch; False (nothing recorded) if it is the current one."""
        x = self._as_pose(x, len(self._entries[0][0]))
        top, top_kind = self._entries[self.position]
        if np.array_equal(x, top):
            return False
        del self._entries[self.position + 1:]
        if kind == top_kind and isinstance(kind, tuple) and self.position > 0:
            self._entries[self.position] = (x, kind)
        else:
            self._entries.append((x, kind))
            self.position += 1
            if len(self._entries) > MAX_HISTORY:
                del self._entries[0]
                self.position -= 1
        return True

    def undo(self) -> np.ndarray:
        """Step back; returns the pose now current. Raises ValueError when there is nothing to undo."""
        if not self.can_undo:
            raise InputError("nothing to undo")
        self.position -= 1
        return self.current

    def redo(self) -> np.ndarray:
        """Step forward; returns the pose now current. Raises ValueError when there is nothing to redo."""
        if not self.can_redo:
            raise InputError("nothing to redo")
        self.position += 1
        return self.current

    @classmethod
    def restore(cls, poses, position, kind="restored") -> PoseHistory:
        """A history of ``poses`` (sequence of (d,)) at ``position``, as a session file holds it."""
        poses = list(poses)
        if not poses or not 0 <= int(position) < len(poses):
            raise InputError(f"position must index the {len(poses)} poses, got {position}")
        history = cls(poses[0], kind)
        size = len(history._entries[0][0])
        history._entries = [(history._as_pose(x, size), kind) for x in poses]
        history.position = int(position)
        return history
