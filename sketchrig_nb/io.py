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
from __future__ import annotations

import hashlib
import json
import os
import secrets
import threading
import zipfile
import zlib
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .surface import SurfaceCurve

__all__ = ["save_rig", "load_rig", "save_curves", "load_curves", "register_rig", "atomic_write",
           "FORMAT_VERSION", "save_bundle", "load_bundle", "FileFormatError", "read_json_document",
           "built_from"]

FORMAT_VERSION = 2
_READABLE_FORMATS = (1, 2)
#: Array dtype kinds our files hold: bool, signed and unsigned integers, floats.
_ARRAY_KINDS = "biuf"
#: Deflate cannot expand data by more than about 1032:1, so a larger ratio is a lie.
_MAX_DEFLATE_RATIO = 1032
_RIG_KINDS: dict = {}


class FileFormatError(ValueError):
    """A file that exists but does not hold what it should (corrupt, truncated, mixed)."""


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


def _staged(npz_path: Path) -> Path:
    return npz_path.with_name(f".{npz_path.name}.staged")


# ------------------------------------------------------------- writing
_LOCKS: dict = {}
_LOCKS_GUARD = threading.Lock()


def _lock(path: Path) -> threading.Lock:
    # Two threads saving one path would delete each other's temporaries in step 0.
    key = os.path.abspath(path)
    with _LOCKS_GUARD:
        return _LOCKS.setdefault(key, threading.Lock())


def _remove_temporaries(path: Path) -> None:
    """Delete ``.name.*.tmp`` beside ``path``: debris of saves killed part way."""
    if not path.parent.is_dir():
        return
    prefix = f".{path.name}."
    for entry in os.scandir(path.parent):
        if entry.name.startswith(prefix) and entry.name.endswith(".tmp"):
            try:
                os.unlink(entry.path)
            except FileNotFoundError:
                pass


def _fsync_directory(folder: Path) -> None:
    """Make renames in ``folder`` durable (a no-op where directories cannot be opened)."""
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


def _write_temporary(path: Path, write) -> Path:
    """Call ``write(stream)`` on a new ``.name.<random>.tmp`` beside ``path``, fsynced; returns its path.

    Created with ``os.open(..., 0o666)`` rather than ``mkstemp`` (0600) so that
    the kernel applies the process umask, as for any file the user makes.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    while True:
        temporary = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            handle = os.open(temporary, flags, 0o666)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(handle, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
    except BaseException:
        os.unlink(temporary)
        raise
    return temporary


def atomic_write(path, write) -> None:
    """Write one file atomically: ``write(stream)`` on a temporary, then rename it to ``path``.

    Temporaries left by earlier, killed writes of ``path`` are removed first.

    Parameters
    ----------
    path : str or Path
    write : callable
        ``write(binary_stream)`` writes the whole content.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _lock(path):
        _remove_temporaries(path)
        temporary = _write_temporary(path, write)
        try:
            os.replace(temporary, path)
        except BaseException:
            os.unlink(temporary)
            raise
        _fsync_directory(path.parent)


def _sha256(stream) -> str:
    digest = hashlib.sha256()
    for block in iter(lambda: stream.read(1 << 20), b""):
        digest.update(block)
    return digest.hexdigest()


def _file_sha256(path: Path) -> str | None:
    try:
        with open(path, "rb") as stream:
            return _sha256(stream)
    except FileNotFoundError:
        return None


def _check_savable(arrays: dict) -> dict:
    checked = {}
    for name, array in arrays.items():
        array = np.asarray(array)
        if array.dtype == object:
            raise TypeError(f"array {name!r} has dtype object, which cannot be saved without pickle")
        if array.dtype.kind not in _ARRAY_KINDS:
            raise TypeError(f"array {name!r} must hold numbers or booleans, got dtype {array.dtype}")
        checked[name] = array
    return checked


def _settle(json_path: Path, npz_path: Path) -> None:
    """Step 0 of the protocol: finish or discard what an interrupted save left."""
    _remove_temporaries(json_path)
    _remove_temporaries(npz_path)
    staged = _staged(npz_path)
    if not staged.exists():
        return
    try:
        committed = _read_json(json_path).get("npz_sha256")
    except (OSError, FileFormatError):
        committed = None
    if committed is not None and committed == _file_sha256(staged):
        os.replace(staged, npz_path)                 # that save had committed: finish its step 3
        _fsync_directory(npz_path.parent)
    else:
        os.unlink(staged)                            # that save never committed


