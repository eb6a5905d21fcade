"""Rig kinds by file name: how :func:`sketchrig_nb.io.load_rig` finds the class that reads a saved rig."""
from __future__ import annotations

__all__ = ["RIG_KINDS", "register_rig"]

#: kind (the ``kind`` field of a saved rig's JSON) -> rig class.
RIG_KINDS: dict = {}


def register_rig(kind: str):
    """Class decorator: save and load instances of this rig class under ``kind``.

    The class provides ``to_state() -> (meta: dict, arrays: dict)`` and
    ``from_state(meta, arrays)``.
    """
    def decorate(cls):
        RIG_KINDS[kind] = cls
        cls.file_kind = kind
        return cls
    return decorate
