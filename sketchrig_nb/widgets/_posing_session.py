"""PosingTool's files: the session an ``autosave`` folder holds, and restoring from it.

``rig.json/.npz`` (written when the rig changes), ``curves.json/.npz`` (the
reference, constraint and previous curves) and ``session.json`` (pose, undo
history, camera, counts), each written atomically, so a dead kernel loses
nothing a user made. ``session.json`` is written last and records the
sha256 of the two other JSON files (each of which names its arrays' hash),
so a restore knows whether a kill fell between the files of one save; it
then still restores (a user's curves are worth more than a consistent
undo history) and says so.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..camera import Camera
from ..io import FileFormatError, built_from, load_curves, load_rig, read_json_document, save_curves, save_rig
from ..io.atomic import _file_sha256
from ._tool import write_json

__all__ = ["PosingSession", "SESSION_FORMAT"]

SESSION_FORMAT = 1
#: The files of an autosave whose content session.json vouches for.
_PARTS = ("rig.json", "curves.json")


class PosingSession:
    """Mixin of :class:`PosingTool`: what it saves, and how it comes back."""

    def curves(self) -> dict:
        """The curves drawn, by name: ``reference``, ``constraint_i``, ``previous_i``."""
        named = {}
        if self.reference is not None:
            named["reference"] = self.reference
        named.update({f"constraint_{i}": c for i, c in enumerate(self.constraints)})
        named.update({f"previous_{i}": c for i, c in enumerate(self.previous_references)})
        return named

    def state(self) -> dict:
        """A JSON-ready summary of the tool (what the session file holds)."""
        return {
            "format": SESSION_FORMAT, "names": list(self.rig.names), "pose": list(self.pose),
            "history": [list(map(float, x)) for x, _ in self._history], "position": self._position,
            "camera": self.camera.to_dict(), "mode": self.mode, "counts": dict(self.counts),
            "energy": self.energy, "message": self.message, "error": self.error,
            "reference_used": self._reference_used,
            "target_stroke": None if self.target_stroke is None else np.asarray(self.target_stroke).tolist(),
            "target_points": None if self.target_points is None else np.asarray(self.target_points).tolist(),
            "pose_time": None if self.result is None else float(self.result.time),
            "pixel_error": None if self.result is None else float(self.result.pixel_error),
        }

    def save(self, folder, rig: bool = True) -> Path:
        """Write the rig, the curves and the session into ``folder`` (each file atomically)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        if rig:
            save_rig(folder / "rig", self.rig)
        save_curves(folder / "curves", self.curves())
        parts = {name: _file_sha256(folder / name) for name in _PARTS}
        write_json(folder / "session.json", {**self.state(), "parts": parts})
        return folder

    def _autosave(self, rig_changed: bool = False):
        if self.autosave is None or not getattr(self, "_ready", False):
            return
        try:
            self.save(self.autosave, rig=rig_changed)
        except OSError as error:
            self.error = f"autosave to {self.autosave} failed: {error}"

    @classmethod
    def from_autosave(cls, folder, **kwargs):
        """A tool restored from an autosave folder: rig, curves, pose, history and camera."""
        folder = Path(folder)
        rig = load_rig(folder / "rig")
        curves = load_curves(folder / "curves")
        session = read_json_document(folder / "session.json")
        missing = [key for key in ("camera", "history", "position", "pose") if key not in session]
        if missing:
            raise FileFormatError(f"{folder / 'session.json'} lacks {missing}: it is not a PosingTool autosave")
        with built_from(folder / "session", "PosingTool session"):
            camera = Camera.from_dict(session["camera"])
        kwargs.setdefault("camera", camera)
        kwargs.setdefault("autosave", folder)
        tool = cls(rig, **kwargs)
        tool._restore(session, curves)
        recorded = session.get("parts", {})
        if any(recorded.get(name) not in (None, _file_sha256(folder / name)) for name in _PARTS):
            tool.say("Restored from autosave, which was interrupted between two files: the curves or the rig "
                     "are newer than the pose and undo history. Check the pose before going on.")
        return tool

    def _restore(self, session, curves):
        self.reference = curves.get("reference")
        self.constraints = [curves[k] for k in sorted((k for k in curves if k.startswith("constraint_")),
                                                      key=lambda k: int(k.split("_")[1]))]
        self.previous_references = [curves[k] for k in sorted((k for k in curves if k.startswith("previous_")),
                                                              key=lambda k: int(k.split("_")[1]))]
        self._reference_used = bool(session.get("reference_used"))
        if session.get("target_points") is not None:
            self.target_points = np.array(session["target_points"], dtype=np.float64)
        self.counts.update(session.get("counts", {}))
        self._history = [(np.array(x, dtype=np.float64), "restored") for x in session["history"]]
        self._position = int(session["position"])
        self.pose = [float(v) for v in session["pose"]]
        self.viewport.flush()
        self._draw_curves()
        self.say("Restored from autosave.")
