"""A pythreejs view of a mesh with an ipycanvas sketch layer exactly over it.

The renderer and the transparent canvas share one ``GridBox`` cell (both
``grid_area='stack'``, the same pixel size), so a canvas pixel is a
renderer pixel and :class:`~sketchrig_nb.camera.Camera` projections land on
what is drawn. In *view* mode the canvas gets a CSS class with
``pointer-events: none`` and OrbitControls receives the drag; the Python
camera is rebuilt from the position, quaternion and target that
OrbitControls sends back when a drag ends (``matrixWorld`` stays identity on
the Python side, so we never read it).

This module is the only place that casts arrays for the browser
(:func:`to_browser`).
"""
from __future__ import annotations

import threading

import ipywidgets as widgets
import numpy as np
import pythreejs as three
import traitlets
from ipycanvas import Canvas, hold_canvas

from .._validation import InputError, as_number
from ..camera import Camera, as_camera
from ..normals import VertexNormals
from ..render import snapshot
from ._backpressure import GeometryBackPressure
from ._drawing import BASE_COLOR, COLORS, Overlay, _png_data, _rgb
from ._events import StrokeCapture, Throttle
from ._ipycanvas import forget_current_canvas

__all__ = ["Viewport", "Overlay", "to_browser", "COLORS", "default_camera"]

#: OrbitControls' rotateSpeed: a drag over the whole view height turns the camera 0.35 turn (126°).
ROTATE_SPEED = 0.35
PASSTHROUGH_CLASS = "sketchrig-passthrough"
_STYLE = f"<style>.{PASSTHROUGH_CLASS} {{ pointer-events: none !important; }}</style>"


def to_browser(array, dtype=np.float32) -> np.ndarray:
    """The one place arrays are cast for the browser: contiguous ``float32`` (or ``dtype``).

    WebGL takes float32 positions, normals and colours and uint32 indices;
    the core keeps float64/int64 everywhere else.
    """
    return np.ascontiguousarray(np.asarray(array), dtype=dtype)


def default_camera(vertices, width: int, height: int, fov: float = 30.0) -> Camera:
    """A front camera (looking down -z) that fits the mesh's bounding box in the view."""
    vertices = np.asarray(vertices, dtype=np.float64)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    centre = (low + high) / 2
    half = (high - low) / 2
    aspect = width / height
    tan = np.tan(np.radians(fov) / 2)
    fit = max(half[1] / tan, half[0] / (tan * aspect)) * 1.15 + half[2]
    distance = max(fit, 1e-6)
    return Camera.look_at(centre + [0, 0, distance], centre, fov=fov, width=width, height=height,
                          near=distance / 100, far=distance * 100)


class _PageReports:
    """Mixin of pythreejs widgets whose updates from the page go through the viewport (under one of its locks).

    The classes keep pythreejs' model names, so the page builds plain three.js
    objects from them. Only the kernel side differs: the page's reports are
    handed to ``apply_page_state(set_state, sync_data)``, which applies them
    under the lock the kernel's own writes of those traits hold. Under
    JupyterLab 4 and Notebook 7 a report may be applied on a kernel
    subshell's thread while the main one writes, and ipywidgets' ``set_state``
    runs inside traitlets' ``hold_trait_notifications``, which swaps the
    *object's* ``notify_change`` for a cache until it ends.
    """

    def __init__(self, *args, apply_page_state, **kwargs):
        # Set before the widget exists: nothing may call set_state without it.
        self._apply_page_state = apply_page_state
        super().__init__(*args, **kwargs)

    def set_state(self, sync_data):
        self._apply_page_state(super().set_state, sync_data)


class _GeometryAttribute(_PageReports, three.BufferAttribute):
    """A BufferAttribute whose page reports (the ``version`` three.js bumps on every array applied) are applied
    under the geometry lock every write of the arrays holds.

    Without it an array written meanwhile on another thread had its change
    caught in the report's cache, so its message went later from the
    report's thread or never (see :mod:`sketchrig_nb.widgets._backpressure`).
    """


class _Camera(_PageReports, three.PerspectiveCamera):
    """A PerspectiveCamera whose page reports (an orbit) wait for :meth:`Viewport.set_camera` (see
    :meth:`Viewport._apply_camera_report`)."""


