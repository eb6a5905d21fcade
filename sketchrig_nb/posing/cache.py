"""What poses of the same curves can share, kept by the caller that poses them: :class:`PoseCache`.

A live drag poses the same curves from the same anchor many times, and a
video poses every frame of a chunk with the same rig, camera, curves and
anchor; only the target strokes change. What does not depend on them (the
problem's layout, the far-field hold) is then built once. The cache is an
object its caller owns and passes to :func:`~sketchrig_nb.posing.pose`
(``cache=``): the posing tool one per stroke (its live previews and the
final pose), a video one per chunk. Nothing
is kept between calls otherwise, and an entry holds the very objects it
was made from, so an id is never mistaken for another object's. The
values are the same numbers with or without it: results are identical.
"""
from __future__ import annotations

import numpy as np

__all__ = ["PoseCache"]


class PoseCache:
    """Layouts and far-field holds of poses of the same objects, the last ``size`` of each kind.

    Parameters
    ----------
    size : int
        How many entries of each kind are kept (the oldest goes first).
    """

    def __init__(self, size: int = 8):
        self.size = int(size)
        self._entries = {}

    def get(self, kind, objects, arrays, make):
        """``make()``, or what it gave before for the same ``objects`` (by identity) and ``arrays`` (by value)."""
        key = (kind, tuple(id(o) for o in objects), tuple(np.asarray(a).tobytes() for a in arrays))
        found = self._entries.get(key)
        if found is None or not all(a is b for a, b in zip(found[0], objects)):
            of_kind = [k for k in self._entries if k[0] == kind]
            if len(of_kind) >= self.size:
                del self._entries[of_kind[0]]
            found = self._entries[key] = (tuple(objects), make())
        return found[1]

    def __len__(self):
        return len(self._entries)
