"""PosingTool: pose any rig by sketching a reference curve and a target stroke (paper §3.1).

Draw a reference curve on the face (green), then a target stroke where it
should go (blue): the face follows the pen while the target is being drawn
(a throttled stream of partial strokes, each solve warm-started from the
previous one and anchored at the pose the stroke started from) and is posed
properly when the pen lifts. Constraint curves
(orange) stay where they are. Every pose goes on an undo stack; one slider
per rig parameter shows the pose and sets it. Sliders away from the rest
pose are highlighted, listed above the panel (largest first) and, after a
sketched pose, moved to its top, so a moved shape is never out of sight in
the scroll box.

The tool holds no maths: strokes go to :func:`sketchrig_nb.surface.project_stroke`
and :func:`sketchrig_nb.posing.pose`, and the mesh shown is ``rig.deform(x)``.
"""
from __future__ import annotations

import time

import ipywidgets as widgets
import numpy as np
import traitlets

from .._validation import InputError, InputTypeError, as_number
from ..camera import Camera, as_camera
from ..curves import polyline_length
from ..posing import PoseCache, backend
from ..posing import pose as solve_pose
from ..posing.live import PoseHistory, partial_reference
from ..posing.reach import Reach, assess_reach
from ..posing.solve import SOLVERS
from ..rigs.base import Rig
from ..surface import Surface, project_stroke
from ._events import Throttle, smooth_stroke
from ._posing_session import PosingSession
from ._sliders import ParameterSliders
from ._tool import ToolBase
from ._webgl import software_name
from .viewport import COLORS, Overlay, Viewport, default_camera

__all__ = ["PosingTool", "SOFTWARE_LIVE_RATE"]

#: Most live solves per second under software WebGL: the page then draws each mesh on the CPU the kernel needs.
SOFTWARE_LIVE_RATE = 4.0


MODES = ("reference", "target", "constraint", "view")

HELP = {
    "reference": "<b>Reference</b>: draw along the feature you want to move (a lip, a brow). "
                 "It is shown in <span style='color:#1aa31a'>green</span>; then draw the target.",
    "target": "<b>Target</b>: draw where the green curve should go. The face follows your pen and is "
              "posed when you release. Draw again to refine, or draw a new reference.",
    "constraint": "<b>Constraint</b>: draw a curve that must stay where it is while posing "
                  "(<span style='color:#ff8c00'>orange</span>).",
    "view": "<b>View</b>: drag to orbit, scroll to zoom, right-drag to pan. Choose a sketch mode to draw again; "
            "curves stay on the surface.",
}