def save_bundle(path, kind: str, meta: dict, arrays: dict) -> Path:
    """Write ``meta`` and ``arrays`` as ``path.json`` + ``path.npz``, atomically as a pair.

    Parameters
    ----------
    path : str or Path
        The stem (a ``.json`` or ``.npz`` suffix is dropped).
    kind : str
        What the files hold (``"animation"``, a rig kind, ...), checked on load.
    meta : dict
        JSON-ready settings.
    arrays : dict
        name -> ndarray of numbers or booleans.

    Returns
    -------
    Path
        The JSON file.

    Raises
    ------
    TypeError
        For an array of objects or strings (they would need pickle).
    """
    json_path, npz_path = _paths(path)
    arrays = _check_savable(arrays)
    document = {"format": FORMAT_VERSION, "kind": kind, **meta, "arrays": sorted(arrays)}
    json.dumps(document, allow_nan=False)          # refuse unsavable settings before touching the disk
    json_path.parent.mkdir(parents=True, exist_ok=True)
    with _lock(json_path):
        _settle(json_path, npz_path)
        staged = _staged_arrays(npz_path, arrays, document)                     # step 1
        try:
            text = json.dumps(document, indent=1, allow_nan=False).encode()
            temporary = _write_temporary(json_path, lambda stream: stream.write(text))
            os.replace(temporary, json_path)                                     # step 2: commit
        except BaseException:
            os.unlink(staged)
            raise
        _fsync_directory(json_path.parent)
        os.replace(staged, npz_path)                                             # step 3
        _fsync_directory(json_path.parent)
    return json_path


def _staged_arrays(npz_path: Path, arrays: dict, document: dict) -> Path:
    """Step 1: the arrays, complete and fsynced, at the staged name; their sha256 goes into ``document``."""
    temporary = _write_temporary(npz_path, lambda stream: np.savez(stream, **arrays))
    try:
        with open(temporary, "rb") as stream:
            document["npz_sha256"] = _sha256(stream)
        staged = _staged(npz_path)
        os.replace(temporary, staged)
    except BaseException:
        os.unlink(temporary)
        raise
    return staged


# ------------------------------------------------------------- reading
def _read_json(path: Path) -> dict:
    """A JSON object from ``path``; FileFormatError for anything else."""
    data = Path(path).read_bytes()
    try:
        document = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as error:
        raise FileFormatError(f"{path} is not UTF-8 text, so not a JSON file: {error}") from None
    except json.JSONDecodeError as error:
        raise FileFormatError(f"{path} is not valid JSON ({error}); it may be truncated") from None
    except RecursionError:
        raise FileFormatError(f"{path} nests JSON too deeply to be one of our files") from None
    if not isinstance(document, dict):
        raise FileFormatError(f"{path} must hold a JSON object {{...}}, got a {type(document).__name__}")
    return document


def read_json_document(path) -> dict:
    """Read a JSON object (e.g. a tool's ``session.json``) with clear errors.

    Raises
    ------
    FileNotFoundError
        When there is no such file.
    FileFormatError
        When it is not UTF-8 JSON holding an object.
    """
    return _read_json(Path(path))


def _check_header(archive, info, file_size: int, path: Path) -> None:
    """Compare an npy member's declared shape and dtype with the bytes the archive holds for it."""
    member = f"{path} member {info.filename!r}"
    if not info.filename.endswith(".npy"):
        raise FileFormatError(f"{member} is not an .npy array")
    if info.compress_size > file_size:
        raise FileFormatError(f"{member} declares {info.compress_size} bytes, more than the file's {file_size}")
    if info.compress_type == zipfile.ZIP_STORED and info.file_size != info.compress_size:
        raise FileFormatError(f"{member} declares inconsistent sizes; the file is corrupt")
    if info.file_size > _MAX_DEFLATE_RATIO * info.compress_size + 1024:
        raise FileFormatError(f"{member} declares {info.file_size} bytes from {info.compress_size}: not plausible")
    with archive.open(info) as stream:
        version = np.lib.format.read_magic(stream)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
        else:
            raise FileFormatError(f"{member} has npy version {version}; our files use 1.0 or 2.0")
        header_size = stream.tell()
    if dtype.hasobject or dtype.kind not in _ARRAY_KINDS:
        raise FileFormatError(f"{member} holds dtype {dtype}; our files hold only numbers and booleans")
    needed = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if needed != info.file_size - header_size:
        raise FileFormatError(f"{member} declares shape {shape} of {dtype} ({needed} bytes) but holds "
                              f"{info.file_size - header_size} bytes")


def _read_npz(stream, path: Path) -> dict:
    """name -> array from an open ``.npz``; every header is checked before its array is allocated."""
    file_size = os.fstat(stream.fileno()).st_size
    if file_size == 0:
        raise FileFormatError(f"{path} is empty (0 bytes); the save that wrote it did not finish")
    try:
        with zipfile.ZipFile(stream) as archive:
            infos = archive.infolist()
            for info in infos:
                _check_header(archive, info, file_size, path)
            arrays = {}
            for info in infos:
                with archive.open(info) as member:
                    arrays[info.filename[:-4]] = np.lib.format.read_array(member, allow_pickle=False)
    except FileFormatError:
        raise
    except (zipfile.BadZipFile, EOFError, zlib.error, ValueError, NotImplementedError, OSError) as error:
        raise FileFormatError(f"{path} is not a readable .npz archive ({type(error).__name__}: {error}); "
                              f"it may be truncated or corrupt") from None
    return arrays


