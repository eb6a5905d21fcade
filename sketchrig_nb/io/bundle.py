"""A JSON description beside an ``.npz`` of arrays: saved atomically as a pair, read defensively."""
from __future__ import annotations

import json
import os
import zipfile
import zlib
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .._validation import InputTypeError
from ..rigs.registry import RIG_KINDS as _RIG_KINDS
from .atomic import (
    _fsync_directory,
    _lock,
    _paths,
    _remove_temporaries,
    _sha256,
    _staged,
    _write_temporary,
    file_sha256,
)
from .reading import (
    MAX_JSON_BYTES,
    FileFormatError,
    check_budget,
    describe_bytes,
    open_regular_file,
    parse_json,
    read_regular_file,
)

FORMAT_VERSION = 2
_READABLE_FORMATS = (1, 2)
#: Array dtype kinds our files hold: bool, signed and unsigned integers, floats.
_ARRAY_KINDS = "biuf"
#: Deflate cannot expand data by more than about 1032:1, so a larger ratio is a lie.
_MAX_DEFLATE_RATIO = 1032


def _check_savable(arrays: dict) -> dict:
    checked = {}
    for name, array in arrays.items():
        array = np.asarray(array)
        if array.dtype == object:
            raise InputTypeError(f"array {name!r} has dtype object, which cannot be saved without pickle")
        if array.dtype.kind not in _ARRAY_KINDS:
            raise InputTypeError(f"array {name!r} must hold numbers or booleans, got dtype {array.dtype}")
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
    if committed is not None and committed == file_sha256(staged):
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


def _read_json(path: Path) -> dict:
    """A JSON object from ``path`` (a regular file of at most MAX_JSON_BYTES); FileFormatError for anything else."""
    document = parse_json(read_regular_file(path, MAX_JSON_BYTES, "a JSON file"), path)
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


def _check_header(archive, info, file_size: int, path: Path) -> int:
    """Compare an npy member's declared shape and dtype with the bytes the archive holds for it.

    Returns
    -------
    int
        The bytes its array takes once decompressed.
    """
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
    return needed


def _read_npz(stream, path: Path) -> dict:
    """name -> array from an open ``.npz``; every header is checked before its array is allocated."""
    file_size = os.fstat(stream.fileno()).st_size
    if file_size == 0:
        raise FileFormatError(f"{path} is empty (0 bytes); the save that wrote it did not finish")
    try:
        with zipfile.ZipFile(stream) as archive:
            infos = archive.infolist()
            needed = sum(_check_header(archive, info, file_size, path) for info in infos)
            check_budget(needed, path, f"{len(infos)} arrays decompressed from {describe_bytes(file_size)}")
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
        with open_regular_file(npz_path, "an .npz file") as stream:
            return _read_npz(stream, npz_path)
    found = []
    # face.npz, then the staged file of a save killed after its commit, then face.npz again
    # in case a concurrent save finished its step 3 between the first two looks.
    for candidate in (npz_path, _staged(npz_path), npz_path):
        try:
            stream = open_regular_file(candidate, "an .npz file")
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
        with open_regular_file(npz_path, "an .npz file") as stream:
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
