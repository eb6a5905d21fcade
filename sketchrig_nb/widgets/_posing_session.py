"""PosingTool's files: the session an ``autosave`` folder holds, and restoring from it.

``rig.json/.npz`` (written when the rig changes), ``curves.json/.npz`` (the
reference, constraint and previous curves) and ``session.json`` (pose, undo
history, camera, counts), saved all or nothing (:func:`~sketchrig_nb.io.folder.save_folder`),
so a dead kernel loses nothing a user made and a kill leaves one save's
files. ``session.json`` is the commit and records the sha256 of the two
other JSON files (each of which names its arrays' hash), so a restore also
knows when files were changed outside a save (copied in by hand, or written
by a version that saved file by file); it then still restores (a user's
curves are worth more than a consistent undo history) and says so.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import load_curves, save_curves, save_rig
from ..posing.live import PoseHistory
from ._session import AutosaveFolder
from ._session_fields import SessionFields

__all__ = ["PosingSession", "SESSION_FORMAT"]

SESSION_FORMAT = 1

class PosingSession(AutosaveFolder):
    """Mixin of :class:`PosingTool`: what it saves, and how it comes back."""

    PARTS = ("rig.json", "curves.json")
    REQUIRED = ("camera", "history", "position", "pose")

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
            "history": [list(map(float, x)) for x in self._history.poses()], "position": self._history.position,
            "camera": self.camera.to_dict(), "mode": self.mode, "counts": dict(self.counts),
            "energy": self.energy, "message": self.message, "error": self.error,
            "reference_used": self._reference_used,
            "target_stroke": None if self.target_stroke is None else np.asarray(self.target_stroke).tolist(),
            "target_points": None if self.target_points is None else np.asarray(self.target_points).tolist(),
            "pose_time": None if self.result is None else float(self.result.time),
            "pixel_error": None if self.result is None else float(self.result.pixel_error),
            "reach": None if self.reach is None else {
                "beyond": self.reach.beyond, "at_limits": list(self.reach.at_limits),
                "missed": int(self.reach.missed.sum()), "samples": len(self.reach.missed)},
        }

    def save(self, folder, rig: bool = True) -> Path:
        """Write the rig, the curves and the session into ``folder``, all or nothing (:meth:`_save_folder`)."""
        folder = Path(folder)
        folder.parent.mkdir(parents=True, exist_ok=True)
        rig_state, curves = self.rig, self.curves()
        self._save_folder(folder, {"rig.json": (lambda stem: save_rig(stem, rig_state)) if rig else None,
                                   "curves.json": lambda stem: save_curves(stem, curves)})
        return folder

    @classmethod
    def from_autosave(cls, folder, **kwargs):
        """A tool restored from an autosave folder: rig, curves, pose, history and camera."""
        folder, rig, session, camera, torn = cls._read_autosave(folder)
        curves = load_curves(folder / "curves")
        kwargs.setdefault("camera", camera)
        kwargs.setdefault("autosave", folder)
        tool = cls(rig, **kwargs)
        tool._restore(session, curves)
        if torn:
            tool.say("Restored from autosave, which was interrupted between two files: the curves or the rig "
                     "are newer than the pose and undo history. Check the pose before going on.")
        return tool

    @classmethod
    def _checked_session(cls, fields: SessionFields, rig) -> dict:
        """pose, history, counts, strokes and status of a posing session, each checked against the rig."""
        from .posing_tool import MODES

        fields.format(SESSION_FORMAT)
        names = fields.names("names")
        if names and tuple(names) != tuple(rig.names):
            raise fields.fail("names", f"the {rig.n_params} shape names of the rig beside it", names)
        poses, position = fields.history(rig.n_params)
        counts = fields.mapping("counts", ("reference", "target", "constraint"))
        return {
            "pose": fields.vector("pose", rig.n_params), "history": poses, "position": position,
            "mode": fields.choice("mode", MODES, "reference"),
            "counts": {key: SessionFields(counts, f"{fields.source} counts").whole(key, 0, 10**9) for key in counts},
            "energy": fields.number("energy"), "message": fields.text("message"), "error": fields.text("error"),
            "reference_used": fields.flag("reference_used"),
            "target_stroke": fields.points("target_stroke", (2,)),
            "target_points": fields.points("target_points", (3,)),
            "pose_time": fields.number("pose_time", 0), "pixel_error": fields.number("pixel_error", 0),
        }

    def _restore(self, session, curves):
        self.reference = curves.get("reference")
        self.constraints = [curves[k] for k in sorted((k for k in curves if k.startswith("constraint_")),
                                                      key=lambda k: int(k.split("_")[1]))]
        self.previous_references = [curves[k] for k in sorted((k for k in curves if k.startswith("previous_")),
                                                              key=lambda k: int(k.split("_")[1]))]
        self._reference_used = session["reference_used"]
        if session["target_points"] is not None:
            self.target_points = session["target_points"]
        self.counts.update(session["counts"])
        self._history = PoseHistory.restore(session["history"], session["position"])
        self.pose = [float(v) for v in session["pose"]]
        self.viewport.flush()
        self._draw_curves()
        self.say("Restored from autosave.")