class _OrbitControls(_PageReports, three.OrbitControls):
    """OrbitControls whose page reports (the orbit's target) wait for :meth:`Viewport.set_camera`."""


class Viewport(GeometryBackPressure, widgets.GridBox):
    """A mesh in pythreejs under a transparent ipycanvas layer for sketching.

    Parameters
    ----------
    vertices : (V, 3) float
        World positions.
    faces : (f, 3) int
        Triangles.
    camera : Camera, optional
        The initial view; by default a front view fitting the mesh. Its
        width and height are replaced by the viewport's.
    width, height : int
        Size in pixels of both the renderer and the canvas.
    colors : (V, 3) uint8, optional
        Per-vertex colours; a skin tone by default.
    fps : float
        Most geometry pushes per second. Besides, a push waits until the page
        acknowledged the previous one (at most ``ack_timeout`` seconds), so a
        slow page gets fewer updates rather than a growing queue.
    antialias : bool
        Multisampled edges; costly under software GL.

    Attributes
    ----------
    mode : {"sketch", "view"}
        Sketch: pointer drags draw strokes. View: they orbit (left), zoom
        (wheel) and pan (right) the camera.
    camera : Camera
        Always what is on screen (updated after every orbit).
    stroke_color : str
        CSS colour of the stroke being drawn.
    """

    mode = traitlets.Enum(("sketch", "view"), default_value="sketch")
    camera = traitlets.Instance(Camera)
    stroke_color = traitlets.Unicode(COLORS["live"])

    def __init__(self, vertices, faces, camera: Camera | None = None, width: int = 640,
                 height: int = 480, colors=None, fps: float = 30.0, antialias: bool = True, **kwargs):
        vertices = np.array(vertices, dtype=np.float64)
        faces = np.asarray(faces, dtype=np.int64)
        width, height = int(width), int(height)
        if camera is None:
            camera = default_camera(vertices, width, height)
        else:
            camera = as_camera(camera).with_size(width, height)
        self._size = (width, height)
        self._vertices = vertices
        self._faces = faces
        self._normals = VertexNormals(faces, len(vertices))
        self._colors = np.tile(np.array(BASE_COLOR, np.uint8), (len(vertices), 1)) if colors is None \
            else np.asarray(colors, dtype=np.uint8)
        self._overlays: dict[str, list] = {}
        self._capture = StrokeCapture()
        self._callbacks = {"start": [], "move": [], "end": [], "camera": [], "ready": []}
        self._syncing = False
        self.on_error = None
        #: Longest wait (s) for the browser to acknowledge a geometry push before sending the next.
        self.ack_timeout = 0.5
        self.acks = 0
        #: Position arrays that went to the page, and how many of them it reports applied.
        self.sent = self.applied = 0
        #: Bytes of vertex arrays (positions, normals) sent to the browser.
        self.bytes_sent = 0
        self._version_base = None
        self._last_version = None
        self._sent_at = None
        fps = as_number(fps, "fps (updates per second)", low=0, low_open=True)
        # Pushes and acknowledgements may come from two threads (see GeometryBackPressure):
        # one lock orders a push's message, its count and any report of it.
        self._geometry_lock = threading.RLock()
        self._page_update = threading.local()  # see GeometryBackPressure._apply_page_state
        # The page's orbit reports and set_camera's writes, one at a time (see _apply_camera_report).
        self._camera_lock = threading.RLock()
        self._push = Throttle(self._push_vertices, 1.0 / fps, gate=self._geometry_gate, lock=self._geometry_lock)
        self._antialias = bool(antialias)
        self._build_scene(camera)
        # pythreejs reports each array it applied by syncing the attribute's
        # `version` back: that is our back-pressure. At most one geometry
        # message is in flight, so a slow browser (software GL, big meshes)
        # gets fewer, never stale, updates instead of a growing queue.
        position = self.geometry.attributes["position"]
        position.observe(self._on_position_sent, names="array")
        position.observe(self._on_geometry_ack, names="version")
        self._build_canvas()
        style = widgets.HTML(_STYLE, layout=widgets.Layout(grid_area="stack", width="0px", height="0px"))
        # flex "0 0 auto": in a narrow notebook cell the view must keep its pixel size (the camera
        # maths assumes it), so neighbours wrap below rather than squeezing it.
        layout = widgets.Layout(grid_template_areas='"stack"', grid_template_columns=f"{width}px",
                                grid_template_rows=f"{height}px", width=f"{width}px", height=f"{height}px",
                                flex="0 0 auto")
        super().__init__(children=[style, self.renderer, self.canvas], layout=layout, **kwargs)
        self.add_class("sketchrig-viewport")  # for pages and browser tests to find the view
        self.camera = camera
        self._apply_mode()

    # ------------------------------------------------------------ building
    def _build_scene(self, camera: Camera):
        width, height = self._size
        # Every attribute the kernel rewrites takes the page's reports under the geometry lock
        # (_GeometryAttribute); the index is written once, here.
        def attribute(array):
            return _GeometryAttribute(array, normalized=False, apply_page_state=self._apply_page_state)

        self.geometry = three.BufferGeometry(
            index=three.BufferAttribute(to_browser(self._faces.ravel(), np.uint32), normalized=False),
            attributes={
                "position": attribute(to_browser(self._vertices)),
                "normal": attribute(to_browser(self._normals(self._vertices))),
                "color": attribute(to_browser(self._colors / 255.0)),
            },
        )
        material = three.MeshPhongMaterial(vertexColors="VertexColors", side="DoubleSide", shininess=12,
                                           specular="#111111")
        self.mesh = three.Mesh(self.geometry, material, frustumCulled=False)
        self.three_camera = _Camera(
            apply_page_state=self._apply_camera_report, fov=camera.fov, aspect=width / height, near=camera.near,
            far=camera.far, zoom=camera.zoom,
            position=tuple(camera.position), quaternion=tuple(camera.quaternion),
            # A light that moves with the camera: the face stays lit from the front as you orbit.
            # Its shadow model comes from here, never cast: left 'uninitialized', pythreejs builds
            # it in the page from the three.js object, which logs "Error setting state: t.on is
            # not a function" on every page load (shadow models made in the page fail with
            # newer widget managers: jupyter-widgets/pythreejs#389 and #388).
            children=[three.PointLight(color="white", intensity=0.5, position=(0, 0, 0),
                                       shadow=three.LightShadow(camera=three.PerspectiveCamera()))],
        )
        # three.js turns 2π·rotateSpeed per view height dragged: at its default 1.0 a 130 px drag
        # in a 480 px view turned the face almost to profile (97°); at ROTATE_SPEED it turns 34°.
        self.controls = _OrbitControls(apply_page_state=self._apply_camera_report, controlling=self.three_camera,
                                       target=tuple(camera.target), rotateSpeed=ROTATE_SPEED)
        self.markers = three.Points(
            three.BufferGeometry(attributes={
                "position": attribute(to_browser(np.zeros((1, 3)))),
                "color": attribute(to_browser(np.zeros((1, 3)))),
            }),
            three.PointsMaterial(size=7, sizeAttenuation=False, vertexColors="VertexColors",
                                 depthTest=False),
            visible=False, frustumCulled=False, renderOrder=1,  # drawn after the mesh, over it
        )
        self.scene = three.Scene(children=[self.mesh, self.markers, self.three_camera,
                                           three.AmbientLight(color="white", intensity=0.3)],
                                 background="white")
        self.renderer = three.Renderer(
            scene=self.scene, camera=self.three_camera, controls=[self.controls], width=width,
            height=height, antialias=self._antialias,
            layout=widgets.Layout(grid_area="stack", width=f"{width}px", height=f"{height}px"),
        )
        self.three_camera.observe(self._on_three_camera, names=["position", "quaternion"])
        self.controls.observe(self._on_three_camera, names=["target"])

    def _build_canvas(self):
        width, height = self._size
        self.canvas = Canvas(width=width, height=height,
                             layout=widgets.Layout(grid_area="stack", width=f"{width}px", height=f"{height}px"))
        self.canvas.on_mouse_down(self.handle_mouse_down)
        self.canvas.on_mouse_move(self.handle_mouse_move)
        self.canvas.on_mouse_up(self.handle_mouse_up)
        self.canvas.on_mouse_out(self.handle_mouse_out)
        self.canvas.on_client_ready(self._on_client_ready)

    # ---------------------------------------------------------------- size
    @property
    def width(self) -> int:
        return self._size[0]

    @property
    def height(self) -> int:
        return self._size[1]

    @property
    def vertices(self) -> np.ndarray:
        """The mesh as last set, (V, 3) float64 world units (read-only view)."""
        view = self._vertices.view()
        view.setflags(write=False)
        return view

    @property
    def faces(self) -> np.ndarray:
        return self._faces

    # --------------------------------------------------------------- modes
    @traitlets.observe("mode")
    def _on_mode(self, change):
        self._capture.cancel()
        self._apply_mode()
        self.redraw()

    def _apply_mode(self):
        # The canvas sits on top: in view mode it must let the pointer through.
        if self.mode == "view":
            self.canvas.add_class(PASSTHROUGH_CLASS)
        else:
            self.canvas.remove_class(PASSTHROUGH_CLASS)
        self.controls.enabled = self.mode == "view"

    # -------------------------------------------------------------- camera
    def set_camera(self, camera: Camera) -> None:
        """Show the view of ``camera`` (its size is replaced by the viewport's)."""
        camera = as_camera(camera)
        camera = camera.with_size(*self._size)
        # No report of the page's orbit is applied while _syncing tells these writes from the page's.
        with self._camera_lock:
            self._syncing = True
            try:
                with self.three_camera.hold_sync():
                    self.three_camera.position = tuple(camera.position)
                    self.three_camera.quaternion = tuple(camera.quaternion)
                    self.three_camera.fov = camera.fov
                    self.three_camera.near = camera.near
                    self.three_camera.far = camera.far
                    self.three_camera.zoom = camera.zoom
                self.controls.target = tuple(camera.target)
            finally:
                self._syncing = False
            self.camera = camera

    def _apply_camera_report(self, set_state, sync_data):
        """Apply a page's report of the camera or orbit controls (``set_state(sync_data)``) under the camera lock.

        The page reports every orbit (the camera's position and quaternion,
        the controls' target), maybe on another kernel thread than
        :meth:`set_camera`'s, which tells its own writes from the page's by a
        flag: a report applied meanwhile was taken for the kernel's own and
        dropped, and strokes were then projected through a camera the page no
        longer showed. Under the lock the report waits for ``set_camera`` and
        then applies, so the kernel's camera is the page's last word.
        """
        with self._camera_lock:
            set_state(sync_data)

    def _camera_from_three(self) -> Camera:
        c = self.three_camera
        return Camera(np.array(c.position, float), np.array(c.quaternion, float), fov=c.fov,
                      width=self._size[0], height=self._size[1], near=c.near, far=c.far, zoom=c.zoom,
                      target=np.array(self.controls.target, float))

    def _on_three_camera(self, change):
        if self._syncing:
            return
        self.camera = self._camera_from_three()

    @traitlets.observe("camera")
    def _on_camera(self, change):
        self.redraw()
        self._dispatch("camera", change["new"])

    # ------------------------------------------------------------ geometry
    def set_vertices(self, vertices, flush: bool = False, live: bool = False) -> None:
        """Show the mesh at new positions (V, 3); pushes are throttled to ``fps``.

        The latest positions always arrive: a throttled push is delivered
        when the interval has passed (or at once with ``flush=True``).
        Overlays in world coordinates are redrawn at once: they are cheap,
        and the tools pass curve points computed from the same vertices.

        ``live=True`` (a frame of live posing) sends the positions only and
        has the browser recompute the normals (three.js
        ``computeVertexNormals``, the same area-weighted normals as
        :class:`~sketchrig_nb.normals.VertexNormals`): half the bytes, and
        no normals to compute here. Other pushes send our normals too, so
        the mesh a pose leaves on screen never depends on the browser's.
        """
        vertices = np.asarray(vertices, dtype=np.float64)
        if vertices.shape != self._vertices.shape:
            raise InputError(f"vertices must be {self._vertices.shape}, got shape {vertices.shape}")
        self._vertices = vertices.copy()
        self._push(self._vertices, bool(live))
        if flush:
            self._push.flush()

    def flush(self) -> None:
        """Deliver a throttled geometry push now."""
        self._push.flush()

    def _push_vertices(self, vertices, live=False):
        attributes = self.geometry.attributes
        normals = None if live else to_browser(self._normals(vertices))
        # Positions and normals are two messages; without the hold the page
        # may draw between them, which costs a whole extra frame in software GL.
        # Whether the positions go out at all is decided by the trait (see
        # _on_position_sent), not here. The throttle holds the geometry lock
        # around this call, so no page report of these attributes is applied
        # meanwhile (no acknowledgement between the message and its count, and
        # no hold_trait_notifications to catch the change, see
        # _GeometryAttribute), and no other push writes the trait.
        with self.renderer.hold():
            attributes["position"].array = to_browser(vertices)
            if live:
                # Processed after the position update (the page handles a kernel's
                # messages in order), so the normals are those of these positions.
                self.geometry.exec_three_obj_method("computeVertexNormals")
            else:
                attributes["normal"].array = normals
        self.bytes_sent += vertices.size * 4 + (0 if live else normals.nbytes)

    def set_colors(self, colors=None) -> None:
        """Per-vertex colours (V, 3) uint8; ``None`` restores the skin tone."""
        colors = np.tile(np.array(BASE_COLOR, np.uint8), (len(self._vertices), 1)) if colors is None \
            else np.asarray(colors)
        if colors.shape != self._vertices.shape:
            raise InputError(f"colors must be {self._vertices.shape} RGB, got shape {colors.shape}")
        self._colors = colors.astype(np.uint8)
        with self._geometry_lock:  # never while the page's report of this attribute is applied (_GeometryAttribute)
            self.geometry.attributes["color"].array = to_browser(self._colors / 255.0)

    def set_markers(self, points=None, colors=None, size: float = 7.0) -> None:
        """Draw world points (n, 3) as squares of ``size`` pixels, never hidden by the mesh.

        The square's centre is the point's projection, which makes markers
        a precise check that the Python camera matches the screen.
        """
        if points is None or len(points) == 0:
            self.markers.visible = False
            return
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        colors = np.tile([255, 0, 0], (len(points), 1)) if colors is None else np.asarray(colors)
        geometry = self.markers.geometry
        with self._geometry_lock:  # never while the page's report of these attributes is applied (_GeometryAttribute)
            geometry.attributes["position"].array = to_browser(points)
            geometry.attributes["color"].array = to_browser(np.asarray(colors, float).reshape(-1, 3) / 255.0)
        self.markers.material.size = float(size)
        self.markers.visible = True

    # ------------------------------------------------------------ overlays
    def set_overlays(self, layer: str, overlays) -> None:
        """Replace one named layer of overlays (a list of :class:`Overlay`) and redraw."""
        self._overlays[layer] = [item for item in overlays if item is not None]
        self.redraw()

    def overlays(self, layer: str | None = None) -> list:
        """The overlays of one layer, or of all layers in drawing order."""
        if layer is not None:
            return list(self._overlays.get(layer, []))
        return [item for items in self._overlays.values() for item in items]

    def overlay_pixels(self, overlay: Overlay) -> np.ndarray:
        """Where an overlay is drawn now: (n, 2) pixels, points behind the eye dropped."""
        points = np.asarray(overlay.points, dtype=np.float64)
        if points.shape[1] == 2:
            return points
        pixels, depth = self.camera.project(points)
        return pixels[depth > 0]

    def _hold(self):
        """Batch drawing commands for this canvas into one message (see :func:`forget_current_canvas`)."""
        forget_current_canvas()
        return hold_canvas()

    def _on_client_ready(self):
        # A view of the canvas appeared (displayed, or the page reloaded): it starts blank.
        self.redraw()

    def redraw(self) -> None:
        """Clear the sketch layer and draw every overlay from the current camera."""
        with self._hold():
            self.canvas.clear()
            for overlay in self.overlays():
                self._draw(overlay)
            if self._capture.active:
                self._draw(Overlay(self._capture.points, self.stroke_color))

    def _draw(self, overlay: Overlay):
        pixels = self.overlay_pixels(overlay)
        if len(pixels) < 2:
            return
        if overlay.closed:
            pixels = np.vstack([pixels, pixels[:1]])
        self.canvas.stroke_style = overlay.color
        self.canvas.line_width = overlay.width
        self.canvas.line_cap = "round"
        self.canvas.line_join = "round"
        self.canvas.set_line_dash([6, 4] if overlay.dashed else [])
        self.canvas.stroke_lines(pixels)
        # A dot at the start shows the curve's direction.
        self.canvas.fill_style = overlay.color
        self.canvas.fill_circle(float(pixels[0, 0]), float(pixels[0, 1]), overlay.width * 1.2)

    # -------------------------------------------------------------- events
    def on_stroke(self, callback, event: str = "end", remove: bool = False) -> None:
        """Register ``callback`` for strokes.

        ``event`` is ``"start"`` (callback(x, y)), ``"move"`` (callback(raw
        (n, 2) pixels so far)) or ``"end"`` (callback(smoothed (m, 2)
        pixels)); ``"camera"`` gives callback(Camera) after a view change;
        ``"ready"`` gives callback() when the browser acknowledged the last
        geometry, so producers of frames can wait for it.
        """
        if event not in self._callbacks:
            raise InputError(f"event must be one of {sorted(self._callbacks)}, got {event!r}")
        if remove:
            self._callbacks[event].remove(callback)
        else:
            self._callbacks[event].append(callback)

    def _dispatch(self, event, *args):
        for callback in list(self._callbacks[event]):
            try:
                callback(*args)
            except Exception as error:  # noqa: BLE001 - reported, never raised into the comm
                if self.on_error is None:
                    raise
                self.on_error(error)

    def handle_mouse_down(self, x, y):
        """Canvas pixels of a press: starts a stroke in sketch mode."""
        if self.mode != "sketch":
            return
        self._capture.down(x, y)
        self._dispatch("start", float(x), float(y))

    def handle_mouse_move(self, x, y):
        """Canvas pixels of a pointer move: extends and draws the stroke in progress."""
        if not self._capture.active:
            return
        previous = self._capture.points[-1]
        if not self._capture.move(x, y):
            return
        with self._hold():
            self.canvas.stroke_style = self.stroke_color
            self.canvas.line_width = 2.5
            self.canvas.line_cap = "round"
            self.canvas.set_line_dash([])
            self.canvas.stroke_line(float(previous[0]), float(previous[1]), float(x), float(y))
        self._dispatch("move", self._capture.points)

    def handle_mouse_up(self, x, y):
        """Canvas pixels of a release: ends the stroke and hands it to the tool."""
        if not self._capture.active:
            return
        stroke = self._capture.up(x, y)
        self.redraw()
        if stroke is not None:
            self._dispatch("end", stroke)

    def handle_mouse_out(self, x, y):
        """The pointer left the canvas: the release will never arrive, so end the stroke here."""
        self.handle_mouse_up(x, y)

    def drag(self, points) -> None:
        """Replay a whole stroke (n, 2) as down, moves and up: for scripts and tests."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        self.handle_mouse_down(*points[0])
        for point in points[1:-1]:
            self.handle_mouse_move(*point)
        self.handle_mouse_up(*points[-1])

    # ------------------------------------------------------------- picture
    def snapshot(self, **kwargs) -> np.ndarray:
        """A static picture (H, W, 3) uint8 of the mesh and world overlays, without a browser."""
        curves = [{"points": np.asarray(o.points), "color": _rgb(o.color), "width": max(int(o.width), 1)}
                  for o in self.overlays() if np.asarray(o.points).shape[1] == 3]
        strokes = [{"points": np.asarray(o.points), "color": _rgb(o.color), "width": max(int(o.width), 1)}
                   for o in self.overlays() if np.asarray(o.points).shape[1] == 2]
        return snapshot(self._vertices, self._faces, self.camera, curves=curves, strokes=strokes,
                        vertex_colors=self._colors, **kwargs)

    def _repr_mimebundle_(self, **kwargs):
        # A saved notebook opened without a widget manager shows this picture.
        bundle = super()._repr_mimebundle_(**kwargs)
        bundle["image/png"] = _png_data(self.snapshot())
        return bundle