class PosingTool(PosingSession, ToolBase):
    """Sketch-based posing of a rig in a notebook.

    Parameters
    ----------
    rig : Rig
        A ``BlendShapeRig``, a ``SketchRig`` or any :class:`~sketchrig_nb.rigs.Rig`.
    camera : Camera, optional
        The initial view (a front view fitting the mesh by default).
    width, height : int
        Viewport size in pixels.
    autosave : str or Path, optional
        A folder; after every change the tool writes ``rig.json/.npz``
        (when the rig changes), ``curves.json/.npz`` and ``session.json``
        there, each atomically. :meth:`from_autosave` restores them.
    solver : str
        Passed to :func:`~sketchrig_nb.posing.pose` (``"irls"`` or ``"simplex"``).
    live : bool
        Pose while the target stroke is being drawn.
    live_rate : float
        Most live solves per second (at most :data:`SOFTWARE_LIVE_RATE` under software WebGL).
    pose_options : dict, optional
        Further keyword arguments for ``pose`` (``l2``, ``cleanup``, ...).
    antialias : bool
        Smooth edges in the 3D view; turned off when the page reports software WebGL.

    Attributes
    ----------
    pose : list of float
        The current parameters, one per rig parameter; assign to set them.
    mode : {"reference", "target", "constraint", "view"}
    revision : int
        Incremented after every change a notebook may want to react to.
    """

    pose = traitlets.List(traitlets.Float())
    mode = traitlets.Enum(MODES, default_value="reference")
    energy = traitlets.Float(None, allow_none=True)
    revision = traitlets.Int(0)

    def __init__(self, rig: Rig, camera: Camera | None = None, width: int = 640, height: int = 480,
                 autosave=None, solver: str = "irls", live: bool = True, live_rate: float = 20.0,
                 pose_options: dict | None = None, antialias: bool = True, **kwargs):
        if not isinstance(rig, Rig):
            raise InputTypeError(f"rig must be a Rig (e.g. BlendShapeRig or SketchRig), got {type(rig).__name__}")
        live_rate = as_number(live_rate, "live_rate (solves per second)", low=0, low_open=True)
        if solver not in SOLVERS:
            raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
        # Compile the solver's kernels while the person draws the reference curve.
        backend.warm_up_in_background()
        self.rig = rig
        self.solver = solver
        self.live = bool(live)
        self.pose_options = dict(pose_options or {})
        self._claim_autosave(autosave)
        self.reference = None
        self.constraints: list = []
        self.previous_references: list = []
        self.target_stroke = None
        self.target_points = None
        self.result = None
        #: How the last sketched pose met its stroke (:class:`~sketchrig_nb.posing.reach.Reach`), or None.
        self.reach: Reach | None = None
        self.counts = {"reference": 0, "target": 0, "constraint": 0}
        #: One (start, total, solve, mesh, push, overlays) tuple of seconds per live update.
        self.live_solves: list = []
        self._reference_used = False
        self._history = PoseHistory(rig.rest)
        self._surface_cache = None
        self._stroke_start = None
        self._live_x = None
        #: What one stroke's solves share (its live previews and the final pose): made anew at each stroke,
        #: so a rig edited between strokes is never posed from a stale layout.
        self._pose_cache = None
        vertices = rig.deform(rig.rest)
        camera = as_camera(camera) if camera is not None else default_camera(vertices, width, height)
        self.viewport = Viewport(vertices, rig.faces, camera, width, height, antialias=antialias)
        # A live solve is only worth doing when the browser can take its
        # mesh: solving faster than the page draws just heats the kernel.
        self._live_throttle = Throttle(self._live_solve, 1.0 / live_rate, gate=self.viewport.geometry_wait)
        self.viewport.on_stroke(self._live_throttle.release, "ready")
        self.viewport.on_error = self.fail
        self.viewport.on_stroke(self._on_stroke_start, "start")
        self.viewport.on_stroke(self._on_stroke_move, "move")
        self.viewport.on_stroke(self._on_stroke_end, "end")
        self.viewport.observe(self._on_camera, names="camera")
        self.viewport.on_stroke(self._on_software_gl, "software")
        self._ready = False
        self._build_status()
        self._build_controls()
        super().__init__(children=self._layout(), **kwargs)
        traitlets.link((self.mode_buttons, "value"), (self, "mode"))
        self.pose = [float(v) for v in rig.rest]
        self._show_help()
        self.say("Draw a reference curve on the face.")
        self._ready = True
        self._autosave(rig=True)

    # ----------------------------------------------------------- building
    def _build_controls(self):
        self.mode_buttons = widgets.ToggleButtons(
            options=[("Reference", "reference"), ("Target", "target"), ("Constraint", "constraint"),
                     ("View", "view")],
            tooltips=["Draw the curve to move", "Draw where it should go", "Draw a curve to keep in place",
                      "Orbit, zoom and pan the camera"],
            style={"button_width": "100px"},  # "Constraint" whole, in JupyterLab's font too
        )
        button = lambda text, tip, icon: widgets.Button(description=text, tooltip=tip, icon=icon,  # noqa: E731
                                                        layout=widgets.Layout(width="auto"))
        self.undo_button = button("Undo", "Undo the last pose change", "undo")
        self.redo_button = button("Redo", "Redo the pose change undone", "repeat")
        self.reset_button = button("Reset pose", "Every shape back to rest; the curves and the camera stay", "refresh")
        self.view_button = button("Reset view", "The camera back to where it started; the pose stays", "video-camera")
        self.constraint_button = button("Reference → constraint",
                                        "Keep the last reference curve where it is from now on", "lock")
        self.clear_button = button("Clear curves", "Forget the reference, target and constraints", "eraser")
        self.undo_button.on_click(lambda _: self._run(self.undo))
        self.redo_button.on_click(lambda _: self._run(self.redo))
        self.reset_button.on_click(lambda _: self._run(self.reset))
        self.view_button.on_click(lambda _: self._run(self.reset_view))
        self.constraint_button.on_click(lambda _: self._run(self.reference_to_constraint))
        self.clear_button.on_click(lambda _: self._run(self.clear_curves))
        self._build_sliders()

    def _build_sliders(self):
        self.slider_panel = ParameterSliders(self.rig, self.viewport.height - 40, self._on_slider)
        self.sliders, self.slider_box, self.moved_summary = (self.slider_panel.sliders, self.slider_panel.box,
                                                             self.slider_panel.summary)

    def _layout(self):
        toolbar = widgets.HBox([self.mode_buttons, self.busy_indicator],
                               layout=widgets.Layout(align_items="center", flex_flow="row wrap"))
        actions = widgets.HBox([self.undo_button, self.redo_button, self.reset_button, self.view_button,
                                self.constraint_button, self.clear_button],
                               layout=widgets.Layout(flex_flow="row wrap"))
        body = widgets.HBox([self.viewport, self.slider_panel],
                            layout=widgets.Layout(align_items="flex-start", flex_flow="row wrap"))
        return [toolbar, actions, self.help, body, self.status, self.output]

    # -------------------------------------------------------------- state
    @property
    def x(self) -> np.ndarray:
        """The current pose as a (d,) float64 array (a copy)."""
        return np.array(self.pose, dtype=np.float64)

    @property
    def camera(self) -> Camera:
        """The camera on screen."""
        return self.viewport.camera

    @property
    def can_undo(self) -> bool:
        return self._history.can_undo

    @property
    def can_redo(self) -> bool:
        return self._history.can_redo

    @traitlets.validate("pose")
    def _validate_pose(self, proposal):
        x = self.rig.check_x(proposal["value"])
        low, high = self.rig.bounds[:, 0], self.rig.bounds[:, 1]
        if np.any(x < low) or np.any(x > high):
            raise traitlets.TraitError(
                f"pose must lie within the rig's bounds; {np.count_nonzero((x < low) | (x > high))} value(s) do not")
        return [float(v) for v in x]

    @traitlets.observe("pose")
    def _on_pose(self, change):
        # Assigning tool.pose from a notebook is a change like any other: keep it undoable.
        x = self.x
        self._history.record(x, "assigned")
        self._show(x)
        self.viewport.set_overlays("reach", [])   # it judged the pose before this one
        self._changed()

    def _show(self, x):
        """Show pose ``x``: the mesh, the sliders, the curves."""
        vertices = self.rig.deform(x)
        self._surface_cache = None
        self.viewport.set_vertices(vertices)
        self.slider_panel.show(x)
        self._draw_curves(vertices)

    def _commit_pose(self, x, kind, flush: bool = True):
        """Make ``x`` the pose, recorded for undo, and show it."""
        x = np.asarray(x, dtype=np.float64)
        self._history.record(x, kind)         # consecutive moves of one slider make one step
        values = [float(v) for v in x]
        if values == list(self.pose):
            # The same pose fires no change, yet a live preview may be on screen: put the pose back.
            self._show(x)
        self.pose = values
        if flush:
            self.viewport.flush()

    def _changed(self):
        self.undo_button.disabled = not self.can_undo
        self.redo_button.disabled = not self.can_redo
        self.constraint_button.disabled = self._last_reference() is None
        self._autosave()
        self.revision += 1

    def _run(self, action, *args):
        with self.guarded():
            action(*args)

    # ------------------------------------------------------------ sliders
    def moved(self, x=None) -> list:
        """Names of the parameters away from the rest pose (beyond the display threshold), largest first."""
        return [self.rig.names[k] for k in self.slider_panel.moved_order(self.x if x is None else x)]

    def _on_slider(self, k, value):
        with self.guarded():
            x = self.x
            x[k] = value
            self.slider_panel.dragging = True
            try:
                self._commit_pose(x, ("slider", k), flush=False)
            finally:
                self.slider_panel.dragging = False
            self.say(f"{self.rig.names[k]} = {value:.3f}")

    # -------------------------------------------------------------- modes
    @traitlets.observe("mode")
    def _on_mode(self, change):
        self.viewport.mode = "view" if change["new"] == "view" else "sketch"
        self.viewport.stroke_color = COLORS.get(change["new"], COLORS["live"])
        self._show_help()
        if self._ready:
            self._changed()

    def _show_help(self):
        # An explicit line height: JupyterLab's 28 px one hid the second line of the fixed-height box.
        self.help.value = f'<div style="color:#444;line-height:1.35">{HELP[self.mode]}</div>'

    # ------------------------------------------------------------- curves
    def _surface(self) -> Surface:
        """The posed mesh prepared for picking, built once per pose."""
        if self._surface_cache is None:
            self._surface_cache = Surface(self.viewport.vertices, self.rig.faces)
        return self._surface_cache

    def _draw_curves(self, vertices=None):
        vertices = self.viewport.vertices if vertices is None else vertices
        overlays = [Overlay(c.points(vertices), COLORS["previous"], 1.5, dashed=True)
                    for c in self.previous_references[-3:]]
        overlays += [Overlay(c.points(vertices), COLORS["constraint"]) for c in self.constraints]
        if self.reference is not None:
            overlays.append(Overlay(self.reference.points(vertices), COLORS["reference"]))
        if self.target_points is not None:
            overlays.append(Overlay(self.target_points, COLORS["target"], 2.0, dashed=True))
        elif self.target_stroke is not None:
            overlays.append(Overlay(self.target_stroke, COLORS["target"], 2.0, dashed=True))
        self.viewport.set_overlays("curves", overlays)

    def _last_reference(self):
        if self.reference is not None and self._reference_used:
            return self.reference
        return self.previous_references[-1] if self.previous_references else None

    def set_reference(self, stroke) -> None:
        """Project a stroke (n, 2) pixels onto the face as the new reference curve."""
        curve = project_stroke(self._surface(), self.camera, stroke)
        if self.reference is not None and self._reference_used:
            self.previous_references.append(self.reference)
        self.reference, self._reference_used = curve, False
        self.target_stroke = self.target_points = None
        self.counts["reference"] += 1
        self._draw_curves()
        self.say(f"Reference curve of {len(curve)} points. Now draw the target.")
        if self.mode == "reference":
            self.mode = "target"
        self._changed()

    def add_constraint(self, stroke) -> None:
        """Project a stroke (n, 2) pixels onto the face as a constraint curve (eq. 3)."""
        curve = project_stroke(self._surface(), self.camera, stroke)
        self.constraints = [*self.constraints, curve]
        self.counts["constraint"] += 1
        self._draw_curves()
        self.say(f"{len(self.constraints)} constraint curve(s): they stay in place while posing.")
        self._changed()

    def reference_to_constraint(self) -> None:
        """Turn the last reference curve used for posing into a constraint, in one click."""
        curve = self._last_reference()
        if curve is None:
            raise InputError("there is no reference curve yet: draw one and pose with it first")
        if curve is self.reference:
            self.reference, self._reference_used = None, False
            self.target_stroke = self.target_points = None
        else:
            self.previous_references = [c for c in self.previous_references if c is not curve]
        self.constraints = [*self.constraints, curve]
        self._draw_curves()
        self.say("The last reference is now a constraint. Draw a new reference.")
        self.mode = "reference"
        self._changed()

    def clear_curves(self) -> None:
        """Forget the reference, target, constraints and previous references (the pose stays)."""
        self.reference, self._reference_used = None, False
        self.constraints, self.previous_references = [], []
        self.target_stroke = self.target_points = None
        self._draw_curves()
        self.say("Curves cleared. Draw a reference curve.")
        self.mode = "reference"
        self._changed()

    # ------------------------------------------------------------ posing
    def _solve(self, stroke, anchor, warm=None, reference=None, **overrides):
        """``pose`` from ``anchor`` (what constraints keep and cleanup returns to), searching from ``warm``."""
        if self.reference is None:
            raise InputError("draw a reference curve first (Reference mode), then the target")
        options = {"solver": self.solver, **self.pose_options, **overrides}
        reference = self.reference if reference is None else reference
        x0 = anchor if warm is None else warm
        return solve_pose(self.rig, self.camera, reference, stroke, self.constraints, x0=x0, anchor=anchor,
                          cache=self._pose_cache, **options)

    def _live_reference(self, partial):
        """The part of the reference a partial target stroke stands for (see ``posing.live.partial_reference``)."""
        curve = self.reference
        points = curve.points_from_subset(self.rig.deform(self._stroke_start, curve.vertex_ids))
        return partial_reference(curve, self.camera.project(points)[0], partial)

    def pose_to(self, stroke) -> None:
        """Pose so that the reference curve meets a target stroke (n, 2) pixels; undoable."""
        stroke = np.asarray(stroke, dtype=np.float64)
        compiled = backend.ready()
        if not compiled:
            # The numpy kernels take tens of milliseconds (hundreds on big rigs): say so first.
            self.say("Posing with the numpy solver while the compiled one loads in the background…")
        self.busy = True
        try:
            # Solved from the pose the stroke started at, never from the last live preview: the pose is
            # a function of the stroke and that anchor, not of the path the pen took (a preview is a
            # preview; the problem need not be unimodal, so a warm start could land elsewhere).
            result = self._solve(stroke, self.x)
        finally:
            self.busy = False
            self._live_x = None
        self.result, self.energy = result, float(result.energy)
        self.target_stroke, self.target_points = stroke, np.asarray(result.target_points)
        self._reference_used = True
        self.counts["target"] += 1
        self.reach = self._judge_reach(stroke, result.x)
        self._commit_pose(result.x, "pose")
        # After the commit, which clears the layer of the pose before.
        self.viewport.set_overlays("reach", [Overlay(segment, COLORS["missed"], 3.0) for segment in
                                             self.reach.segments] if self.reach.beyond else [])
        # Last: the sentence describes the pose now kept, so nothing reads "posed" beside the pose before it
        # (the browser tests' state file is written on each change and read by what it says).
        self.say(self._posed_sentence(result, compiled))

    def _judge_reach(self, stroke, x) -> Reach:
        """How pose ``x`` meets the target ``stroke``: shapes at their limits, samples not followed."""
        curve = self.reference
        pixels = self.camera.project(curve.points_from_subset(self.rig.deform(x, curve.vertex_ids)))[0]
        return assess_reach(stroke, pixels, x, self.rig.bounds, self.rig.rest, self.rig.names)

    def _posed_sentence(self, result, compiled) -> str:
        reset = f"; reset {', '.join(result.reset_names)}" if result.reset_names else ""
        solver = "" if compiled else " (numpy solver; the compiled one is still loading)"
        text = f"Posed in {result.time * 1000:.0f} ms{solver}: {result.pixel_error:.1f} px from the stroke{reset}."
        if self.reach.beyond:
            text += f" {self.reach.sentence()} The part of the stroke not followed is drawn in red."
        return text

    def _live_solve(self, raw):
        """Pose to the partial target stroke; the mesh follows the pen, nothing is recorded."""
        stroke = smooth_stroke(raw)
        if len(stroke) < 2 or polyline_length(stroke) < 8 or self._stroke_start is None:
            return
        started = time.perf_counter()
        with self.guarded():
            # Each partial stroke starts the search where the previous one ended (warm start);
            # constraints and the reference's depths stay those of the pose the stroke began at.
            result = self._solve(stroke, self._stroke_start, warm=self._live_x, cleanup=False,
                                 reference=self._live_reference(stroke))
            solved = time.perf_counter()
            self._live_x = result.x
            vertices = self.rig.deform(result.x)
            meshed = time.perf_counter()
            self.viewport.set_vertices(vertices, live=True)       # positions only: the page computes normals
            pushed = time.perf_counter()
            self._draw_live(vertices, result)
            done = time.perf_counter()
            # (start, total, solve, mesh, push, overlays) seconds: the benchmarks' stage split.
            self.live_solves.append((started, done - started, solved - started, meshed - solved, pushed - meshed,
                                     done - pushed))

    def _draw_live(self, vertices, result):
        overlays = [Overlay(c.points(vertices), COLORS["constraint"]) for c in self.constraints]
        overlays.append(Overlay(self.reference.points(vertices), COLORS["reference"]))
        self.viewport.set_overlays("curves", overlays)

    # ------------------------------------------------------------ events
    def _on_stroke_start(self, x, y):
        self._stroke_start = self.x
        self._live_x = None
        self._pose_cache = PoseCache()
        self._live_throttle.cancel()

    def _on_stroke_move(self, raw):
        if self.live and self.mode == "target" and self.reference is not None:
            self._live_throttle(raw)

    def _on_stroke_end(self, stroke):
        self._live_throttle.cancel()
        with self.guarded():
            try:
                self._handle_stroke(stroke)
            except Exception:
                # Put back what a live solve showed: the state is unchanged.
                self.viewport.set_vertices(self.rig.deform(self.x), flush=True)
                self._draw_curves()
                raise
            finally:
                self._stroke_start = None

    def _handle_stroke(self, stroke):
        if self.mode == "reference":
            self.set_reference(stroke)
        elif self.mode == "target":
            self.pose_to(stroke)
        elif self.mode == "constraint":
            self.add_constraint(stroke)

    def _on_software_gl(self, renderer):
        throttle = self._live_throttle
        throttle.interval = max(throttle.interval, 1.0 / SOFTWARE_LIVE_RATE)
        self.say(f"This browser draws with software WebGL ({software_name(renderer)}): antialiasing is off and "
                 f"the face follows the pen {1 / throttle.interval:.0f} times a second, so strokes and orbits "
                 f"keep up. {self.message}")

    def _on_camera(self, change):
        self.viewport.set_overlays("reach", [])   # drawn in the pixels of the view the stroke was drawn in
        self._changed()

    def stroke(self, points, mode: str | None = None) -> None:
        """Replay a stroke (n, 2) pixels as pointer events, optionally in another mode first."""
        if mode is not None:
            self.mode = mode
        self.viewport.drag(points)

    # ------------------------------------------------------- undo / redo
    def undo(self) -> None:
        """Go back to the previous pose."""
        if not self.can_undo:
            raise InputError("nothing to undo")
        x = self._history.undo()
        self.say("Undone.")
        self.pose = [float(v) for v in x]
        self.viewport.flush()

    def redo(self) -> None:
        """Reapply the pose last undone."""
        if not self.can_redo:
            raise InputError("nothing to redo")
        x = self._history.redo()
        self.say("Redone.")
        self.pose = [float(v) for v in x]
        self.viewport.flush()

    def reset(self) -> None:
        """Return every parameter to the rig's rest pose (undoable); curves and camera stay."""
        self.say("Every shape is back at rest (undo brings the pose back); the curves and the camera stay. "
                 "Reset view brings the camera back.")
        self._commit_pose(self.rig.rest, "reset")

    def reset_view(self) -> None:
        """Bring the camera back to where the tool started; the pose and curves stay."""
        self.viewport.reset_view()
        self.say("The camera is back where it started; the pose and the curves stay.")

    def set_rig(self, rig: Rig) -> None:
        """Pose another rig over the same mesh (e.g. a SketchRig that gained deformers).

        The pose keeps the values of parameters whose names remain; the undo
        history restarts; curves stay, since they are anchored to the mesh.
        """
        if not isinstance(rig, Rig):
            raise InputTypeError(f"rig must be a Rig, got {type(rig).__name__}")
        if rig.n_vertices != self.rig.n_vertices:
            raise InputError(f"the new rig has {rig.n_vertices} vertices, this tool's mesh {self.rig.n_vertices}")
        old = dict(zip(self.rig.names, self.x))
        x = np.array([old.get(name, rest) for name, rest in zip(rig.names, rig.rest)], dtype=np.float64)
        x = np.clip(x, rig.bounds[:, 0], rig.bounds[:, 1])
        self.rig = rig
        self._history = PoseHistory(x, "rig")
        self._build_sliders()
        self.children = self._layout()
        self.pose = [float(v) for v in x]
        self.viewport.flush()
        self._autosave(rig=True)
        self.say(f"Posing {len(rig.names)} parameters.")

    # ----------------------------------------------------------- display
    def _repr_mimebundle_(self, **kwargs):
        bundle = super()._repr_mimebundle_(**kwargs)
        bundle.update({k: v for k, v in self.viewport._repr_mimebundle_().items() if k == "image/png"})
        return bundle
