"""Wavefront OBJ reading that keeps the file's vertex order exactly, and refuses what it cannot read faithfully.

Unlike ``trimesh.load``, nothing is split at UV seams, so every expression
shape of a face keeps the neutral mesh's vertex order. Records are
whitespace-separated (spaces or tabs, LF or CRLF lines, ``\\`` continuing a
line); records other than ``v`` and ``f`` are skipped.
"""
from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from ..io import FileFormatError
from ..io.reading import MAX_READ_BYTES, read_regular_file

#: Largest OBJ file read: parsing takes up to about 8 bytes of memory per byte of text.
MAX_OBJ_BYTES = MAX_READ_BYTES // 8
#: Numbers a ``v`` record may hold: x y z, x y z w, or x y z r g b (a common extension).
_VERTEX_FIELDS = (3, 4, 6)
#: Bytes that never occur in text: NUL and the other controls but tab, LF, VT, FF and CR.
_NOT_TEXT = re.compile(rb"[\x00-\x08\x0e-\x1f\x7f]")
_WHITESPACE = bytes.maketrans(b"\t\v\f\r", b"    ")


def _records(data: bytes, keyword: bytes) -> list:
    """The text after ``keyword`` of every record that starts with it, in file order."""
    return re.findall(rb"^ *" + keyword + rb"(?= |$)([^\n]*)", data, re.M)


def _record_line(data: bytes, keyword: bytes, k: int) -> int:
    """The 1-based line of the ``k``-th (0-based) ``keyword`` record, for messages."""
    for index, match in enumerate(re.finditer(rb"^ *" + keyword + rb"(?= |$)", data, re.M)):
        if index == k:
            return data.count(b"\n", 0, match.start()) + 1
    return 0


def _field_counts(records: list) -> np.ndarray:
    """How many whitespace-separated fields each record holds, (n,) int64, without splitting in Python."""
    joined = b"\n".join(records) + b"\n"
    chars = np.frombuffer(joined, dtype=np.uint8)
    blank = (chars == ord(" ")) | (chars == ord("\n"))
    starts = ~blank & np.concatenate(([True], blank[:-1]))
    ends = np.flatnonzero(chars == ord("\n"))
    before = np.concatenate(([0], np.cumsum(starts, dtype=np.int64)))
    begins = np.concatenate(([0], ends[:-1] + 1))
    return before[ends] - before[begins]


def _numbers(records: list, counts: np.ndarray) -> np.ndarray | None:
    """Every field of ``records`` as float64, or None when one is not a number."""
    if not records:
        return np.zeros(0)
    with warnings.catch_warnings():
        # numpy warns (and stops) at text that is not a number; made an error, it is reported below.
        warnings.simplefilter("error", DeprecationWarning)
        try:
            flat = np.fromstring(b" ".join(records), sep=" ")       # C-speed text parsing
        except (ValueError, DeprecationWarning):
            return None
    return flat if flat.size == counts.sum() else None


def _first_bad_field(records: list, data: bytes, keyword: bytes, source, parse, noun="a number"):
    """The FileFormatError for the first field ``parse`` refuses (the slow path, taken only to report)."""
    for k, record in enumerate(records):
        for field in record.split():
            try:
                parse(field)
            except ValueError:
                line = _record_line(data, keyword, k)
                return FileFormatError(f"{source}: line {line} ({keyword.decode()} record {k + 1}) holds "
                                       f"{field[:40]!r}, which is not {noun}: {record.strip()[:80]!r}")
    return FileFormatError(f"{source}: a {keyword.decode()} record could not be read as numbers")


