"""The articulation tool's second page: pose the deformers made so far, save, load and export them.

The posing is the Posing tab's own: a :class:`~.posing_tool.PosingTool`
over a copy of the rig being built (sliders and strokes, undo, live
preview), renewed each time the rig changes. The files are ours:

- **Save** writes a folder with the rig (``rig.json/.npz``, the exact
  deformers), the posing tool's curves and its session (the pose),
  all or nothing (:func:`~sketchrig_nb.io.folder.save_folder`);
- **Load** reads such a folder back (the rig must be on this mesh);
- **Export glTF** writes ``rig.glb`` beside them: one morph target per
  deformer, its full stroke (see :mod:`sketchrig_nb.gltf.export` for what a
  linear morph cannot show of a rotating deformer).
"""
from __future__ import annotations

from pathlib import Path

import ipywidgets as widgets
import numpy as np

from .._validation import InputError
from ..gltf import export_glb
from ..io.folder import FolderLock
from ..rigs.sketch import SketchRig
from .posing_tool import PosingTool

__all__ = ["RigPanel", "GLB_NAME"]

#: The glTF file Export writes into the folder.
GLB_NAME = "rig.glb"

HELP = ("<b>Pose the rig</b>: one slider per deformer, or draw a reference curve and a target as in the "
        "Posing tab. <b>Save</b> writes the rig and this pose into the folder (all or nothing); <b>Load</b> "
        "reads them back; <b>Export glTF</b> writes <code>rig.glb</code> there for other software "
        "(a linear morph per deformer: rotating ones cut their arcs as chords).")


def copy_rig(rig: SketchRig) -> SketchRig:
    """A new SketchRig over the same mesh and deformers (deformers are never edited in place)."""
    return SketchRig(rig.rest_vertices, rig.faces, rig.deformers)


class RigPanel(widgets.VBox):
    """A PosingTool over the rig being built, and its files.

    Parameters
    ----------
    rig : SketchRig
        The rig so far (copied: the panel poses a snapshot, :meth:`refresh` renews it).
    folder : str or Path
        Where Save, Load and Export go (editable on the page).
    on_loaded : callable
        ``on_loaded(rig)`` after a Load, with the SketchRig read.
    **posing : keyword arguments for PosingTool (camera, width, height, antialias)
    """

    def __init__(self, rig: SketchRig, folder, on_loaded, **posing):
        self._on_loaded = on_loaded
        self.posing = PosingTool(copy_rig(rig), live=True, **posing)
        self.folder = widgets.Text(value=str(folder), description="folder", layout=widgets.Layout(width="360px"),
                                   tooltip="Where Save, Load and Export glTF write and read")
        button = lambda text, tip, icon: widgets.Button(description=text, tooltip=tip, icon=icon,  # noqa: E731
                                                        layout=widgets.Layout(width="auto"))
        self.buttons = {
            "save": button("Save", "Write the rig and this pose into the folder (all or nothing)", "save"),
            "load": button("Load", "Read a saved rig and pose from the folder", "folder-open"),
            "export": button("Export glTF", f"Write {GLB_NAME} into the folder: one morph target per deformer",
                             "download"),
        }
        self.buttons["save"].on_click(lambda _: self._run(self.save))
        self.buttons["load"].on_click(lambda _: self._run(self.load))
        self.buttons["export"].on_click(lambda _: self._run(self.export))
        self.folder.observe(lambda change: self._enable(), names="value")
        help_line = widgets.HTML(f'<div style="color:#444;line-height:1.35">{HELP}</div>')
        files = widgets.HBox([self.folder, *self.buttons.values()], layout=widgets.Layout(flex_flow="row wrap"))
        super().__init__([help_line, files, self.posing])
        self._enable()

    @property
    def rig(self) -> SketchRig:
        return self.posing.rig

    def _run(self, action):
        with self.posing.guarded():
            action()

    def _enable(self):
        """Buttons only when they can act: Save and Export with a deformer, Load with a saved folder."""
        has_rig = self.rig.n_params > 0
        self.buttons["save"].disabled = self.buttons["export"].disabled = not has_rig
        self.buttons["load"].disabled = not (Path(self.folder.value) / "session.json").is_file()

    def refresh(self, rig: SketchRig, renamed: dict | None = None) -> None:
        """Pose a copy of ``rig`` now; values of deformers that remain (or were ``renamed``, old -> new) stay."""
        old = {(renamed or {}).get(name, name): value for name, value in zip(self.rig.names, self.posing.x)}
        rig = copy_rig(rig)
        self.posing.set_rig(rig)
        x = np.clip([old.get(name, rest) for name, rest in zip(rig.names, rig.rest)], *rig.bounds.T)
        if rig.n_params and list(x) != list(self.posing.pose):
            self.posing.pose = [float(v) for v in x]
        self._enable()

    # ---------------------------------------------------------------- files
    def _path(self) -> Path:
        text = self.folder.value.strip()
        if not text:
            raise InputError("type a folder to save into first")
        return Path(text).expanduser()

    def save(self) -> Path:
        """Write the rig, the curves and the pose into the folder, all or nothing; returns the folder."""
        if self.rig.n_params == 0:
            raise InputError("there is nothing to save yet: add a deformer to the rig first")
        folder = self._path()
        if not folder.parent.is_dir():
            raise InputError(f"cannot save into {folder}: its parent folder {folder.parent} does not exist")
        lock = FolderLock(folder, what="rig folder")
        try:
            self.posing.save(folder)
        finally:
            lock.release()
        self._enable()
        self.posing.say(f"Saved {len(self.rig.names)} deformer(s) and the pose in {folder}.")
        return folder

    def load(self) -> SketchRig:
        """Read the rig and pose saved in the folder; the rig must be a SketchRig of this mesh."""
        folder = self._path()
        # The files Save wrote, read and checked as the Posing tool restores them (no tool is made).
        _, rig, session, _, _ = PosingTool._read_autosave(folder)
        if not isinstance(rig, SketchRig):
            raise InputError(f"{folder} holds a {type(rig).__name__}, not a sketched rig: open it in the "
                             "Posing tool instead")
        if rig.n_vertices != self.rig.n_vertices or not np.array_equal(rig.rest_vertices, self.rig.rest_vertices):
            raise InputError(f"the rig in {folder} was built on another mesh ({rig.n_vertices} vertices): "
                             "load it in a tool over that mesh")
        pose = session["pose"]
        self._on_loaded(rig)          # the tool takes the rig and calls refresh
        self.posing.pose = [float(v) for v in pose]
        self.posing.say(f"Loaded {len(rig.names)} deformer(s) and their pose from {folder}.")
        return rig

    def export(self) -> Path:
        """Write the rig as ``rig.glb`` in the folder (morph targets: the deformers' full strokes)."""
        folder = self._path()
        if not folder.parent.is_dir():
            raise InputError(f"cannot export into {folder}: its parent folder {folder.parent} does not exist")
        folder.mkdir(exist_ok=True)
        path = export_glb(folder / GLB_NAME, self.rig, name="face")
        gaps = self.rig.linear_gap()
        bent = [f"{name} by up to {gap:.2g}" for name, gap in zip(self.rig.names, gaps) if gap > 1e-6]
        note = (f" Its morph targets move on straight lines where the deformers turn on arcs: {', '.join(bent)} "
                "(world units). The exact rig is rig.json, written by Save.") if bent else ""
        self.posing.say(f"Exported {path}.{note}")
        return path
