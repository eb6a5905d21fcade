"""What both tools' autosave folders share: one writer, saves all or nothing, and reading them back checked.

A folder holds ``rig.json/.npz`` and ``session.json`` (and, for the posing
tool, ``curves.json/.npz``). ``session.json`` is the commit of a save: it
records the sha256 of the other JSON files (each of which names its arrays'
hash), and the parts are staged until it is written
(:func:`~sketchrig_nb.io.folder.save_folder`), so a restore reads every
file of one save even after a SIGKILL. A folder has one writer: the tool
holds ``autosave.lock`` (:class:`~sketchrig_nb.io.folder.FolderLock`), and
a tool of another process on the same folder is refused in a sentence.
Files changed by hand between two saves are still noticed (``torn``).
"""
from __future__ import annotations

import threading
from pathlib import Path

from ..io import FileFormatError, load_rig, read_json_document
from ..io.atomic import file_sha256
from ..io.folder import FolderLock, held_here, save_folder, settle_folder
from ._session_fields import SessionFields
from ._tool import write_json

__all__ = ["AutosaveFolder"]


class AutosaveFolder:
    """Mixin of the tools: autosave on change, and the checked reading of a folder."""

    #: JSON files, besides session.json, whose content session.json vouches for.
    PARTS = ("rig.json",)
    #: Entries session.json must hold.
    REQUIRED = ("camera",)

    def _save_folder(self, folder: Path, parts: dict) -> None:
        """Write ``parts`` (JSON name -> ``write(stem)`` or None: unchanged) and session.json, as one save."""
        def commit(hashes):
            write_json(folder / "session.json", {**self.state(), "parts": hashes})

        save_folder(folder, parts, commit)

    def _claim_autosave(self, folder) -> None:
        """Set ``autosave`` and become the folder's one writer.

        Raises
        ------
        FolderInUseError
            When a tool of another process saves there (an InputError: its sentence says what to do).
        """
        self._folder_lock = None if folder is None else FolderLock(folder, on_lost=self._autosave_taken_over)
        self.autosave = None if folder is None else Path(folder)

    def _autosave_taken_over(self) -> None:
        """A newer tool in this process saves to our folder now: stop saving there, and say so."""
        folder, self.autosave = self.autosave, None
        self.say(f"Autosave to {folder} stopped: a newer tool in this kernel saves there now.")

    def close(self) -> None:
        """Close the tool's widgets and let another tool have its autosave folder."""
        lock = getattr(self, "_folder_lock", None)
        if lock is not None:
            lock.release()
        super().close()

    #: One autosave at a time. Changes come from two kernel threads under JupyterLab 4 and Notebook 7
    #: (a page's report on a subshell's, a stroke on the main one): a save that took its state first
    #: could write it after a newer save and leave the folder one change behind. Each save takes the
    #: state and writes it under this lock, so the last written holds the last change.
    _autosave_lock = threading.RLock()

    def _autosave(self, rig: bool = False):
        """Save into the autosave folder (the rig too when it changed or is not there yet)."""
        if self.autosave is None or not getattr(self, "_ready", False):
            return
        try:
            with self._autosave_lock:
                self.save(self.autosave, rig=rig or not (Path(self.autosave) / "rig.json").exists())
        except OSError as error:
            self.error = f"autosave to {self.autosave} failed: {error}"

    @classmethod
    def _settle_as_writer(cls, folder: Path) -> None:
        """Finish a save a kill interrupted after its commit, as the folder's writer.

        A folder a tool of this process holds is settled as it is (a tool
        whose restore then fails keeps saving there); any other is locked for
        the while, so a tool of another process saving there is refused
        (FolderInUseError). The restored tool claims the folder when it is made.
        """
        if held_here(folder):
            settle_folder(folder, cls.PARTS)
            return
        lock = FolderLock(folder)
        try:
            settle_folder(folder, cls.PARTS)
        finally:
            lock.release()

    @classmethod
    def _read_autosave(cls, folder):
        """(folder, rig, checked session dict, camera, torn) of an autosave folder; torn: files of two saves.

        Raises
        ------
        FileFormatError
            When session.json lacks an entry, or a field is not of the kind
            and size the tool writes (:meth:`_checked_session`).
        FolderInUseError
            When a tool of another process saves there.
        """
        folder = Path(folder)
        if not (folder / "session.json").is_file():
            raise FileFormatError(f"{folder} holds no session.json: it is not a {cls.__name__} autosave folder")
        cls._settle_as_writer(folder)
        rig = load_rig(folder / "rig")
        source = folder / "session.json"
        session = read_json_document(source)
        missing = [key for key in cls.REQUIRED if key not in session]
        if missing:
            raise FileFormatError(f"{source} lacks {missing}: it is not a {cls.__name__} autosave")
        fields = SessionFields(session, source)
        camera = fields.camera()
        recorded = fields.parts()
        checked = cls._checked_session(fields, rig)
        torn = any(recorded.get(name) not in (None, file_sha256(folder / name)) for name in cls.PARTS)
        return folder, rig, checked, camera, torn

    @classmethod
    def _checked_session(cls, fields: SessionFields, rig) -> dict:
        """The session's fields a restore uses, each checked (see :mod:`._session_fields`)."""
        raise NotImplementedError
