"""A folder of several saves written as one: all or nothing under SIGKILL, and one writer at a time.

An autosave folder holds parts (``rig.json/.npz``, ``curves.json/.npz``)
and a ``session.json`` that records the sha256 of each part's JSON (which
names its arrays' hash). :func:`save_folder` makes the whole folder change
at once:

1. each changed part is saved (itself atomically, :func:`save_bundle`)
   into the staging folder ``.next/``; the folder's parts are untouched;
2. ``session.json`` is written atomically with the staged parts' hashes:
   **the commit**;
3. the staged files are renamed into the folder (npz first, then JSON) and
   ``.next/`` is removed.

A kill before step 2 leaves the old folder whole (and a ``.next/`` that the
next save or restore discards); after it, :func:`settle_folder` finishes
step 3 for every staged part whose hash ``session.json`` records. So a
restore, which settles first, reads every part of one save.

:class:`FolderLock` gives a folder one writer: an exclusive ``flock`` on
``autosave.lock``, which holds the owner's pid. The kernel drops the lock
when its process dies however it dies, so a stale lock (a dead pid) is
taken over without any guess about pids.
"""
from __future__ import annotations

import json
import os
import shutil
import threading
import weakref
from pathlib import Path

from .._validation import InputError
from .atomic import _fsync_directory, file_sha256

try:
    import fcntl
except ImportError:                      # Windows: the pid in the file is checked instead
    fcntl = None

__all__ = ["FolderInUseError", "FolderLock", "held_here", "save_folder", "settle_folder", "STAGING", "LOCK_NAME"]

#: The staging folder of a save in progress, inside the folder saved.
STAGING = ".next"
#: The lock file a writer holds in its folder.
LOCK_NAME = "autosave.lock"


class FolderInUseError(InputError):
    """Another process writes to the folder (its lock is held)."""


# ------------------------------------------------------------------- all or nothing
def _move_in(staging: Path, folder: Path, name: str) -> None:
    """Rename a staged part (``name`` its JSON) into ``folder``: arrays first, the JSON last."""
    arrays = staging / f"{Path(name).stem}.npz"
    if arrays.exists():
        os.replace(arrays, folder / arrays.name)
    os.replace(staging / name, folder / name)


def _recorded_parts(session: Path) -> dict:
    try:
        recorded = json.loads(session.read_text()).get("parts", {})
    except (OSError, ValueError, AttributeError):
        return {}
    return recorded if isinstance(recorded, dict) else {}


def settle_folder(folder, parts, session: str = "session.json") -> bool:
    """Finish or discard a save that a kill interrupted (step 3, or nothing).

    Parameters
    ----------
    folder : str or Path
    parts : sequence of str
        The parts' JSON names (``"rig.json"``, ...).
    session : str
        The commit file, which records ``{"parts": {name: sha256}}``.

    Returns
    -------
    bool
        True when a committed save was finished.
    """
    folder = Path(folder)
    staging = folder / STAGING
    if not staging.is_dir():
        return False
    recorded = _recorded_parts(folder / session)
    finished = False
    for name in parts:
        staged = staging / name
        if staged.is_file() and recorded.get(name) == file_sha256(staged):
            _move_in(staging, folder, name)
            finished = True
    shutil.rmtree(staging, ignore_errors=True)
    _fsync_directory(folder)
    return finished


def save_folder(folder, parts: dict, commit) -> None:
    """Save several parts and their session file as one (module docstring).

    Parameters
    ----------
    folder : str or Path
        Made if missing (its parent must exist).
    parts : dict
        JSON name (``"rig.json"``) -> ``write(stem)`` that saves the part
        at ``stem`` (``stem.json`` + ``stem.npz``), or None to keep the
        folder's part as it is.
    commit : callable
        ``commit(hashes)`` writes the session file atomically;
        ``hashes`` maps each part's JSON name to its sha256.
    """
    folder = Path(folder)
    folder.mkdir(exist_ok=True)
    settle_folder(folder, list(parts))
    staging = folder / STAGING
    staging.mkdir()
    hashes = {}
    for name, write in parts.items():
        if write is None:
            hashes[name] = file_sha256(folder / name)
        else:
            write(staging / Path(name).stem)
            hashes[name] = file_sha256(staging / name)
    _fsync_directory(staging)
    commit(hashes)                                                    # step 2: the commit
    for name, write in parts.items():
        if write is not None:
            _move_in(staging, folder, name)                           # step 3
    shutil.rmtree(staging)
    _fsync_directory(folder)