def _parse_vertices(data: bytes, source) -> np.ndarray:
    """``(n, 3)`` float64 from ``v x y z [w | r g b]`` records, each checked for its count and finiteness."""
    records = _records(data, b"v")
    if not records:
        raise FileFormatError(f"{source} holds no vertex records ('v x y z' lines), so it is not a mesh")
    counts = _field_counts(records)
    wrong = np.flatnonzero(~np.isin(counts, _VERTEX_FIELDS))
    if wrong.size:
        k = int(wrong[0])
        raise FileFormatError(f"{source}: line {_record_line(data, b'v', k)} (vertex record {k + 1}) must hold "
                              f"3 numbers (x y z, optionally w or r g b), got {counts[k]}: {records[k].strip()[:80]!r}")
    flat = _numbers(records, counts)
    if flat is None:
        raise _first_bad_field(records, data, b"v", source, float)
    starts = np.cumsum(counts) - counts
    vertices = flat[starts[:, None] + np.arange(3)]
    bad = np.flatnonzero(~np.isfinite(vertices).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise FileFormatError(f"{source}: line {_record_line(data, b'v', k)} (vertex record {k + 1}) holds a "
                              f"coordinate that is not finite: {records[k].strip()[:80]!r}; expected finite numbers")
    return vertices


def _face_corners(data: bytes, source) -> tuple:
    """(corner vertex numbers as written (c,) int64, corners per face (f,) int64, the face records)."""
    records = [re.sub(rb"/[^ ]*", b"", record) for record in _records(data, b"f")]   # i/t/n -> i
    counts = _field_counts(records)
    short = np.flatnonzero(counts < 3)
    if short.size:
        k = int(short[0])
        raise FileFormatError(f"{source}: line {_record_line(data, b'f', k)}: a face needs at least 3 corners, "
                              f"got {counts[k]}")
    flat = _numbers(records, counts)
    whole = flat is not None and bool(np.all((flat == np.round(flat)) & (np.abs(flat) < 2.0**53)))
    if not whole:
        raise _integer_error(records, data, source)
    corners = flat.astype(np.int64)
    if np.any(corners == 0):
        k = int(np.searchsorted(np.cumsum(counts), np.flatnonzero(corners == 0)[0], side="right"))
        raise FileFormatError(f"{source}: line {_record_line(data, b'f', k)}: a face corner is 0, but OBJ numbers "
                              f"vertices from 1 (or back from -1)")
    return corners, counts


def _integer_error(records: list, data: bytes, source) -> FileFormatError:
    error = _first_bad_field(records, data, b"f", source, int, "a whole number")
    return FileFormatError(f"{error} (face corners must be integer vertex indices)")


def _relative_base(data: bytes, counts: np.ndarray) -> np.ndarray:
    """For each face, how many vertices precede it in the file (negative indices count back from there)."""
    vertex_at = [m.start() for m in re.finditer(rb"^ *v(?= |$)", data, re.M)]
    face_at = [m.start() for m in re.finditer(rb"^ *f(?= |$)", data, re.M)]
    return np.searchsorted(np.asarray(vertex_at), np.asarray(face_at))[: len(counts)]


def _parse_faces(data: bytes, source) -> np.ndarray:
    """Triangles from ``f`` records, n-gons fan-triangulated, 0-based int64.

    Handles ``i``, ``i/t``, ``i//n`` and ``i/t/n`` corners and negative
    (relative) indices, which count back from the vertices read so far.
    """
    corners, sizes = _face_corners(data, source)
    if not sizes.size:
        return np.zeros((0, 3), dtype=np.int64)
    if np.any(corners < 0):
        base = np.repeat(_relative_base(data, sizes), sizes)
        corners = np.where(corners > 0, corners - 1, corners + base)
    else:
        corners = corners - 1
    starts = np.cumsum(sizes) - sizes
    # Fan (0, k, k+1), k = 1..n-2, keeps each polygon's winding and file order.
    per_polygon = sizes - 2
    first = np.repeat(starts, per_polygon)
    k = np.arange(per_polygon.sum()) - np.repeat(np.cumsum(per_polygon) - per_polygon, per_polygon) + 1
    return np.stack([corners[first], corners[first + k], corners[first + k + 1]], axis=1)


def _text(path: Path) -> bytes:
    """The file's bytes with whitespace made plain (tabs, CR, FF, VT to spaces; ``\\`` continuations joined)."""
    data = read_regular_file(path, MAX_OBJ_BYTES, "an OBJ file")
    if not data:
        raise FileFormatError(f"{path} is empty (0 bytes), expected a Wavefront OBJ mesh")
    bad = _NOT_TEXT.search(data)
    if bad:
        raise FileFormatError(f"{path} is not text (byte {bad.start()} is {data[bad.start()]:#04x}), "
                              f"so not a Wavefront OBJ file")
    return data.replace(b"\\\r\n", b" ").replace(b"\\\n", b" ").translate(_WHITESPACE)


def read_obj(path, faces: bool = True):
    """Read the ``v`` (and ``f``) records of a Wavefront OBJ file, in file order.

    Unlike ``trimesh.load``, vertices are never split at UV seams or merged,
    so every shape of a blend-shape set keeps the same vertex order.

    Parameters
    ----------
    path : str or Path
        The ``.obj`` file, a regular file of at most :data:`MAX_OBJ_BYTES`.
    faces : bool
        Also read the ``f`` records (triangulated). ``False`` is faster.

    Returns
    -------
    vertices : (V, 3) float64
        ``x y z`` of each ``v`` record (a ``w`` or a colour is dropped).
    faces : (F, 3) int64 or None
        0-based triangle indices, n-gons fan-triangulated; ``None`` when
        ``faces=False``.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    FileFormatError
        A ``ValueError``, naming the file and line: the file is empty, not
        text, not a regular file or too large; it holds no vertex; a record
        has the wrong count of fields, a field that is not a number or a
        coordinate that is not finite; a face indexes a missing vertex.
    """
    path = Path(path)
    data = _text(path)
    vertices = _parse_vertices(data, path)
    if not faces:
        return vertices, None
    triangles = _parse_faces(data, path)
    if triangles.size and (triangles.min() < 0 or triangles.max() >= len(vertices)):
        raise FileFormatError(
            f"{path}: faces index vertices {triangles.min() + 1}..{triangles.max() + 1} (1-based) "
            f"but the file has {len(vertices)} vertices"
        )
    return vertices, triangles
