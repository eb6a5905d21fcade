"""What both tools' autosave folders share: writing the session after the rig, and reading it back checked.

A folder holds ``rig.json/.npz`` and ``session.json`` (and, for the posing
tool, ``curves.json/.npz``). ``session.json`` is written last and records
the sha256 of the other JSON files (each of which names its arrays' hash),
so a restore knows whether a kill fell between the files of one save.
"""
from __future__ import annotations

import threading
from pathlib import Path

from ..camera import Camera
from ..io import FileFormatError, built_from, load_rig, read_json_document
from ..io.atomic import file_sha256
from ._tool import write_json

__all__ = ["AutosaveFolder"]


class AutosaveFolder:
    """Mixin of the tools: autosave on change, and the checked reading of a folder."""

    #: JSON files, besides session.json, whose content session.json vouches for.
    PARTS = ("rig.json",)
    #: Entries session.json must hold.
    REQUIRED = ("camera",)

    def _write_session(self, folder: Path) -> None:
        parts = {name: file_sha256(folder / name) for name in self.PARTS}
        write_json(folder / "session.json", {**self.state(), "parts": parts})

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
    def _read_autosave(cls, folder):
        """(folder, rig, session dict, camera, torn) of an autosave folder; torn: files of two saves.

        Raises
        ------
        FileFormatError
            When session.json lacks an entry or holds a camera that cannot be.
        """
        folder = Path(folder)
        rig = load_rig(folder / "rig")
        session = read_json_document(folder / "session.json")
        missing = [key for key in cls.REQUIRED if key not in session]
        if missing:
            raise FileFormatError(f"{folder / 'session.json'} lacks {missing}: it is not a {cls.__name__} autosave")
        with built_from(folder / "session", f"{cls.__name__} session"):
            camera = Camera.from_dict(session["camera"])
        recorded = session.get("parts", {})
        torn = any(recorded.get(name) not in (None, file_sha256(folder / name)) for name in cls.PARTS)
        return folder, rig, session, camera, torn
