"""Our files: a JSON description beside an ``.npz`` of arrays.

``save_rig("face")`` writes ``face.json`` (format version, kind, names and
every scalar setting, readable by a person) and ``face.npz`` (the arrays).
Nothing is pickled: arrays load with ``allow_pickle=False``. A round trip is
exact.

A save is atomic as a pair: the JSON, written last, is the commit point and
records the sha256 of its ``.npz``, so a save killed at any instant leaves
the old pair or the new one, and a load refuses a pair whose halves come
from different saves (:class:`FileFormatError`). The steps, and why no
other instant exists, are on the site's *Files* page (``docs/files.md``).
Reading is defensive: truncated, mixed or oversized files raise
:class:`FileFormatError` naming the file. Format 1 files (before the hash)
still load. One writer per path is assumed across processes.

A rig class takes part by providing ``to_state() -> (meta: dict, arrays:
dict)`` and ``from_state(meta, arrays)`` and registering under a kind with
:func:`register_rig`.
"""
from ..rigs.registry import register_rig
from .atomic import atomic_write
from .bundle import FORMAT_VERSION, FileFormatError, built_from, load_bundle, read_json_document, save_bundle
from .objects import curves_from_state, curves_to_state, load_curves, load_rig, save_curves, save_rig

__all__ = ["save_rig", "load_rig", "save_curves", "load_curves", "register_rig", "atomic_write",
           "FORMAT_VERSION", "save_bundle", "load_bundle", "FileFormatError", "read_json_document",
           "built_from", "curves_to_state", "curves_from_state"]
