"""ArticulationTool: build a SketchRig by sketching (paper §3.2, Figure 4).

Each deformer takes the paper's four steps:

1. **General lasso** around the region that may move at all (V_g);
2. **Specific lasso** around the part that moves fully (V_s): the weights of
   eq. 4 colour the mesh, white outside V_g, blue (weight 1) to black (0);
   the camera is locked for these two steps, since eq. 4 compares distances
   in one image;
3. **Reference curve**: estimated from V_s (eq. 5) and shown in green;
   keep it, or sketch your own in Reference mode;
4. **Target stroke** where the reference should go (blue): a preview of the
   deformer appears, with a slider for α, a choice of interpolation
   (auto / linear / rotation) and of a sphere to follow (eyelids).

"Add to rig" appends the deformer to :attr:`ArticulationTool.rig`, a
:class:`~sketchrig_nb.rigs.SketchRig` that :class:`PosingTool` poses like
any rig. The widget only routes strokes to :mod:`sketchrig_nb.articulation`.
"""
from __future__ import annotations

from pathlib import Path

import ipywidgets as widgets
import numpy as np
import traitlets

from ..articulation import (
    estimate_reference_curve,
    reference_from_stroke,
    select_general,
    select_specific,
    target_curve,
)
from ..camera import Camera
from ..io import load_rig, read_json_document, save_rig
from ..render import region_colors, weight_colors
from ..rigs.base import Rig
from ..rigs.sketch import SketchDeformer, SketchRig
from ..surface import Surface
from ._tool import ToolBase, write_json
from .viewport import COLORS, Overlay, Viewport, default_camera

__all__ = ["ArticulationTool"]

MODES = ("general", "specific", "reference", "target", "view")
INTERPOLATIONS = ("auto", "linear", "rotation")
SESSION_FORMAT = 1

HELP = {
    "general": "<b>1. General lasso</b>: draw a loop around everything this deformer may move. "
               "<i>The camera is locked until the specific lasso is drawn.</i>",
    "specific": "<b>2. Specific lasso</b>: draw a loop inside the first one, around the part that moves fully. "
                "Colours show the weights: blue 1 to black 0, white unselected. <i>Camera locked.</i>",
    "reference": "<b>3. Reference curve</b>: the green curve was estimated from your selection; to use your own, "
                 "draw it along the feature. Then draw the target.",
    "target": "<b>4. Target</b>: draw where the green curve should go (from any view). Preview with the α slider, "
              "choose the interpolation, then <b>Add to rig</b>.",
    "view": "<b>View</b>: drag to orbit, scroll to zoom, right-drag to pan (not between the two lassos).",
}


def _mesh_of(mesh):
    """(rest vertices, faces, rig to extend or None) from a Rig, SketchRig or (vertices, faces)."""
    if isinstance(mesh, SketchRig):
        return mesh.rest_vertices, mesh.faces, mesh
    if isinstance(mesh, Rig):
        return mesh.rest_vertices, mesh.faces, None
    if isinstance(mesh, tuple) and len(mesh) == 2:
        return np.asarray(mesh[0], dtype=np.float64), np.asarray(mesh[1], dtype=np.int64), None
    vertices, faces = getattr(mesh, "vertices", None), getattr(mesh, "faces", None)
    if vertices is None or faces is None:
        raise TypeError(f"mesh must be a Rig, a SketchRig, a trimesh or a (vertices, faces) pair, "
                        f"got {type(mesh).__name__}")
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64), None


