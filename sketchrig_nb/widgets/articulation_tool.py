"""ArticulationTool: build a SketchRig by sketching (paper §3.2, Figure 4).

Each deformer takes the paper's four steps:

1. **General lasso** around the region that may move at all (V_g);
2. **Specific lasso** around the part that moves fully (V_s): the weights
   (1 on V_s, falling smoothly to 0 at the edge of V_g, :mod:`sketchrig_nb.weights`)
   tint the mesh from the skin tone (weight 0) to blue (weight 1), or in the
   paper's colours (white outside V_g, blue 1 to black 0), or not at all
   (``weight_display``); the camera is locked for these two steps, since
   both lassos select vertices in one image (and eq. 4 compares distances in it);
3. **Reference curve**: estimated from V_s (eq. 5) and shown in green. The
   tool stops here: *Use estimated curve* keeps it, or the next stroke is
   your own reference (the paper allows both);
4. **Target stroke** where the reference should go (blue): a preview of the
   deformer appears, with a slider for α, a choice of interpolation
   (auto / linear / rotation) and of a sphere to follow (eyelids); a target
   that folds the surface over at full strength is said, with what to do.

A line above the view always says what the next stroke will be.

"Add to rig" appends the deformer to :attr:`ArticulationTool.rig`, a
:class:`~sketchrig_nb.rigs.SketchRig` that :class:`PosingTool` poses like
any rig. The second page, *Pose & save*, is that PosingTool over the rig
so far (sliders and strokes), with Save, Load and Export glTF
(:mod:`._rig_panel`). The widget only routes strokes to :mod:`sketchrig_nb.articulation`.
"""
from __future__ import annotations

from pathlib import Path

import ipywidgets as widgets
import numpy as np
import traitlets

from .._validation import InputError
from ..articulation import (
    estimate_reference_curve,
    mesh_to_articulate,
    reference_from_stroke,
    select_general,
    select_specific,
    target_curve,
)
from ..camera import Camera, as_camera
from ..posing import backend
from ..render import light_weight_colors, region_colors, weight_colors
from ..rigs.constraints import check_spheres
from ..rigs.sketch import SketchDeformer, SketchRig
from ..surface import Surface
from ._articulation_session import ArticulationSession
from ._articulation_steps import (
    HELP,
    INTERPOLATIONS,
    LIGHT_TINT,
    MODES,
    NEXT_STROKE,
    OPEN_LASSO_PX,
    OPTION_TIPS,
    OPTIONS_HELP,
    WEIGHT_DISPLAYS,
)
from ._events import thin_points
from ._rig_panel import RigPanel
from ._tool import ToolBase
from .viewport import BASE_COLOR, COLORS, Overlay, Viewport, default_camera

__all__ = ["ArticulationTool"]


def _closed_note(lasso) -> str:
    """A sentence when a lasso (n, 2) pixels was drawn open: it is closed by the straight line back to its start."""
    lasso = np.asarray(lasso, dtype=np.float64)
    gap = float(np.linalg.norm(lasso[-1] - lasso[0]))
    if gap <= OPEN_LASSO_PX:
        return ""
    return (f"Your loop was open ({gap:.0f} px between its ends): it was closed with a straight line from its end "
            "back to its start (dashed). ")


