"""Our files: a JSON description beside an ``.npz`` of arrays.

``save_rig("face")`` writes ``face.json`` (format version, kind, names and
every scalar setting, readable by a person) and ``face.npz`` (the arrays).
Nothing is pickled: arrays load with ``allow_pickle=False``. A round trip is
exact.

The save protocol
-----------------
The JSON is the commit point: it records the sha256 of the ``.npz`` bytes
it goes with (``npz_sha256``). A save of ``face`` runs, under a per-path lock:

0. *Settle* what an interrupted earlier save left: stale temporaries
   ``.face.json.*.tmp`` / ``.face.npz.*.tmp`` are deleted; a staged
   ``.face.npz.staged`` is renamed to ``face.npz`` when ``face.json``
   names its hash (that save had committed), else deleted.
1. Write the arrays to ``.face.npz.<random>.tmp``, fsync, hash it, and
   rename it to ``.face.npz.staged``. ``face.json`` and ``face.npz`` are
   still the old pair.
2. Write the JSON (with the new hash) to a temporary, fsync, and rename it
   over ``face.json``: **the commit**. From here the new save is the save.
3. Rename ``.face.npz.staged`` over ``face.npz``.

A kill before step 2's rename leaves the old pair untouched (plus debris
that step 0 of the next save removes). A kill between steps 2 and 3 leaves
the new JSON beside the old ``face.npz`` and the new arrays staged; a load
finds the arrays whose hash the JSON names (``face.npz`` first, then the
staged file), so it reads wholly the new save, and the next save finishes
step 3. Renames are atomic (``os.replace``), so no other instant exists.
A load whose JSON names a hash that neither file has refuses the pair
(:class:`FileFormatError`): the files were mixed, e.g. one copied or
restored without the other. One writer per path is assumed across
processes (a second process saving the same path at the same time may have
its temporaries removed by the first).

Files get the permissions the process umask gives (0644 under the usual
umask), like any file the user creates.

Format 1 files (written before the hash existed) still load, without the
pair check, which they cannot have; saving again writes format 2.

Reading is defensive: a truncated or empty ``.npz``, JSON that is not an
object, missing entries, arrays of the wrong kind, array headers that
declare more data than the file holds (which would otherwise allocate
gigabytes), all raise :class:`FileFormatError` naming the file.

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