class ArticulationTool(ToolBase):
    """Sketch deformers onto a mesh and collect them in a SketchRig.

    Parameters
    ----------
    mesh : Rig, SketchRig or (vertices, faces)
        The mesh to articulate (a rig's rest mesh); a SketchRig is extended.
    camera : Camera, optional
        The initial view.
    width, height : int
        Viewport size in pixels.
    autosave : str or Path, optional
        A folder; after every change the rig (``rig.json/.npz``) and the
        session with the strokes drawn (``session.json``) are written there
        atomically. :meth:`from_autosave` restores them.
    spheres : dict of name -> (center (3,), radius), optional
        Surfaces a deformer may follow (the paper's eyeball sphere).
    candidates : (V,) bool or ids, optional
        Vertices a lasso may select (e.g. only the skin).

    Attributes
    ----------
    rig : SketchRig
        The deformers made so far.
    mode : {"general", "specific", "reference", "target", "view"}
    alpha : float
        The preview's articulation value.
    interpolation : {"auto", "linear", "rotation"}
    sphere : str
        ``"none"`` or a key of ``spheres``.
    deformer_names : list of str
    revision : int
        Incremented after every change.
    """

    mode = traitlets.Enum(MODES, default_value="general")
    alpha = traitlets.Float(1.0)
    interpolation = traitlets.Enum(INTERPOLATIONS, default_value="auto")
    sphere = traitlets.Unicode("none")
    deformer_names = traitlets.List(traitlets.Unicode())
    revision = traitlets.Int(0)

    def __init__(self, mesh, camera: Camera | None = None, width: int = 640, height: int = 480, autosave=None,
                 spheres: dict | None = None, candidates=None, antialias: bool = True, **kwargs):
        vertices, faces, rig = _mesh_of(mesh)
        self.rig = rig if rig is not None else SketchRig(vertices, faces)
        self.rest_vertices = self.rig.rest_vertices
        self.faces = self.rig.faces
        self.spheres = {str(k): (np.asarray(c, dtype=np.float64), float(r)) for k, (c, r) in (spheres or {}).items()}
        self.candidates = candidates
        self.autosave = None if autosave is None else Path(autosave)
        self.general = self.regions = None
        self.reference = self.target = self.preview = None
        self.lassos = {"general": None, "specific": None}
        self.strokes = {"reference": None, "target": None}
        self.step_cameras: dict = {}
        self._surface = Surface(self.rest_vertices, self.faces)  # the rest mesh never changes: build once
        self._ready = False
        camera = camera or default_camera(self.rest_vertices, width, height)
        self.viewport = Viewport(self.rest_vertices, self.faces, camera, width, height, antialias=antialias)
        self.viewport.on_error = self.fail
        self.viewport.on_stroke(self._on_stroke, "end")
        self.viewport.observe(lambda change: self._changed(), names="camera")
        self._build_status()
        self._build_controls()
        super().__init__(children=self._layout(), **kwargs)
        for name in ("alpha", "interpolation", "sphere"):
            traitlets.link((self.controls[name], "value"), (self, name))
        # Mode by hand, not link: a refused mode (the locked camera) must snap the buttons back.
        traitlets.dlink((self, "mode"), (self.controls["mode"], "value"))
        self.controls["mode"].observe(self._on_mode_button, names="value")
        self.deformer_names = list(self.rig.names)
        self._show_rig()
        self._show_help()
        self.say("Draw the general lasso around the region to articulate.")
        self._ready = True
        self._autosave(rig=True)

    # ----------------------------------------------------------- building
    def _build_controls(self):
        c = {}
        c["mode"] = widgets.ToggleButtons(
            options=[("1 General", "general"), ("2 Specific", "specific"), ("3 Reference", "reference"),
                     ("4 Target", "target"), ("View", "view")],
            tooltips=["Lasso the region that may move", "Lasso the part that moves fully",
                      "Sketch your own reference curve", "Sketch where the reference goes", "Move the camera"],
            style={"button_width": "84px"})
        wide_label = {"description_width": "initial"}
        c["interpolation"] = widgets.Dropdown(options=list(INTERPOLATIONS), description="interpolation",
                                              style=wide_label, layout=widgets.Layout(width="200px"))
        c["sphere"] = widgets.Dropdown(options=["none", *self.spheres], description="follow sphere",
                                       style=wide_label, layout=widgets.Layout(width="220px"))
        c["alpha"] = widgets.FloatSlider(value=1.0, min=0.0, max=1.0, step=0.01, description="preview α",
                                         continuous_update=True, layout=widgets.Layout(width="300px"))
        c["name"] = widgets.Text(value=self._next_name(), description="name", layout=widgets.Layout(width="220px"))
        c["add"] = widgets.Button(description="Add to rig", icon="plus", button_style="primary",
                                  tooltip="Append this deformer to the rig")
        c["list"] = widgets.Select(options=list(self.rig.names), rows=6, description="deformers",
                                   layout=widgets.Layout(width="260px"))
        c["delete"] = widgets.Button(description="Delete", icon="trash", tooltip="Remove the selected deformer")
        c["rename_to"] = widgets.Text(placeholder="new name", layout=widgets.Layout(width="140px"))
        c["rename"] = widgets.Button(description="Rename", icon="pencil", tooltip="Rename the selected deformer")
        c["restart"] = widgets.Button(description="Start over", icon="undo",
                                      tooltip="Forget this deformer's lassos and curves")
        c["add"].on_click(lambda _: self._run(self.add_to_rig))
        c["delete"].on_click(lambda _: self._run(self.delete, c["list"].value))
        c["rename"].on_click(lambda _: self._run(self.rename, c["list"].value, c["rename_to"].value))
        c["restart"].on_click(lambda _: self._run(self.start_over))
        self.controls = c

    def _layout(self):
        c = self.controls
        toolbar = widgets.HBox([c["mode"], self.busy_indicator], layout=widgets.Layout(flex_flow="row wrap"))
        options = widgets.HBox([c["interpolation"], c["sphere"], c["alpha"]],
                               layout=widgets.Layout(flex_flow="row wrap"))
        side = widgets.VBox([c["name"], widgets.HBox([c["add"], c["restart"]]), c["list"],
                             widgets.HBox([c["delete"], c["rename_to"], c["rename"]])],
                            layout=widgets.Layout(width="360px"))
        body = widgets.HBox([self.viewport, side],
                            layout=widgets.Layout(align_items="flex-start", flex_flow="row wrap"))
        return [toolbar, options, self.help, body, self.status, self.output]

    def _next_name(self) -> str:
        k = len(self.rig.names) + 1
        while f"deformer_{k}" in self.rig.names:
            k += 1
        return f"deformer_{k}"

    # -------------------------------------------------------------- state
    @property
    def camera(self) -> Camera:
        return self.viewport.camera

    @traitlets.validate("mode")
    def _validate_mode(self, proposal):
        # Between the two lassos the view must not move: eq. 4 compares distances in one image.
        if proposal["value"] == "view" and self.general is not None and self.regions is None:
            raise traitlets.TraitError("the camera is locked between the general and the specific lasso")
        return proposal["value"]

    def _on_mode_button(self, change):
        if change["new"] == self.mode:
            return
        try:
            self.mode = change["new"]
        except traitlets.TraitError as error:
            self.error = f"{error}: draw the specific lasso first (or Start over)"
            self.controls["mode"].value = self.mode

    @traitlets.observe("mode")
    def _on_mode(self, change):
        self.viewport.mode = "view" if change["new"] == "view" else "sketch"
        self.viewport.stroke_color = COLORS["lasso"] if change["new"] in ("general", "specific") else \
            COLORS.get(change["new"], COLORS["live"])
        self._show_help()
        if self._ready:
            self._changed()

    def _show_help(self):
        self.help.value = f'<div style="color:#444">{HELP[self.mode]}</div>'

    def _run(self, action, *args):
        with self.guarded():
            action(*args)

    def _changed(self, rig: bool = False):
        self._autosave(rig=rig)
        self.revision += 1

    # -------------------------------------------------------------- events
    def _on_stroke(self, stroke):
        with self.guarded():
            handler = {"general": self.set_general_lasso, "specific": self.set_specific_lasso,
                       "reference": self.set_reference, "target": self.set_target}[self.mode]
            handler(stroke)

    def stroke(self, points, mode: str | None = None) -> None:
        """Replay a stroke (n, 2) pixels as pointer events, optionally in another mode first."""
        if mode is not None:
            self.mode = mode
        self.viewport.drag(points)

    # --------------------------------------------------------------- steps
    def set_general_lasso(self, lasso) -> None:
        """Step 1: select V_g with a lasso (n, 2) pixels; restarts this deformer."""
        general = select_general((self.rest_vertices, self.faces), self.camera, lasso, candidates=self.candidates)
        self._clear_steps()
        self.general, self.lassos["general"] = general, np.asarray(lasso, dtype=np.float64)
        self.step_cameras["lassos"] = self.camera
        mask = np.zeros(len(self.rest_vertices), dtype=bool)
        mask[general.vertex_ids] = True
        # Selected but not yet weighted: a dark blue, the middle of the weight scale.
        self.viewport.set_colors(weight_colors(mask * 0.5, selected=mask))
        self._draw()
        self.say(f"General region: {len(general.vertex_ids)} vertices. Now the specific lasso inside it "
                 "(the camera stays locked).")
        self.mode = "specific"
        self._changed()

    def set_specific_lasso(self, lasso) -> None:
        """Step 2: select V_s, colour the weights of eq. 4 and estimate the reference curve (eq. 5)."""
        if self.general is None:
            raise ValueError("draw the general lasso first (step 1)")
        regions = select_specific(self.general, lasso, self.camera)
        reference = estimate_reference_curve(self.rest_vertices, regions)
        self.regions, self.lassos["specific"] = regions, np.asarray(lasso, dtype=np.float64)
        self.reference, self.strokes["reference"] = reference, None
        self.target = self.preview = None
        mask = np.zeros(len(self.rest_vertices), dtype=bool)
        mask[regions.general] = True
        self.viewport.set_colors(weight_colors(regions.weights, selected=mask))
        self.viewport.set_vertices(self.rest_vertices, flush=True)
        self._draw()
        self.say(f"Specific region: {len(regions.specific)} vertices. The green reference curve was estimated: "
                 "keep it and draw the target, or choose Reference to sketch your own.")
        self.mode = "target"
        self._changed()

    def set_reference(self, stroke) -> None:
        """Step 3 (optional): a sketched reference curve instead of the estimated one."""
        if self.regions is None:
            raise ValueError("select the regions first (general, then specific lasso)")
        reference = reference_from_stroke(self._surface, self.camera, stroke)
        self.reference, self.strokes["reference"] = reference, np.asarray(stroke, dtype=np.float64)
        self.step_cameras["reference"] = self.camera
        self.target = self.preview = None
        self.viewport.set_vertices(self.rest_vertices, flush=True)
        self._draw()
        self.say(f"Reference curve of {len(reference)} points. Now draw the target.")
        self.mode = "target"
        self._changed()

    def set_target(self, stroke) -> None:
        """Step 4: the target stroke completes a deformer, previewed at α."""
        if self.reference is None:
            raise ValueError("select the regions first (general, then specific lasso)")
        target = target_curve(self.camera, self.reference, stroke)
        preview = self._deformer(target)
        self.target, self.strokes["target"], self.preview = target, np.asarray(stroke, dtype=np.float64), preview
        self.step_cameras["target"] = self.camera
        self._show_preview()
        self.say(f"Preview: {preview.method} interpolation, {len(preview.vertex_ids)} vertices move. "
                 "Adjust, then Add to rig.")
        self._changed()

    def _deformer(self, target) -> SketchDeformer:
        sphere = self.spheres.get(self.sphere) if self.sphere != "none" else None
        return SketchDeformer(self.rest_vertices, self.regions, self.reference, target, self.regions.camera,
                              interpolation=self.interpolation, sphere=sphere,
                              name=self.controls["name"].value or self._next_name())

    @traitlets.observe("interpolation", "sphere")
    def _on_options(self, change):
        if self.target is None:
            return
        with self.guarded():
            self.preview = self._deformer(self.target)
            self._show_preview()
            self.say(f"Preview: {self.preview.method} interpolation.")
            self._changed()

    @traitlets.observe("alpha")
    def _on_alpha(self, change):
        if self.preview is not None:
            with self.guarded():
                self._show_preview(flush=False)

    def preview_vertices(self, alpha: float | None = None) -> np.ndarray:
        """The rest mesh with the previewed deformer at α (V, 3)."""
        if self.preview is None:
            raise ValueError("there is no deformer to preview yet: draw the target stroke")
        alpha = self.alpha if alpha is None else float(alpha)
        return SketchRig(self.rest_vertices, self.faces, [self.preview]).deform(np.array([alpha]))

    def _show_preview(self, flush=True):
        self.viewport.set_vertices(self.preview_vertices(), flush=flush)
        self._draw()

    # ------------------------------------------------------------ the rig
    def add_to_rig(self) -> None:
        """Append the previewed deformer to the rig under the chosen name."""
        if self.preview is None:
            raise ValueError("there is no deformer to add yet: draw the lassos and the target first")
        name = self.controls["name"].value.strip() or self._next_name()
        self.rig.add(self.preview, name)
        self._clear_steps()
        self.deformer_names = list(self.rig.names)
        self.controls["name"].value = self._next_name()
        self._show_rig()
        self.say(f"Added {name!r}: the rig has {len(self.rig.names)} deformer(s). Draw the next general lasso.")
        self.mode = "general"
        self._changed(rig=True)

    def delete(self, name) -> None:
        """Remove a deformer by name."""
        if not name:
            raise ValueError("choose a deformer in the list first")
        self.rig.remove(name)
        self.deformer_names = list(self.rig.names)
        self._show_rig()
        self.say(f"Deleted {name!r}.")
        self._changed(rig=True)

    def rename(self, name, new_name) -> None:
        """Give a deformer a new, unique name."""
        if not name:
            raise ValueError("choose a deformer in the list first")
        if not str(new_name).strip():
            raise ValueError("type the new name first")
        self.rig.rename(name, str(new_name).strip())
        self.deformer_names = list(self.rig.names)
        self.say(f"Renamed {name!r} to {new_name.strip()!r}.")
        self._changed(rig=True)

    @traitlets.observe("deformer_names")
    def _on_names(self, change):
        self.controls["list"].options = list(change["new"])

    def start_over(self) -> None:
        """Forget the current deformer's lassos and curves (the rig stays)."""
        self._clear_steps()
        self._show_rig()
        self.say("Draw the general lasso.")
        self.mode = "general"
        self._changed()

    def _clear_steps(self):
        self.general = self.regions = self.reference = self.target = self.preview = None
        self.lassos = {"general": None, "specific": None}
        self.strokes = {"reference": None, "target": None}
        self.step_cameras = {}

    def _show_rig(self):
        """The rest mesh coloured by deformer region (Figure 10), white where nothing moves."""
        weights = self.rig.weights()
        self.viewport.set_colors(region_colors(weights) if weights else None)
        self.viewport.set_vertices(self.rest_vertices, flush=True)
        self._draw()

    def _draw(self):
        overlays = [Overlay(lasso, COLORS["lasso"], 2.0, closed=True, dashed=True)
                    for lasso in self.lassos.values() if lasso is not None]
        if self.reference is not None:
            overlays.append(Overlay(self.reference, COLORS["reference"]))
        if self.target is not None:
            overlays.append(Overlay(self.target, COLORS["target"]))
        self.viewport.set_overlays("articulation", overlays)

    def posing_tool(self, **kwargs):
        """A :class:`PosingTool` for this rig in the current view (not displayed)."""
        from .posing_tool import PosingTool

        if not self.rig.names:
            raise ValueError("the rig has no deformers yet: add one first")
        kwargs.setdefault("camera", self.camera)
        kwargs.setdefault("width", self.viewport.width)
        kwargs.setdefault("height", self.viewport.height)
        return PosingTool(self.rig, **kwargs)

    # ---------------------------------------------------------- autosave
    def state(self) -> dict:
        """A JSON-ready summary (what the session file holds)."""
        listed = lambda a: None if a is None else np.asarray(a).tolist()  # noqa: E731
        return {
            "format": SESSION_FORMAT, "mode": self.mode, "deformers": list(self.rig.names),
            "camera": self.camera.to_dict(), "interpolation": self.interpolation, "sphere": self.sphere,
            "alpha": self.alpha, "lassos": {k: listed(v) for k, v in self.lassos.items()},
            "strokes": {k: listed(v) for k, v in self.strokes.items()},
            "reference": listed(self.reference), "target": listed(self.target),
            "step_cameras": {k: c.to_dict() for k, c in self.step_cameras.items()},
            "message": self.message, "error": self.error,
        }

    def save(self, folder, rig: bool = True) -> Path:
        """Write the rig and the session into ``folder`` (each file atomically)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        if rig:
            save_rig(folder / "rig", self.rig)
        write_json(folder / "session.json", self.state())
        return folder

    def _autosave(self, rig: bool = False):
        if self.autosave is None or not self._ready:
            return
        try:
            self.save(self.autosave, rig=rig or not (self.autosave / "rig.json").exists())
        except OSError as error:
            self.error = f"autosave to {self.autosave} failed: {error}"

    @classmethod
    def from_autosave(cls, folder, **kwargs) -> ArticulationTool:
        """A tool over the saved rig, in the saved view; the deformer in progress is replayed."""
        folder = Path(folder)
        rig = load_rig(folder / "rig")
        session = read_json_document(folder / "session.json")
        kwargs.setdefault("camera", Camera.from_dict(session["camera"]))
        kwargs.setdefault("autosave", folder)
        tool = cls(rig, **kwargs)
        with tool.guarded():
            tool._replay(session)
        return tool

    def _replay(self, session):
        # Each step is replayed in the view it was drawn in: the regions and
        # curves depend on it.
        self.interpolation, self.sphere = session["interpolation"], session["sphere"]
        lassos, strokes = session["lassos"], session["strokes"]
        cameras = {k: Camera.from_dict(v) for k, v in session.get("step_cameras", {}).items()}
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

    def _repr_mimebundle_(self, **kwargs):
        bundle = super()._repr_mimebundle_(**kwargs)
        bundle.update({k: v for k, v in self.viewport._repr_mimebundle_().items() if k == "image/png"})
        return bundle