# ------------------------------------------------------------------- one writer
_HELD: dict = {}                 # real path of a folder -> the FolderLock this process holds on it
_HELD_GUARD = threading.Lock()


def held_here(folder) -> bool:
    """Whether a :class:`FolderLock` of this process holds ``folder``."""
    with _HELD_GUARD:
        lock = _HELD.get(os.path.realpath(folder))
        return lock is not None and lock.held


class FolderLock:
    """The one writer of a folder: an exclusive lock on ``folder/autosave.lock`` holding our pid.

    Another process's lock is refused with :class:`FolderInUseError`; a
    lock whose process died is free (the kernel dropped it). Within one
    process the newest owner takes the folder over, and the previous one
    is told through its ``on_lost`` callback (a notebook cell run again
    makes a new tool over the same folder: it, not the old one, saves).

    Parameters
    ----------
    folder : str or Path
        Made if missing (its parent must exist).
    what : str
        What the folder is, for the message.
    on_lost : callable, optional
        Called with no argument when a newer owner in this process takes the folder.
    """

    def __init__(self, folder, what: str = "autosave folder", on_lost=None):
        self.folder = Path(folder)
        self.what = what
        if on_lost is None:
            self._on_lost = None
        elif hasattr(on_lost, "__self__"):            # a tool's method: the lock must not keep the tool alive
            self._on_lost = weakref.WeakMethod(on_lost)
        else:
            self._on_lost = lambda: on_lost
        self._handle = None
        self._acquire()

    @property
    def held(self) -> bool:
        return self._handle is not None

    def _acquire(self) -> None:
        self.folder.mkdir(exist_ok=True)
        key = os.path.realpath(self.folder)
        with _HELD_GUARD:
            previous = _HELD.get(key)
            if previous is not None and previous.held:
                self._handle, previous._handle = previous._handle, None      # taken over in this process
                previous._lost()
            else:
                self._handle = _lock_file(self.folder / LOCK_NAME, self.what, self.folder)
            _HELD[key] = self

    def _lost(self) -> None:
        callback = None if self._on_lost is None else self._on_lost()
        if callback is not None:
            callback()

    def release(self) -> None:
        """Let another writer have the folder (also done when this process ends)."""
        with _HELD_GUARD:
            if self._handle is None:
                return
            handle, self._handle = self._handle, None
            if _HELD.get(os.path.realpath(self.folder)) is self:
                del _HELD[os.path.realpath(self.folder)]
        _unlock_file(handle, self.folder / LOCK_NAME)


def _lock_file(path: Path, what, folder):
    """An open, exclusively locked ``path`` holding our pid; FolderInUseError when another process holds it."""
    handle = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        if fcntl is not None:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        elif _owner_alive(path):
            raise BlockingIOError
    except BlockingIOError:
        owner = _read_owner(handle)
        os.close(handle)
        raise FolderInUseError(
            f"the {what} {folder} is in use by another process ({owner}): only one tool may save there; "
            f"close that tool or its notebook's kernel, or give this one another folder") from None
    except BaseException:
        os.close(handle)
        raise
    os.ftruncate(handle, 0)
    os.pwrite(handle, f"{os.getpid()}\n".encode(), 0)
    return handle


def _read_owner(handle) -> str:
    text = os.pread(handle, 64, 0).decode("ascii", "replace").strip()
    return f"pid {text}" if text.isdigit() else "pid unknown"


def _owner_alive(path: Path) -> bool:
    """Without flock: whether the pid written in ``path`` is a live process other than us."""
    try:
        pid = int(path.read_text().strip() or 0)
        if pid in (0, os.getpid()):
            return False
        os.kill(pid, 0)
    except PermissionError:
        return True                      # alive, another user's
    except (ValueError, OSError):
        return False
    return True


def _unlock_file(handle, path: Path) -> None:
    try:
        os.ftruncate(handle, 0)
    except OSError:
        pass
    os.close(handle)                     # closing drops the flock