class ArticulationTool(ArticulationSession, ToolBase):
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
        A folder the rig and the strokes drawn are written to, atomically,
        after every change (:meth:`from_autosave` restores them).
    spheres : dict of name -> (center (3,), radius), optional
        Surfaces a deformer may follow (the paper's eyeball sphere).
    candidates : (V,) bool or ids, optional
        Vertices a lasso may select (e.g. only the skin).
    folder : str or Path, optional
        Where the *Pose & save* page saves, loads and exports (``sketched_rig``
        in the current folder by default; editable on the page).

    Attributes
    ----------
    rig : SketchRig
        The deformers made so far.
    rig_panel : RigPanel
        The *Pose & save* page; ``rig_panel.posing`` is its PosingTool.
    mode : {"general", "specific", "reference", "target", "view"}
    alpha : float
        The preview's articulation value.
    interpolation : {"auto", "linear", "rotation"}
    sphere : str (``"none"`` or a key of ``spheres``)
    weight_display : {"light", "paper", "off"}
        How the mesh shows weights and regions: a light blue tint over the
        skin, the paper's colours (Figure 10), or not at all.
    estimated_reference : (n, 3) float or None
        The curve eq. 5 estimated from the specific region (world units).
    deformer_names : list of str
    revision : int
        Counts the changes.
    """

    mode = traitlets.Enum(MODES, default_value="general")
    alpha = traitlets.Float(1.0)
    interpolation = traitlets.Enum(INTERPOLATIONS, default_value="auto")
    sphere = traitlets.Unicode("none")
    weight_display = traitlets.Enum(WEIGHT_DISPLAYS, default_value="light")
    deformer_names = traitlets.List(traitlets.Unicode())
    revision = traitlets.Int(0)

    def __init__(self, mesh, camera: Camera | None = None, width: int = 640, height: int = 480, autosave=None,
                 spheres: dict | None = None, candidates=None, antialias: bool = True, folder=None, **kwargs):
        # Compile the posing kernels while the person sketches: the rig's first pose waits for nothing.
        backend.warm_up_in_background()
        vertices, faces, rig = mesh_to_articulate(mesh)
        self.rig = rig if rig is not None else SketchRig(vertices, faces)
        self.rest_vertices = self.rig.rest_vertices
        self.faces = self.rig.faces
        self.spheres = check_spheres(spheres)
        self.candidates = candidates
        self._claim_autosave(autosave)
        self.general = self.regions = None
        self.reference = self.target = self.preview = self.estimated_reference = None
        self._weights = None  # (weights (V,), selected (V,) bool) shown while a deformer is made
        self.lassos = {"general": None, "specific": None}
        self.strokes = {"reference": None, "target": None}
        self.step_cameras: dict = {}
        self._surface = Surface(self.rest_vertices, self.faces)  # the rest mesh never changes: build once
        self._ready = False
        camera = as_camera(camera) if camera is not None else default_camera(self.rest_vertices, width, height)
        self.viewport = Viewport(self.rest_vertices, self.faces, camera, width, height, antialias=antialias)
        self.viewport.on_error = self.fail
        self.viewport.on_stroke(self._on_stroke, "end")
        self.viewport.observe(lambda change: self._changed(), names="camera")
        self._build_status()
        self._build_controls()
        self.rig_panel = RigPanel(self.rig, Path("sketched_rig") if folder is None else folder, self._take_rig,
                                  camera=camera, width=width, height=height, antialias=antialias)
        super().__init__(children=self._layout(), **kwargs)
        for name in ("alpha", "weight_display"):
            traitlets.link((self.controls[name], "value"), (self, name))
        # Options and mode by hand, not link: a refused option or mode (a sphere the deformer
        # cannot follow, the locked camera) must snap its control back.
        # (_on_options shows the trait in its control.)
        for name in ("interpolation", "sphere"):
            self.controls[name].observe(lambda change, name=name: setattr(self, name, change["new"]), names="value")
        traitlets.dlink((self, "mode"), (self.controls["mode"], "value"))
        self.controls["mode"].observe(self._on_mode_button, names="value")
        self.deformer_names = list(self.rig.names)
        self._show_rig()
        self._show_help()
        self.say("Draw the general lasso around the region to articulate.")
        self.controls["list"].observe(lambda change: self._enable_controls(), names="value")
        self._enable_controls()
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
            style={"button_width": "104px"})  # "3 Reference" whole, in JupyterLab's font too
        wide_label = {"description_width": "initial"}
        c["interpolation"] = widgets.Dropdown(options=list(INTERPOLATIONS), description="interpolation",
                                              style=wide_label, layout=widgets.Layout(width="200px"),
                                              tooltip=OPTION_TIPS["interpolation"])
        c["sphere"] = widgets.Dropdown(options=["none", *self.spheres], description="follow sphere",
                                       style=wide_label, layout=widgets.Layout(width="220px"),
                                       tooltip=OPTION_TIPS["sphere"])
        c["weight_display"] = widgets.Dropdown(
            options=[("light", "light"), ("paper colours", "paper"), ("off", "off")], description="weights",
            style=wide_label, layout=widgets.Layout(width="190px"), tooltip=OPTION_TIPS["weight_display"])
        c["estimated"] = widgets.Button(description="Use estimated curve", icon="check", button_style="success",
                                        tooltip="Keep the green curve estimated from the selection and go to step 4",
                                        layout=widgets.Layout(width="auto"), disabled=True)
        c["alpha"] = widgets.FloatSlider(value=1.0, min=0.0, max=1.0, step=0.01, description="preview α",
                                         continuous_update=True, layout=widgets.Layout(width="300px"))
        c["name"] = widgets.Text(value=self._next_name(), description="name", layout=widgets.Layout(width="220px"))
        c["add"] = widgets.Button(description="Add to rig", icon="plus", disabled=True,
                                  tooltip="Append this deformer to the rig (once its target is drawn)")
        c["list"] = widgets.Select(options=list(self.rig.names), rows=6, description="deformers",
                                   layout=widgets.Layout(width="260px"))
        c["delete"] = widgets.Button(description="Delete", icon="trash", tooltip="Remove the selected deformer")
        c["rename_to"] = widgets.Text(placeholder="new name", layout=widgets.Layout(width="140px"))
        c["rename"] = widgets.Button(description="Rename", icon="pencil", tooltip="Rename the selected deformer")
        c["restart"] = widgets.Button(description="Start over", icon="undo",
                                      tooltip="Forget this deformer's lassos and curves")
        c["estimated"].on_click(lambda _: self._run(self.use_estimated_reference))
        c["add"].on_click(lambda _: self._run(self.add_to_rig))
        c["delete"].on_click(lambda _: self._run(self.delete, c["list"].value))
        c["rename"].on_click(lambda _: self._run(self.rename, c["list"].value, c["rename_to"].value))
        c["restart"].on_click(lambda _: self._run(self.start_over))
        self.controls = c
        self.next_stroke = widgets.HTML(layout=widgets.Layout(height="1.8em", margin="0 0 0 8px"))

    def _layout(self):
        c = self.controls
        toolbar = widgets.HBox([c["mode"], self.busy_indicator], layout=widgets.Layout(flex_flow="row wrap"))
        options = widgets.HBox([c["interpolation"], c["sphere"], c["weight_display"], c["alpha"]],
                               layout=widgets.Layout(flex_flow="row wrap"))
        options_help = widgets.HTML(f'<div style="color:#666;font-size:90%;line-height:1.3">{OPTIONS_HELP}</div>',
                                    layout=widgets.Layout(height="2.7em", overflow="hidden"))
        step = widgets.HBox([c["estimated"], self.next_stroke], layout=widgets.Layout(align_items="center"))
        side = widgets.VBox([c["name"], widgets.HBox([c["add"], c["restart"]]), c["list"],
                             widgets.HBox([c["delete"], c["rename_to"], c["rename"]])],
                            layout=widgets.Layout(width="360px"))
        body = widgets.HBox([self.viewport, side],
                            layout=widgets.Layout(align_items="flex-start", flex_flow="row wrap"))
        build = widgets.VBox([toolbar, options, options_help, self.help, step, body, self.status, self.output])
        self.pages = widgets.Tab(children=[build, self.rig_panel])
        for index, title in enumerate(("Build a deformer", "Pose & save")):
            self.pages.set_title(index, title)
        return [self.pages]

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
        # Between the two lassos the view must not move: both select vertices in one image.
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
        # An explicit line height: JupyterLab gives HTML widgets a 28 px one, which pushed
        # the second line out of the fixed-height help box.
        self.help.value = f'<div style="color:#444;line-height:1.35">{HELP[self.mode]}</div>'
        colour, text = NEXT_STROKE[self.mode]
        self.next_stroke.value = (f'<span style="color:#444">Next stroke: </span>'
                                  f'<b style="color:{colour}">{text}</b>')
        offered = self.mode == "reference" and self.estimated_reference is not None
        self.controls["estimated"].disabled = not offered
        # Hidden, not removed, when not on offer: the view below must not move under the pen.
        self.controls["estimated"].layout.visibility = "visible" if offered else "hidden"

    def _run(self, action, *args):
        with self.guarded():
            action(*args)

    def _changed(self, rig: bool = False):
        self._enable_controls()
        self._autosave(rig=rig)
        self.revision += 1

    def _enable_controls(self):
        """Buttons only when they can act; Add to rig highlighted once there is a deformer to add."""
        c, selected = self.controls, bool(self.controls["list"].value)
        c["add"].disabled = self.preview is None
        c["add"].button_style = "" if self.preview is None else "primary"
        c["restart"].disabled = self.general is None
        c["delete"].disabled = c["rename"].disabled = not selected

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
        lasso = thin_points(lasso)                     # a selection's cost grows with the lasso's length
        general = select_general(self._surface, self.camera, lasso, candidates=self.candidates)
        self._clear_steps()
        self.general, self.lassos["general"] = general, np.asarray(lasso, dtype=np.float64)
        self.step_cameras["lassos"] = self.camera
        mask = np.zeros(len(self.rest_vertices), dtype=bool)
        mask[general.vertex_ids] = True
        # Selected but not yet weighted: the middle of the weight scale.
        self._show_weights(mask * 0.5, mask)
        self._draw()
        self.say(f"{_closed_note(lasso)}General region: {len(general.vertex_ids)} vertices. Now the specific "
                 "lasso inside it (the camera stays locked).")
        self.mode = "specific"
        self._changed()

    def set_specific_lasso(self, lasso) -> None:
        """Step 2: select V_s, colour its weights (the smooth falloff) and estimate the reference curve (eq. 5)."""
        lasso = thin_points(lasso)
        if self.general is None:
            raise InputError("draw the general lasso first (step 1)")
        regions = select_specific(self.general, lasso, self.camera)
        reference = estimate_reference_curve(self.rest_vertices, regions)
        self.regions, self.lassos["specific"] = regions, np.asarray(lasso, dtype=np.float64)
        self.reference, self.strokes["reference"] = reference, None
        self.estimated_reference = reference
        self.target = self.preview = None
        mask = np.zeros(len(self.rest_vertices), dtype=bool)
        mask[regions.general] = True
        self._show_weights(regions.weights, mask)
        self.viewport.set_vertices(self.rest_vertices, flush=True)
        self._draw()
        self.say(f"{_closed_note(lasso)}Specific region: {len(regions.specific)} vertices. The green reference "
                 "curve was estimated: "
                 "keep it (Use estimated curve), or draw your own reference now.")
        # Step 3 is a choice, not a pass-through: the next stroke is a reference unless the estimate is kept.
        self.mode = "reference"
        self._show_help()
        self._changed()

    def use_estimated_reference(self) -> None:
        """Step 3: keep the curve estimated from V_s (eq. 5) as the reference, and go to step 4."""
        if self.estimated_reference is None:
            raise InputError("there is no estimated curve yet: draw the general, then the specific lasso")
        self.reference, self.strokes["reference"] = self.estimated_reference, None
        self.step_cameras.pop("reference", None)
        self.target = self.preview = None
        self.viewport.set_vertices(self.rest_vertices, flush=True)
        self._draw()
        self.say("Using the estimated reference curve. Now draw the target.")
        self.mode = "target"
        self._changed()

    def set_reference(self, stroke) -> None:
        """Step 3 (optional): a sketched reference curve instead of the estimated one."""
        if self.regions is None:
            raise InputError("select the regions first (general, then specific lasso)")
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
            raise InputError("select the regions first (general, then specific lasso)")
        target = target_curve(self.camera, self.reference, stroke)
        preview = self._deformer(target)
        self.target, self.strokes["target"], self.preview = target, np.asarray(stroke, dtype=np.float64), preview
        self.step_cameras["target"] = self.camera
        self._show_preview()
        self.say(f"Preview: {preview.method} interpolation, {len(preview.vertex_ids)} vertices move. "
                 f"{self._fold_note()}Adjust, then Add to rig.")
        self._changed()

    def _fold_note(self) -> str:
        """A sentence when the preview at full strength folds the surface over (SketchRig.folds), else ''."""
        folds = SketchRig(self.rest_vertices, self.faces, [self.preview]).folds(0)
        if folds.size == 0:
            return ""
        return (f"At full strength it folds the surface over in {folds.size} triangle(s): the motion is wider than "
                "the gap between your lassos there, so draw a wider general lasso or a shorter target. ")

    def _deformer(self, target) -> SketchDeformer:
        sphere = self.spheres.get(self.sphere) if self.sphere != "none" else None
        return SketchDeformer(self.rest_vertices, self.regions, self.reference, target, self.regions.camera,
                              interpolation=self.interpolation, sphere=sphere,
                              name=self.controls["name"].value or self._next_name())

    _reverting = False

    @traitlets.observe("interpolation", "sphere")
    def _on_options(self, change):
        self.controls[change["name"]].value = change["new"]
        if self.target is None or self._reverting:
            return
        with self.guarded():
            try:
                preview = self._deformer(self.target)
            except Exception:
                # A refused option must not stay chosen: "Add to rig" would add the last good
                # preview while the dropdown shows the option it lacks.
                self._reverting = True
                try:
                    setattr(self, change["name"], change["old"])
                finally:
                    self._reverting = False
                raise
            self.preview = preview
            self._show_preview()
            self.say(f"Preview: {self.preview.method} interpolation. {self._fold_note()}")
            self._changed()

    @traitlets.observe("alpha")
    def _on_alpha(self, change):
        if self.preview is not None:
            with self.guarded():
                self._show_preview(flush=False)

    @traitlets.observe("weight_display")
    def _on_weight_display(self, change):
        with self.guarded():
            if self._weights is not None:
                self._show_weights(*self._weights)
            else:
                self._show_rig(move=False)
        if self._ready:
            self._changed()

    def _show_weights(self, weights, selected):
        """Colour the mesh by one deformer's weights (V,) over its general region (V,) bool."""
        self._weights = (weights, selected)
        if self.weight_display == "paper":
            colours = weight_colors(weights, selected=selected)
        elif self.weight_display == "light":
            colours = light_weight_colors(np.where(selected, weights, 0.0), BASE_COLOR, LIGHT_TINT)
        else:
            colours = None
        self.viewport.set_colors(colours)

    def preview_vertices(self, alpha: float | None = None) -> np.ndarray:
        """The rest mesh with the previewed deformer at α (V, 3)."""
        if self.preview is None:
            raise InputError("there is no deformer to preview yet: draw the target stroke")
        alpha = self.alpha if alpha is None else float(alpha)
        return SketchRig(self.rest_vertices, self.faces, [self.preview]).deform(np.array([alpha]))

    def _show_preview(self, flush=True):
        self.viewport.set_vertices(self.preview_vertices(), flush=flush)
        self._draw()

    # ------------------------------------------------------------ the rig
    def add_to_rig(self) -> None:
        """Append the previewed deformer to the rig under the chosen name."""
        if self.preview is None:
            raise InputError("there is no deformer to add yet: draw the lassos and the target first")
        name = self.controls["name"].value.strip() or self._next_name()
        self.rig.add(self.preview, name)
        self.rig_panel.refresh(self.rig)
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
            raise InputError("choose a deformer in the list first")
        self.rig.remove(name)
        self.rig_panel.refresh(self.rig)
        self.deformer_names = list(self.rig.names)
        self._show_rig()
        self.say(f"Deleted {name!r}.")
        self._changed(rig=True)

    def rename(self, name, new_name) -> None:
        """Give a deformer a new, unique name."""
        if not name:
            raise InputError("choose a deformer in the list first")
        if not str(new_name).strip():
            raise InputError("type the new name first")
        self.rig.rename(name, str(new_name).strip())
        self.rig_panel.refresh(self.rig, renamed={name: str(new_name).strip()})
        self.deformer_names = list(self.rig.names)
        self.say(f"Renamed {name!r} to {new_name.strip()!r}.")
        self._changed(rig=True)

    def _take_rig(self, rig: SketchRig) -> None:
        """Make a loaded rig (of this mesh) the rig being built; the deformer in progress is forgotten."""
        self.rig = rig
        self._clear_steps()
        self.rig_panel.refresh(rig)
        self.deformer_names = list(rig.names)
        self.controls["name"].value = self._next_name()
        self._show_rig()
        self.say(f"Loaded a rig of {len(rig.names)} deformer(s): pose it on the next page, or draw the next "
                 "general lasso to add one.")
        self.mode = "general"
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
        self.estimated_reference = self._weights = None
        self.lassos = {"general": None, "specific": None}
        self.strokes = {"reference": None, "target": None}
        self.step_cameras = {}

    def _show_rig(self, move: bool = True):
        """The rest mesh coloured by deformer region (Figure 10), in the chosen weight display."""
        weights = self.rig.weights()
        if not weights or self.weight_display == "off":
            colours = None
        elif self.weight_display == "paper":
            colours = region_colors(weights)
        else:
            # Each region's hue over the skin, as strong as its weight: region_colors scales
            # the hue by the largest weight, so dividing by it gives the hue back.
            strongest = np.max(np.vstack(weights), axis=0)
            hues = region_colors(weights).astype(np.float64) / np.maximum(strongest, 1e-9)[:, None]
            tint = LIGHT_TINT * strongest[:, None]
            colours = np.round(np.asarray(BASE_COLOR) * (1 - tint) + np.clip(hues, 0, 255) * tint).astype(np.uint8)
        self.viewport.set_colors(colours)
        if move:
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
            raise InputError("the rig has no deformers yet: add one first")
        kwargs.setdefault("camera", self.camera)
        kwargs.setdefault("width", self.viewport.width)
        kwargs.setdefault("height", self.viewport.height)
        return PosingTool(self.rig, **kwargs)

    def _repr_mimebundle_(self, **kwargs):
        bundle = super()._repr_mimebundle_(**kwargs)
        bundle.update({k: v for k, v in self.viewport._repr_mimebundle_().items() if k == "image/png"})
        return bundle
