"""ArticulationTool's files: the rig and the deformer in progress an ``autosave`` folder holds.

``rig.json/.npz`` (the SketchRig so far) and ``session.json`` (the lassos,
strokes and cameras of the deformer being made, and the options), each
written atomically; a restore replays the steps in the views they were drawn
in, since the regions and curves depend on the view.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import save_rig
from ._articulation_steps import INTERPOLATIONS, MODES, WEIGHT_DISPLAYS
from ._session import AutosaveFolder
from ._session_fields import SessionFields

__all__ = ["ArticulationSession", "SESSION_FORMAT"]

SESSION_FORMAT = 1


class ArticulationSession(AutosaveFolder):
    """Mixin of :class:`ArticulationTool`: what it saves, and how it comes back."""

    REQUIRED = ("camera", "mode", "lassos", "strokes", "interpolation", "sphere")

    def state(self) -> dict:
        """A JSON-ready summary (what the session file holds)."""
        listed = lambda a: None if a is None else np.asarray(a).tolist()  # noqa: E731
        return {
            "format": SESSION_FORMAT, "mode": self.mode, "deformers": list(self.rig.names),
            "camera": self.camera.to_dict(), "interpolation": self.interpolation, "sphere": self.sphere,
            "alpha": self.alpha, "weight_display": self.weight_display,
            "estimated_reference": listed(self.estimated_reference),
            "lassos": {k: listed(v) for k, v in self.lassos.items()},
            "strokes": {k: listed(v) for k, v in self.strokes.items()},
            "reference": listed(self.reference), "target": listed(self.target),
            "step_cameras": {k: c.to_dict() for k, c in self.step_cameras.items()},
            "message": self.message, "error": self.error,
        }

    def save(self, folder, rig: bool = True) -> Path:
        """Write the rig and the session into ``folder``, all or nothing (:meth:`_save_folder`)."""
        folder = Path(folder)
        folder.parent.mkdir(parents=True, exist_ok=True)
        rig_state = self.rig
        self._save_folder(folder, {"rig.json": (lambda stem: save_rig(stem, rig_state)) if rig else None})
        return folder

    @classmethod
    def from_autosave(cls, folder, **kwargs):
        """A tool over the saved rig, in the saved view; the deformer in progress is replayed."""
        folder, rig, session, camera, torn = cls._read_autosave(folder)
        kwargs.setdefault("camera", camera)
        kwargs.setdefault("autosave", folder)
        tool = cls(rig, **kwargs)
        with tool.guarded():
            tool._replay(session)
        if torn:
            tool.say("Restored from autosave, which was interrupted between two files: the rig is newer than "
                     "the deformer in progress. Check it before going on.")
        return tool

    @classmethod
    def _checked_session(cls, fields: SessionFields, rig) -> dict:
        """The deformer in progress (lassos, strokes, the cameras they were drawn in) and options, checked."""
        fields.format(SESSION_FORMAT)
        lassos = fields.mapping("lassos", ("general", "specific"))
        strokes = fields.mapping("strokes", ("reference", "target"))
        cameras = fields.mapping("step_cameras", ("lassos", "reference", "target"))
        return {
            "mode": fields.choice("mode", MODES), "deformers": fields.names("deformers"),
            "interpolation": fields.choice("interpolation", INTERPOLATIONS), "sphere": fields.text("sphere", False),
            "alpha": fields.number("alpha", 0.0, 1.0), "weight_display": fields.choice("weight_display",
                                                                                         WEIGHT_DISPLAYS, "light"),
            "estimated_reference": fields.points("estimated_reference", (2, 3)),
            "lassos": {key: fields.points(key, (2,), lassos) for key in ("general", "specific")},
            "strokes": {key: fields.points(key, (2,), strokes) for key in ("reference", "target")},
            "reference": fields.points("reference", (2, 3)), "target": fields.points("target", (2, 3)),
            "step_cameras": {key: fields.camera(f"step_cameras.{key}", value) for key, value in cameras.items()},
            "message": fields.text("message"), "error": fields.text("error"),
        }

    def _replay(self, session):
        # Each step is replayed in the view it was drawn in: the regions and
        # curves depend on it.
        self.interpolation, self.sphere = session["interpolation"], session["sphere"]
        self.weight_display = session["weight_display"]     # sessions before it was saved: the default
        lassos, strokes = session["lassos"], session["strokes"]
        cameras = session["step_cameras"]
        final = self.camera
        steps = [(lassos["general"], self.set_general_lasso, "lassos"),
                 (lassos["specific"], self.set_specific_lasso, "lassos"),
                 (strokes["reference"], self.set_reference, "reference"),
                 (strokes["target"], self.set_target, "target")]
        for stroke, step, view in steps:
            if stroke is not None:
                self.viewport.set_camera(cameras.get(view, final))
                step(stroke)
        self.viewport.set_camera(final)
        if session["mode"] != "view":
            self.mode = session["mode"]
