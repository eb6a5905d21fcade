"""PuppetTool: the user's rig follows a face from a webcam (or a clip played as one), live.

Every frame the source delivers goes through
:meth:`~sketchrig_nb.video.live.LivePipeline.push` (tracking, head motion,
eq. 8 and posing, causal), then through the corrections the person set
(:class:`~sketchrig_nb.video.corrections.Correction`: features held at a pose
set with the sliders or taken from strokes, and a gain on the live motion),
and the view shows ``rig.deform(x)``. *Record* keeps the poses shown; they
become an :class:`~sketchrig_nb.video.Animation` at the camera's rate (CSV,
``.npz`` and glTF out).

Two back-pressures, one for each way: the camera's page sends its next
frame once the kernel has taken up the last (:class:`~.webcam.Webcam`), and the
viewport sends the newest mesh once the page has drawn the one before (its
geometry acknowledgement). Decoupled, the kernel poses every frame the
camera gives while a slow page (software WebGL) is shown fewer meshes, each
of the latest pose; tied together, every frame waited for a mesh to be
drawn. When the page reports a mesh applied, the tool tells the camera
which frame it came from (:meth:`~.webcam.Webcam.mesh_shown`), so the page
measures capture to screen.

The tool holds no maths: the pipeline, the corrections and the recording are
the core's.
"""
from __future__ import annotations

import threading
import time
from collections import deque
from pathlib import Path

import ipywidgets as widgets
import numpy as np
import traitlets

from .._validation import InputError, InputTypeError, as_number
from ..camera import Camera, as_camera
from ..rigs.base import Rig
from ..video.batch import write_animation
from ..video.corrections import Correction, feature_parameters
from ..video.recording import LiveRecording
from ._sliders import ParameterSliders
from ._tool import ToolBase
from .viewport import Viewport, default_camera
from .webcam import Webcam

__all__ = ["PuppetTool"]

#: Most updates a second of the readouts (a message to the page each).
READOUT_RATE = 4.0
#: Most updates a second of the sliders while the camera runs: a message per slider, each of which
#: the page's main thread handles between the meshes it draws.
SLIDER_RATE = 1.0
#: Seconds of frames the pose rate is measured over.
RATE_WINDOW = 2.0

HELP = ("<b>Puppet</b>: press <b>Start</b> and look at the camera with a neutral face for a second; the face "
        "then follows yours. <b>Hold</b> a feature to keep it as it is (set it with its sliders), and the "
        "<b>gain</b> scales the rest. <b>Record</b>, then <b>Save</b> the animation.")


