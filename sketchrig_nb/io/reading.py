"""What every reader of a file from elsewhere shares: regular files only, inside their folder, within a budget.

Files from other tools (OBJ, glTF, an ICT-FaceKit folder) and our own files
that someone else may have edited are read through these helpers, so that

- nothing blocks on a FIFO or a device: a file is opened without blocking
  and refused unless it is a regular file (:func:`read_regular_file`);
- nothing is read from outside the folder a file names: a name that a file
  gives (an expression, a buffer URI) must stay in that folder
  (:func:`inside_folder`);
- nothing a file declares is allocated before it is checked against
  :data:`MAX_READ_BYTES` (:func:`check_budget`).
"""
from __future__ import annotations

import json
import os
import stat
from pathlib import Path

from .._validation import InputError

__all__ = ["FileFormatError", "MAX_READ_BYTES", "MAX_JSON_BYTES", "check_budget", "open_regular_file",
           "read_regular_file", "read_json_file", "parse_json", "inside_folder", "describe_bytes"]

class FileFormatError(InputError):
    """A file that exists but does not hold what it should (corrupt, truncated, mixed, too large).

    An :class:`~sketchrig_nb.InputError`: the file a person gave is at fault,
    so the tools show it as a sentence.
    """


#: Most bytes of arrays one file may make a reader allocate (decoded arrays, float64, each
#: shared accessor counted once per use). A reader's peak is a small multiple of it (copies while
#: stacking). ICT-FaceKit's 53 shapes take 34 MB; raise it, e.g.
#: ``sketchrig_nb.io.reading.MAX_READ_BYTES = 8 << 30``, for a larger rig on a larger machine.
MAX_READ_BYTES = 1 << 30
#: Largest JSON text a reader parses: parsed JSON takes up to about 16 bytes of memory per byte of text.
MAX_JSON_BYTES = MAX_READ_BYTES // 16


def describe_bytes(count: int) -> str:
    """``count`` bytes as a short figure: ``"11.3 GiB"``, ``"740 KiB"``."""
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if count >= size:
            return f"{count / size:.3g} {unit}"
    return f"{count} bytes"


def check_budget(count: int, source, what: str) -> None:
    """Refuse a read that would allocate more than :data:`MAX_READ_BYTES`.

    Parameters
    ----------
    count : int
        Bytes the file asks for (a Python int: no overflow).
    source : str or Path
        The file, for the message.
    what : str
        What the bytes are for, e.g. ``"20000 morph targets of 25300 vertices"``.

    Raises
    ------
    FileFormatError
        Past the budget, saying what the file asks for.
    """
    if count > MAX_READ_BYTES:
        raise FileFormatError(
            f"{source} asks for {describe_bytes(count)} ({what}), more than the {describe_bytes(MAX_READ_BYTES)} "
            f"a file may make sketchrig_nb allocate (sketchrig_nb.io.reading.MAX_READ_BYTES)")


def open_regular_file(path, what: str = "a file"):
    """``path`` open for binary reading, refused unless it is a regular file.

    The file is opened without blocking (a FIFO would otherwise wait for a
    writer forever) and checked on the open descriptor, so a file swapped
    after a check cannot slip through.

    Raises
    ------
    FileNotFoundError
        Nothing is there.
    FileFormatError
        A FIFO, device, folder or other non-regular file.
    """
    path = Path(path)
    try:
        handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise FileNotFoundError(f"expected {what} at {path}, found nothing there") from None
    except IsADirectoryError:
        raise FileFormatError(f"{path} is a folder, expected {what}") from None
    stream = os.fdopen(handle, "rb")
    if not stat.S_ISREG(os.fstat(handle).st_mode):
        stream.close()
        raise FileFormatError(f"{path} is not a regular file (a FIFO, device or socket), expected {what}; "
                              f"only regular files are read")
    return stream


def read_regular_file(path, limit: int | None = None, what: str = "a file") -> bytes:
    """The bytes of ``path``, refused unless it is a regular file of at most ``limit`` bytes.

    Parameters
    ----------
    path : str or Path
    limit : int, optional
        Largest size accepted; :data:`MAX_READ_BYTES` by default.
    what : str
        What the file should be, for the messages (``"an OBJ file"``).

    Raises
    ------
    FileNotFoundError
        Nothing is there.
    FileFormatError
        A FIFO, device, folder or other non-regular file (see
        :func:`open_regular_file`), or a file past ``limit``.
    """
    limit = MAX_READ_BYTES if limit is None else limit
    with open_regular_file(path, what) as stream:
        size = os.fstat(stream.fileno()).st_size
        data = stream.read(size + 1) if size <= limit else b""      # read(n) reserves n bytes: ask for the size
    if size > limit or len(data) > limit:
        raise FileFormatError(f"{path} holds {describe_bytes(max(size, len(data)))}, more than the "
                              f"{describe_bytes(limit)} read as {what} here")
    return data


def read_json_file(path, what: str = "a JSON file"):
    """The parsed JSON of a regular file of at most :data:`MAX_JSON_BYTES` (any JSON value).

    Raises
    ------
    FileNotFoundError, FileFormatError
        See :func:`read_regular_file`; text that is not UTF-8 JSON.
    """
    data = read_regular_file(path, MAX_JSON_BYTES, what)
    return parse_json(data, path)


def parse_json(data: bytes, source):
    """JSON from ``data``; FileFormatError naming ``source`` for anything that is not UTF-8 JSON."""
    try:
        return json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as error:
        raise FileFormatError(f"{source} is not UTF-8 text, so not a JSON file: {error}") from None
    except json.JSONDecodeError as error:
        raise FileFormatError(f"{source} is not valid JSON ({error}); it may be truncated") from None
    except RecursionError:
        raise FileFormatError(f"{source} nests JSON too deeply to be one of the files read here") from None


def inside_folder(folder, name: str, source, what: str) -> Path:
    """``folder / name``, refused unless it stays inside ``folder`` (symbolic links followed).

    Parameters
    ----------
    folder : Path
        The folder the file that gave ``name`` lives in.
    name : str
        A relative name a file gave (an expression, a buffer URI's path).
    source : str or Path
        The file that gave the name, for the message.
    what : str
        What the name is (``"expression 3"``).

    Raises
    ------
    FileFormatError
        For an absolute name, or one that leaves the folder (``..``, a link).
    """
    folder = Path(folder).resolve()
    if not isinstance(name, str) or not name or "\0" in name:
        raise FileFormatError(f"{source}: {what} must be a file name, got {name!r:.80}")
    if Path(name).is_absolute() or name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
        raise FileFormatError(f"{source}: {what} names {name!r:.80}, an absolute path; only names of files "
                              f"in {folder} are read")
    target = (folder / name).resolve()
    if not target.is_relative_to(folder):
        raise FileFormatError(f"{source}: {what} names {name!r:.80}, which is outside {folder}; only files "
                              f"in that folder are read")
    return target
