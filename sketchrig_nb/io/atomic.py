"""Writing files so that a kill at any instant leaves the old file or the new one: temporaries, fsync, rename."""
from __future__ import annotations

import hashlib
import os
import secrets
import threading
from pathlib import Path

__all__ = ["atomic_write", "file_sha256"]


def _paths(path) -> tuple[Path, Path]:
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    return stem.with_suffix(".json"), stem.with_suffix(".npz")


def _staged(npz_path: Path) -> Path:
    return npz_path.with_name(f".{npz_path.name}.staged")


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


def file_sha256(path: Path) -> str | None:
    """The sha256 (hex) of a file's bytes, or None when there is no such file."""
    try:
        with open(path, "rb") as stream:
            return _sha256(stream)
    except FileNotFoundError:
        return None