class PuppetTool(ToolBase):
    """Drive a rig from a live face.

    Parameters
    ----------
    rig : Rig
        A face rig (blend shapes or deformers) the live pipeline can pose.
    source : Webcam or ClipSource, optional
        Where frames come from (anything with ``on_frame``, ``start``, ``stop``
        and ``status``); a new :class:`~.webcam.Webcam` by default.
    pipeline : LivePipeline, optional
        Made from ``rig`` with ``pipeline_options`` by default.
    camera : Camera, optional
        The view (a front view fitting the face's landmarks, or the mesh, by default).
    width, height : int
        Pixels of the view.
    fps : float
        The camera's rate, which recordings are made at.
    pipeline_options : dict, optional
        Keyword arguments of :class:`~sketchrig_nb.video.live.LivePipeline`.

    Attributes
    ----------
    pose : list of float
        The corrected pose on screen (d,).
    live_status : str
        The pipeline's status of the last frame: ``"neutral"``, ``"posed"`` or ``"no face"``.
    frames_posed : int
        Frames pushed through the pipeline since the tool was made.
    pose_rate : float
        Frames handled per second in the kernel over the last two seconds.
    frame_seconds : float or None
        Kernel seconds of the last frame (pipeline, corrections, mesh).
    recording : bool
        Whether poses are being recorded.
    """

    pose = traitlets.List(traitlets.Float())
    live_status = traitlets.Unicode("")
    frames_posed = traitlets.Int(0)
    pose_rate = traitlets.Float(0.0)
    frame_seconds = traitlets.Float(None, allow_none=True)
    recording = traitlets.Bool(False)

    def __init__(self, rig: Rig, source=None, pipeline=None, camera: Camera | None = None, width: int = 480,
                 height: int = 480, fps: float = 25.0, pipeline_options: dict | None = None,
                 antialias: bool = True, **kwargs):
        if not isinstance(rig, Rig):
            raise InputTypeError(f"rig must be a Rig (e.g. BlendShapeRig or SketchRig), got {type(rig).__name__}")
        self.fps = as_number(fps, "fps (frames per second)", low=0, low_open=True)
        if pipeline is None:
            from ..video.live import LivePipeline

            pipeline = LivePipeline(rig, fps=self.fps, **(pipeline_options or {}))
        for name in ("push", "set_neutral", "reset"):
            if not callable(getattr(pipeline, name, None)):
                raise InputTypeError(f"pipeline must have push(), set_neutral() and reset() (a LivePipeline), "
                                     f"got {type(pipeline).__name__}")
        self.rig, self.pipeline = rig, pipeline
        self.source = Webcam(fps=self.fps) if source is None else source
        for name in ("on_frame", "start", "stop"):
            if not callable(getattr(self.source, name, None)):
                raise InputTypeError(f"source must have on_frame(), start() and stop() (a Webcam or a ClipSource), "
                                     f"got {type(self.source).__name__}")
        self._lock = threading.RLock()  # frames (a comm thread), buttons and cells change the same state
        rest = np.asarray(getattr(pipeline, "rest", rig.rest), dtype=np.float64)
        self.correction = Correction(rest, 1.0, bounds=np.asarray(rig.bounds, np.float64))
        landmarks = getattr(pipeline, "landmark_ids", None)
        #: Feature name -> the parameters a hold on it keeps (empty without the rig's landmarks).
        self.features = {} if landmarks is None else {
            name: ids for name, ids in feature_parameters(rig, landmarks).items() if len(ids)}
        self._x = rest.copy()
        self._shown = rest.copy()           # the corrected pose on screen
        self._times: deque = deque()
        self._last_readout = self._last_sliders = -np.inf
        self._recording = None
        #: The last recording, an Animation (None until one ends).
        self.recorded = None
        vertices = rig.deform(rest)
        if camera is not None:
            camera = as_camera(camera)
        else:  # the face, not the whole head: the landmarks' box when they are known
            framed = vertices if landmarks is None else vertices[np.asarray(landmarks, dtype=np.int64)]
            camera = default_camera(framed, width, height)
        self.viewport = Viewport(vertices, rig.faces, camera, width, height, antialias=antialias)
        self.viewport.mode = "view"  # nothing to sketch here: the pointer orbits
        self.viewport.on_error = self.fail
        self.viewport.on_stroke(self._on_mesh_shown, "shown")
        self._build_status()
        self._build_controls()
        super().__init__(children=self._layout(), **kwargs)
        self.help.value = f'<div style="color:#444;line-height:1.35">{HELP}</div>'
        self.pose = [float(v) for v in rest]
        self.source.on_frame(self._on_frame)
        if isinstance(self.source, Webcam):
            self.source.observe(self._on_source_status, names="status")
        self.say("Press Start to follow your face.")

    # ----------------------------------------------------------- building
    def _build_controls(self):
        def button(text, tip, icon):
            return widgets.Button(description=text, tooltip=tip, icon=icon, layout=widgets.Layout(width="auto"))

        self.start_button = button("Start", "Turn the camera on and follow the face", "play")
        self.stop_button = button("Stop", "Turn the camera off", "stop")
        self.neutral_button = button("Set neutral", "Hold a neutral face: the next second of frames is the "
                                     "face at rest", "crosshairs")
        self.record_button = widgets.ToggleButton(description="Record", icon="circle", tooltip="Record the poses shown")
        self.save_button = button("Save", "Write the last recording (CSV, .json/.npz and .glb)", "save")
        self.save_path = widgets.Text(value="puppet_recording", description="Folder",
                                      layout=widgets.Layout(width="260px"), style={"description_width": "50px"})
        self.start_button.on_click(lambda _: self._run(self.start))
        self.stop_button.on_click(lambda _: self._run(self.stop))
        self.neutral_button.on_click(lambda _: self._run(self.set_neutral))
        self.record_button.observe(lambda change: self._run(self._on_record, change["new"]), names="value")
        self.save_button.on_click(lambda _: self._run(self.save, self.save_path.value))
        self.gain_slider = widgets.FloatSlider(value=1.0, min=0.0, max=2.0, step=0.05, description="gain",
                                               readout_format=".2f", style={"description_width": "50px"},
                                               layout=widgets.Layout(width="300px"))
        self.gain_slider.observe(lambda change: self._run(self.set_gain, change["new"]), names="value")
        self.hold_boxes = {name: widgets.Checkbox(value=False, description=f"Hold {name}", indent=False,
                                                  layout=widgets.Layout(width="auto"))
                           for name in self.features}
        for name, box in self.hold_boxes.items():
            box.observe(lambda change, n=name: self._run(self._on_hold_box, n, change["new"]), names="value")
        self.release_button = button("Release holds", "Every parameter follows the camera again", "unlock")
        self.release_button.on_click(lambda _: self._run(self.release))
        self.readout = widgets.HTML(layout=widgets.Layout(min_height="1.6em"))
        self.slider_panel = ParameterSliders(self.rig, self.viewport.height - 120, self._on_slider)

    def _layout(self):
        toolbar = widgets.HBox([self.start_button, self.stop_button, self.neutral_button, self.record_button,
                                self.save_path, self.save_button], layout=widgets.Layout(flex_flow="row wrap"))
        holds = widgets.HBox([*self.hold_boxes.values(), self.release_button],
                             layout=widgets.Layout(flex_flow="row wrap"))
        side = widgets.VBox([self.source, self.gain_slider, holds, self.slider_panel]) \
            if isinstance(self.source, widgets.Widget) else widgets.VBox([self.gain_slider, holds, self.slider_panel])
        body = widgets.HBox([self.viewport, side], layout=widgets.Layout(align_items="flex-start",
                                                                         flex_flow="row wrap"))
        return [toolbar, self.help, self.readout, body, self.status, self.output]

    # ------------------------------------------------------------ control
    def start(self) -> None:
        """Start the source (the camera asks the browser; a clip plays on the kernel's loop)."""
        self.source.start()
        self.say(self._source_status() or "Started.")

    def stop(self) -> None:
        """Stop the source; a recording under way ends (see :attr:`recorded`)."""
        self.source.stop()
        if self.recording:
            self.record_button.value = False
        self._update_readout(force=True)
        self.say(self._source_status() or "Stopped.")

    def set_neutral(self) -> None:
        """The next second of frames chooses the neutral face again."""
        with self._lock:
            self.pipeline.set_neutral()
        self.say("Hold a neutral face for a second.")

    def set_gain(self, gain: float) -> None:
        """Scale the live motion about the rest pose (1 follows the face, 0 keeps the rest pose)."""
        gain = as_number(gain, "gain", low=0, high=10)
        with self._lock:
            self.correction = self.correction.with_gain(gain)
        if abs(self.gain_slider.value - gain) > 1e-12:
            self.gain_slider.value = gain

    def hold(self, feature, x=None) -> None:
        """Keep a feature's parameters at pose ``x`` (d,) (the pose on screen by default).

        ``feature`` is a name of :attr:`features` or a list of parameter
        names. Pass a pose posed with strokes (a PosingTool's ``x``) to keep
        that feature as it was drawn.
        """
        indices = self._indices(feature)
        with self._lock:
            values = self._x if x is None else self.rig.check_x(x)
            self.correction = self.correction.holding(indices, values)
            self._show(self.correction.apply(self._x), flush=True)
        if isinstance(feature, str) and feature in self.hold_boxes and not self.hold_boxes[feature].value:
            self.hold_boxes[feature].value = True
        self.say(f"Holding {feature if isinstance(feature, str) else ', '.join(feature)}.")

    def release(self, feature=None) -> None:
        """Follow the camera again: a feature's parameters, or every parameter."""
        indices = None if feature is None else self._indices(feature)
        with self._lock:
            self.correction = self.correction.released(indices)
        for name, box in self.hold_boxes.items():
            if (feature is None or name == feature) and box.value:
                box.value = False
        self.say("Following the camera.")

    @property
    def held(self) -> list:
        """Names of the parameters held."""
        return [self.rig.names[k] for k in np.flatnonzero(self.correction.hold)]

    def _indices(self, feature) -> np.ndarray:
        if isinstance(feature, str):
            if feature not in self.features:
                raise InputError(f"feature must be one of {sorted(self.features)}, got {feature!r}")
            return self.features[feature]
        unknown = [n for n in feature if n not in self.rig.names]
        if unknown:
            raise InputError(f"unknown parameter names {unknown}: the rig has {list(self.rig.names)[:6]}...")
        return np.array([self.rig.names.index(n) for n in feature], dtype=np.int64)

    def _on_hold_box(self, name, value):
        if value and not self.correction.hold[self.features[name]].all():
            self.hold(name)
        elif not value and self.correction.hold[self.features[name]].any():
            self.release(name)

    def _on_slider(self, k, value):
        with self.guarded():
            with self._lock:
                self.correction = self.correction.holding([k], [value])
                self._show(self.correction.apply(self._x), flush=True)
            self.say(f"Holding {self.rig.names[k]} at {value:.2f}.")

    def _run(self, action, *args):
        with self.guarded():
            action(*args)

    # ------------------------------------------------------------ frames
    def _on_frame(self, image, frame_id, captured):
        """One frame: the live pose, the corrections, the mesh; recorded when recording."""
        start = time.perf_counter()
        with self.guarded(), self._lock:
            step = self.pipeline.push(image)
            x_live = np.asarray(step.x, dtype=np.float64)
            self._x = x_live
            x = self.correction.apply(x_live)
            self._show(x, tag=int(frame_id))
            if self._recording is not None:
                self._recording.append(x, captured, getattr(step, "pixel_error", np.nan),
                                       time.perf_counter() - start, step.status == "no face", step.message)
            self.frames_posed += 1
            self.frame_seconds = time.perf_counter() - start
            self._times.append(start)
            while self._times and self._times[0] < start - RATE_WINDOW:
                self._times.popleft()
            if self.live_status != step.status:
                self.live_status = step.status
                self.say(step.message)
            self._update_readout()

    def _show(self, x, flush=False, tag=None):
        self.viewport.set_vertices(self.rig.deform(x), live=True, flush=flush, tag=tag)
        self._shown = x

    def _on_mesh_shown(self, frame_id):
        report = getattr(self.source, "mesh_shown", None)
        if callable(report):
            report(frame_id)

    def _update_readout(self, force=False):
        now = time.perf_counter()
        if not force and now - self._last_readout < 1.0 / READOUT_RATE:
            return
        self._last_readout = now
        span = self._times[-1] - self._times[0] if len(self._times) > 1 else 0.0
        self.pose_rate = (len(self._times) - 1) / span if span > 0 else 0.0
        x = self._shown
        self.pose = [float(v) for v in x]
        if force or now - self._last_sliders >= 1.0 / SLIDER_RATE:
            self._last_sliders = now
            self.slider_panel.show(x)
        self.readout.value = self._readout_html()

    def _readout_html(self) -> str:
        parts = [f"<b>{self.pose_rate:.1f}</b> poses/s"]
        if self.frame_seconds is not None:
            parts.append(f"{1000 * self.frame_seconds:.0f} ms a frame in the kernel")
        median, p95 = getattr(self.source, "mesh_latency_median", None), getattr(self.source, "mesh_latency_p95", None)
        if median is not None:
            parts.append(f"capture to screen <b>{median:.0f}</b> ms (p95 {p95:.0f} ms)")
        parts.append(f"{getattr(self.source, 'frames_dropped', 0)} dropped")
        if self.recording and self._recording is not None:
            parts.append(f'<span style="color:#c00">&#9679; {len(self._recording)} recorded</span>')
        return f'<span style="color:#333">{" &middot; ".join(parts)}</span>'

    def _source_status(self) -> str:
        return str(getattr(self.source, "status", "") or "")

    def _on_source_status(self, change):
        self.say(change["new"])

    # ------------------------------------------------------------ recording
    def _on_record(self, on):
        with self._lock:
            if on:
                self._recording = LiveRecording(self.rig.names)
                self.recording = True
                self.say("Recording: the poses shown are kept.")
                return
            recording, self._recording = self._recording, None
            self.recording = False
        if recording is None or not len(recording):
            self.say("Nothing was recorded: no frame arrived while recording.")
            return
        self.recorded = recording.animation(self.fps)
        self.say(f"Recorded {self.recorded.n_frames} frames ({recording.duration:.1f} s): Save writes them.")

    def save(self, folder) -> Path:
        """Write the last recording into ``folder``: ``puppet.csv``, ``puppet.json/.npz`` and ``puppet.glb``.

        As ``sketchrig animate`` writes a clip's
        (:func:`~sketchrig_nb.video.write_animation`): the ``.glb`` for the
        rigs glTF can carry (blend shapes and sketched rigs).

        Raises
        ------
        InputError
            When nothing has been recorded yet.
        """
        if self.recorded is None:
            raise InputError("nothing to save yet: press Record, then press it again to end the recording")
        folder = Path(folder).expanduser()
        written = write_animation(folder / "puppet", self.rig, self.recorded)
        kinds = ", ".join(path.suffix for path in written)
        self.say(f"Saved {self.recorded.n_frames} frames to {folder} ({kinds}).")
        return folder