def _matching_arrays(json_path: Path, npz_path: Path, wanted: str | None) -> dict:
    """The arrays of the ``.npz`` whose sha256 is ``wanted`` (face.npz, else the staged file)."""
    if wanted is None:                                   # format 1: no hash to check
        with open(npz_path, "rb") as stream:
            return _read_npz(stream, npz_path)
    found = []
    # face.npz, then the staged file of a save killed after its commit, then face.npz again
    # in case a concurrent save finished its step 3 between the first two looks.
    for candidate in (npz_path, _staged(npz_path), npz_path):
        try:
            stream = open(candidate, "rb")
        except FileNotFoundError:
            continue
        with stream:
            digest = _sha256(stream)
            if digest == wanted:
                stream.seek(0)
                return _read_npz(stream, candidate)
            found.append(digest)
    if not found:
        raise FileNotFoundError(f"expected {npz_path} (saved by sketchrig_nb), but it does not exist")
    _raise_if_corrupt(npz_path)              # a truncated file is better reported as that than as a mix
    raise FileFormatError(f"{npz_path} does not belong to {json_path}: its sha256 is {found[0][:12]}..., "
                          f"the JSON was saved with {wanted[:12]}...; the pair was mixed (one file copied or "
                          f"restored without the other), so restore both files of one save")


def _raise_if_corrupt(npz_path: Path) -> None:
    try:
        with open(npz_path, "rb") as stream:
            _read_npz(stream, npz_path)
    except FileNotFoundError:
        pass


def _check_meta(meta: dict, json_path: Path, kind: str | None) -> None:
    if meta.get("format") not in _READABLE_FORMATS:
        raise FileFormatError(f"{json_path} has format {meta.get('format')!r}; this version reads formats "
                              f"{list(_READABLE_FORMATS)}")
    if kind is not None and meta.get("kind") != kind and not (kind == "rig" and meta.get("kind") in _RIG_KINDS):
        raise FileFormatError(f"{json_path} holds a {meta.get('kind')!r}, expected a {kind!r}")
    listed = meta.get("arrays", [])
    if not isinstance(listed, list) or not all(isinstance(name, str) for name in listed):
        raise FileFormatError(f"{json_path}: 'arrays' must be a list of array names, got {listed!r:.80}")
    wanted = meta.get("npz_sha256")
    if meta["format"] >= 2 and not (isinstance(wanted, str) and len(wanted) == 64):
        raise FileFormatError(f"{json_path} lacks the sha256 of its .npz ('npz_sha256'), which format 2 has")


def load_bundle(path, kind: str | None = None) -> tuple[dict, dict]:
    """Read ``path.json`` + ``path.npz`` saved by :func:`save_bundle`.

    Parameters
    ----------
    path : str or Path
    kind : str, optional
        The kind expected (``"rig"`` accepts any registered rig kind).

    Returns
    -------
    meta : dict
    arrays : dict
        name -> ndarray.

    Raises
    ------
    FileNotFoundError
        When a file of the pair is missing.
    FileFormatError
        A ValueError: the files are corrupt, of another kind or format, or
        do not belong together.
    """
    json_path, npz_path = _paths(path)
    if not json_path.exists():
        raise FileNotFoundError(f"expected {json_path} (saved by sketchrig_nb), but it does not exist")
    meta = _read_json(json_path)
    _check_meta(meta, json_path, kind)
    arrays = _matching_arrays(json_path, npz_path, meta.get("npz_sha256") if meta["format"] >= 2 else None)
    missing = set(meta.get("arrays", [])) - set(arrays)
    if missing:
        raise FileFormatError(f"{npz_path} lacks arrays {sorted(missing)} that {json_path} lists")
    return meta, arrays


@contextmanager
def built_from(path, what: str):
    """Report errors while building an object from loaded ``(meta, arrays)`` as a FileFormatError.

    A missing entry (KeyError), an array of the wrong shape or dtype
    (ValueError, TypeError, IndexError from the constructors' checks): the
    file is at fault, so the error names it.

    Parameters
    ----------
    path : str or Path
        The stem or either file of the pair.
    what : str
        What was being built (``"blendshape rig"``), for the message.
    """
    json_path = _paths(path)[0]
    try:
        yield
    except FileFormatError:
        raise
    except KeyError as error:
        raise FileFormatError(f"{json_path} does not hold a valid {what}: the entry or array "
                              f"{error.args[0]!r} is missing") from error
    except (ValueError, TypeError, IndexError, AttributeError) as error:
        raise FileFormatError(f"{json_path} does not hold a valid {what}: {error}") from error


# ------------------------------------------------------------- rigs and curves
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
    """Load a rig saved by :func:`save_rig`.

    Raises
    ------
    FileNotFoundError, FileFormatError
        See :func:`load_bundle`; also an unknown kind or contents the rig
        class refuses.
    """
    _ensure_kinds_registered()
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
