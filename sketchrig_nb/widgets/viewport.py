"""A pythreejs view of a mesh with an ipycanvas sketch layer exactly over it.

The renderer and the transparent canvas share one ``GridBox`` cell (both
``grid_area='stack'``, the same pixel size), so a canvas pixel is a
renderer pixel and :class:`~sketchrig_nb.camera.Camera` projections land on
what is drawn. In *view* mode the canvas gets a CSS class with
``pointer-events: none`` and OrbitControls receives the drag; the Python
camera is rebuilt from the position, quaternion and target that
OrbitControls sends back when a drag ends (``matrixWorld`` stays identity on
the Python side, so we never read it).

The page's scene is the world moved so that the camera's orbit target is
three.js's origin (:attr:`Viewport.origin`). three.js r97's OrbitControls
start with a target of (0, 0, 0) and end their constructor with
``update()``, which turns the camera to look at it; pythreejs sets the
model's target only afterwards and never calls ``update()`` again until the
first drag or wheel. With the target anywhere else, the page showed the
face turned towards the origin until the first orbit (21 px off on the demo
face, whose target is 1 unit below the origin) while every stroke was
projected through the camera the kernel set.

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
from ._webgl import RendererProbe

__all__ = ["Viewport", "Overlay", "to_browser", "COLORS", "default_camera"]

#: Most geometry pushes per second under software WebGL (each frame then costs the CPU the kernel shares).
SOFTWARE_FPS = 10.0
#: OrbitControls' rotateSpeed: a drag over the whole view height turns the camera 0.35 turn (126°).
ROTATE_SPEED = 0.35
PASSTHROUGH_CLASS = "sketchrig-passthrough"
VIEWPORT_CLASS = "sketchrig-viewport"
# pythreejs leaves its <canvas> inline, so the line box under it made the view 3 px taller than its
# box (483 px in 480), and the box showed scrollbars; as a block it is exactly the renderer's size.
_STYLE = (f"<style>.{PASSTHROUGH_CLASS} {{ pointer-events: none !important; }} "
          f".{VIEWPORT_CLASS} .jupyter-threejs canvas {{ display: block; }}</style>")
#: Most times a second the stroke in progress is drawn; the moves between two drawings go as one polyline.
INK_RATE = 60.0


def _camera_moved(shown: Camera, kept: Camera, pixels: float = 0.05) -> bool:
    """Whether ``shown`` projects the target or a point beside it more than ``pixels`` from where ``kept`` does."""
    forward = np.asarray(kept.target, float) - np.asarray(kept.position, float)
    side = np.cross(forward, (0.0, 1.0, 0.0))
    probes = np.stack([kept.target, np.asarray(kept.target, float) + 0.25 * side])
    return bool(np.abs(shown.project(probes)[0] - kept.project(probes)[0]).max() > pixels)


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
        slow page gets fewer updates rather than a growing queue. At most
        :data:`SOFTWARE_FPS` under software WebGL.
    antialias : bool
        Multisampled edges; turned off when the page reports software WebGL.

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
        self._ink = []                         # pen positions not drawn yet (handle_mouse_move)
        self._ink_throttle = Throttle(self._draw_ink, 1.0 / INK_RATE)
        self._callbacks = {"start": [], "move": [], "end": [], "camera": [], "ready": [], "shown": [], "software": []}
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
        self._sent_tag = None  # the tag of the last positions sent, until the page reports them applied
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
                                flex="0 0 auto", overflow="hidden")
        # The renderer sits in a box of its own, so that a new view of it (see _on_renderer_name)
        # leaves the canvas's view alone.
        self._renderer_box = widgets.Box([self.renderer], layout=widgets.Layout(
            grid_area="stack", width=f"{width}px", height=f"{height}px"))
        self.probe = RendererProbe(layout=widgets.Layout(grid_area="stack", width="0px", height="0px"))
        self.probe.observe(self._on_renderer_name, names="renderer")
        super().__init__(children=[style, self.probe, self._renderer_box, self.canvas], layout=layout, **kwargs)
        self.add_class(VIEWPORT_CLASS)  # for pages and browser tests to find the view
        self.camera = camera
        #: The view the viewport was made with: :meth:`reset_view` returns to it.
        self.start_camera = camera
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
        #: The world point at three.js's origin: the page shows the world moved by -origin (see the module's
        #: docstring), so that OrbitControls' first look at (0, 0, 0) is a look at the camera's target.
        self.origin = np.array(camera.target, dtype=np.float64)
        shown = camera.translated(-self.origin)
        self.three_camera = _Camera(
            apply_page_state=self._apply_camera_report, fov=camera.fov, aspect=width / height, near=camera.near,
            far=camera.far, zoom=camera.zoom,
            position=tuple(shown.position), quaternion=tuple(shown.quaternion),
            # A light that moves with the camera: the face stays lit from the front as you orbit.
            # Its shadow model comes from here, never cast: left 'uninitialized', pythreejs builds
            # it in the page from the three.js object, which logs "Error setting state: t.on is
            # not a function" on every page load (shadow models made in the page fail with
            # newer widget managers: jupyter-widgets/pythreejs#389 and #388).
            children=[three.PointLight(color="white", intensity=0.5, position=(0, 0, 0),
                                       shadow=three.LightShadow(camera=three.PerspectiveCamera()))],
        )
        self.markers = three.Points(
            three.BufferGeometry(attributes={
                "position": attribute(to_browser(np.zeros((1, 3)))),
                "color": attribute(to_browser(np.zeros((1, 3)))),
            }),
            three.PointsMaterial(size=7, sizeAttenuation=False, vertexColors="VertexColors",
                                 depthTest=False),
            visible=False, frustumCulled=False, renderOrder=1,  # drawn after the mesh, over it
        )
        # Everything in world coordinates sits in one group, moved by -origin.
        self.world = three.Group(children=[self.mesh, self.markers], position=tuple(-self.origin))
        self.scene = three.Scene(children=[self.world, self.three_camera,
                                           three.AmbientLight(color="white", intensity=0.3)],
                                 background="white")
        self.three_camera.observe(self._on_three_camera, names=["position", "quaternion"])
        self._build_renderer(shown.target)

    def _build_renderer(self, target):
        """The renderer and its orbit controls (about ``target`` in the page's frame), antialiased or not.

        ``target`` is the origin (see :attr:`origin`): the controls' constructor turns the camera
        towards (0, 0, 0) before pythreejs gives them their target.
        """
        width, height = self._size
        # three.js turns 2π·rotateSpeed per view height dragged: at its default 1.0 a 130 px drag
        # in a 480 px view turned the face almost to profile (97°); at ROTATE_SPEED it turns 34°.
        self.controls = _OrbitControls(apply_page_state=self._apply_camera_report, controlling=self.three_camera,
                                       target=tuple(target), rotateSpeed=ROTATE_SPEED)
        self.renderer = three.Renderer(
            scene=self.scene, camera=self.three_camera, controls=[self.controls], width=width,
            height=height, antialias=self._antialias,
            layout=widgets.Layout(width=f"{width}px", height=f"{height}px"),
        )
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

    # ------------------------------------------------------ software WebGL
    @property
    def software_gl(self) -> bool:
        """Whether the page reported a software WebGL renderer (SwiftShader, llvmpipe)."""
        return self.probe.software

    def _on_renderer_name(self, change):
        """Under software WebGL, antialiasing off and fewer geometry pushes; with a GPU, nothing changes."""
        if not self.probe.software:
            return
        if self._antialias:
            self._replace_renderer(antialias=False)
        self._push.interval = max(self._push.interval, 1.0 / SOFTWARE_FPS)
        self._dispatch("software", self.probe.renderer)

    def _replace_renderer(self, antialias: bool) -> None:
        """A new renderer (and orbit controls) in place of the one shown.

        three.js reads ``antialias`` only when it makes a WebGL context
        (mrdoob/three.js#8265), and pythreejs only when it makes a view of a
        renderer. The controls are new too: taking the old view down disposes
        of its controls' three.js objects, which a new view of the same models
        would share (the orbit then stopped).
        """
        # Under both locks: no push holds the old renderer's autorender, no orbit report lands meanwhile.
        with self._geometry_lock, self._camera_lock:
            old_renderer, old_controls = self.renderer, self.controls
            old_controls.unobserve(self._on_three_camera, names=["target"])
            self._antialias = bool(antialias)
            # The new controls' constructor will turn the camera towards the page's origin: put the
            # camera's target there first (a pan may have moved it), then make them.
            self._show_camera(self.camera)
            self._build_renderer((0.0, 0.0, 0.0))
            self._apply_mode()
            self._renderer_box.children = (self.renderer,)
            old_renderer.close()
            old_controls.close()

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
        with self._camera_lock:
            self._show_camera(camera)
            self.camera = camera

    def _show_camera(self, camera: Camera) -> None:
        """Write ``camera`` to the page, its target at the page's origin (:attr:`origin` becomes the target).

        The world group, the camera and the controls' target are three messages: the renderer
        holds its frames until all are out, so no frame mixes the old frame and the new one.
        No report of the page's orbit is applied meanwhile (the caller holds the camera lock),
        and ``_syncing`` tells these writes from the page's.
        """
        self._syncing = True
        try:
            self.origin = np.array(camera.target, dtype=np.float64)
            shown = camera.translated(-self.origin)
            with self.renderer.hold():
                self.world.position = tuple(-self.origin)
                with self.three_camera.hold_sync():
                    self.three_camera.position = tuple(shown.position)
                    self.three_camera.quaternion = tuple(shown.quaternion)
                    self.three_camera.fov = camera.fov
                    self.three_camera.near = camera.near
                    self.three_camera.far = camera.far
                    self.three_camera.zoom = camera.zoom
                self.controls.target = tuple(shown.target)
        finally:
            self._syncing = False

    def reset_view(self) -> None:
        """Bring the camera back to the view the viewport started with."""
        self.set_camera(self.start_camera)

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
        shown = Camera(np.array(c.position, float), np.array(c.quaternion, float), fov=c.fov,
                       width=self._size[0], height=self._size[1], near=c.near, far=c.far, zoom=c.zoom,
                       target=np.array(self.controls.target, float))
        return shown.translated(self.origin)

    def _on_three_camera(self, change):
        if self._syncing:
            return
        if self.mode == "view":
            self.camera = self._camera_from_three()
            return
        # Outside view mode nobody orbits: a report is the page's own doing (new orbit controls turn
        # the camera as they are made, as after the software-WebGL renderer swap), and strokes are
        # projected through the kernel's camera. So the kernel's camera is shown again, unless the
        # report only differs by the page's float32 round-off (which would echo back and forth).
        if _camera_moved(self._camera_from_three(), self.camera):
            self._show_camera(self.camera)

    @traitlets.observe("camera")
    def _on_camera(self, change):
        self.redraw()
        self._dispatch("camera", change["new"])

    # ------------------------------------------------------------ geometry
    def set_vertices(self, vertices, flush: bool = False, live: bool = False, tag=None) -> None:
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

        ``tag`` (any value but None) is handed to the ``"shown"`` listeners
        once the page reports these positions applied, so a producer can
        tell which of its frames reached the screen, and when. Positions a
        newer call replaced before they went are never shown: their tag is
        dropped with them.
        """
        vertices = np.asarray(vertices, dtype=np.float64)
        if vertices.shape != self._vertices.shape:
            raise InputError(f"vertices must be {self._vertices.shape}, got shape {vertices.shape}")
        self._vertices = vertices.copy()
        self._push(self._vertices, bool(live), tag)
        if flush:
            self._push.flush()

    def flush(self) -> None:
        """Deliver a throttled geometry push now."""
        self._push.flush()

    def _push_vertices(self, vertices, live=False, tag=None):
        attributes = self.geometry.attributes
        sent = self.sent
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
        if self.sent > sent:  # the positions went (equal ones send nothing): theirs is the tag to report
            self._sent_tag = tag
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
        geometry, so producers of frames can wait for it; ``"shown"`` gives
        callback(tag) then, with the ``tag`` of the positions acknowledged
        (see :meth:`set_vertices`; none for untagged ones); ``"software"`` gives
        callback(renderer name) when the page turned out to draw with software
        WebGL (antialiasing is then off and pushes are fewer).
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
        self._ink_throttle.cancel()
        self._ink = [(float(x), float(y))]
        self._dispatch("start", float(x), float(y))

    def handle_mouse_move(self, x, y):
        """Canvas pixels of a pointer move: extends the stroke in progress and draws it (throttled).

        The cost is the same for every move of a drag, however long: the
        capture is bounded (:class:`StrokeCapture`), and the ink since the
        last drawing goes to the canvas as one polyline at most
        :data:`INK_RATE` times a second.
        """
        if not self._capture.active:
            return
        if not self._capture.move(x, y):
            return
        with self._ink_throttle.lock:
            self._ink.append((float(x), float(y)))
        self._ink_throttle()
        if self._callbacks["move"]:
            self._dispatch("move", self._capture.points)

    def _draw_ink(self):
        """Draw the pen's path since the last call as one polyline (the stroke in progress)."""
        if len(self._ink) < 2:
            return
        ink, self._ink = self._ink, self._ink[-1:]
        with self._hold():
            self.canvas.stroke_style = self.stroke_color
            self.canvas.line_width = 2.5
            self.canvas.line_cap = "round"
            self.canvas.line_join = "round"
            self.canvas.set_line_dash([])
            self.canvas.stroke_lines(np.array(ink))

    def handle_mouse_up(self, x, y):
        """Canvas pixels of a release: ends the stroke and hands it to the tool."""
        if not self._capture.active:
            return
        stroke = self._capture.up(x, y)
        self._ink_throttle.cancel()
        self._ink = []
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
