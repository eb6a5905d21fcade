"""Widgets without a browser: drive the tools with synthetic pointer events, assert on core state."""
from __future__ import annotations

import json

import numpy as np
import pytest
import traitlets
from browser_app.app import sheet_face  # the small test face the browser page uses too

from sketchrig_nb import BlendShapeRig
from sketchrig_nb.curves import orient_like, polyline_length, resample
from sketchrig_nb.io import load_curves, load_rig, save_curves
from sketchrig_nb.widgets import PosingTool, Viewport
from sketchrig_nb.widgets._events import StrokeCapture, Throttle, smooth_stroke
from sketchrig_nb.widgets.viewport import BASE_COLOR, PASSTHROUGH_CLASS, Overlay, to_browser

# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def rig():
    return sheet_face()


def feature_pixels(tool, y, x_range=(-0.4, 0.4)):
    """Pixels of the rest mesh's vertices along the row nearest height ``y``, left to right."""
    vertices = tool.rig.rest_vertices
    row = vertices[:, 1][np.argmin(np.abs(vertices[:, 1] - y))]
    ids = np.flatnonzero((vertices[:, 1] == row) & (vertices[:, 0] >= x_range[0]) & (vertices[:, 0] <= x_range[1]))
    ids = ids[np.argsort(vertices[ids, 0])]
    return tool.camera.project(vertices[ids])[0]


def drag(target, points, steps_per_segment=1):
    """Pointer down, moves and up through ``points`` (canvas pixels), as the canvas sends them."""
    points = np.asarray(points, dtype=float)
    viewport = target.viewport if hasattr(target, "viewport") else target
    viewport.handle_mouse_down(*points[0])
    for p, q in zip(points[:-1], points[1:]):
        for t in np.linspace(0, 1, steps_per_segment + 1)[1:]:
            viewport.handle_mouse_move(*(p + t * (q - p)))
    viewport.handle_mouse_up(*points[-1])


def stroke_error(tool, curve, stroke, x):
    """Mean pixel distance between the posed curve and the stroke, both resampled alike."""
    pixels = tool.camera.project(curve.points(tool.rig.deform(x)))[0]
    wanted = resample(stroke, len(pixels))
    if np.linalg.norm(wanted[0] - pixels[0]) > np.linalg.norm(wanted[-1] - pixels[0]):
        wanted = wanted[::-1]
    return float(np.linalg.norm(resample(pixels, len(pixels)) - wanted, axis=1).mean())


def eq2_energy(tool, curve, stroke, x_start, x):
    """Eq. 2 with the paper's pairing: targets at the reference's start depths, by arc length."""
    start = curve.points(tool.rig.deform(x_start))
    pixels = tool.camera.project(start)[0]
    wanted = resample(orient_like(stroke, pixels), len(start))
    targets = tool.camera.unproject(wanted, tool.camera.distances(start))
    return float(np.linalg.norm(curve.points(tool.rig.deform(x)) - targets, axis=1).sum())


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


# --------------------------------------------------------------------------- events
def test_stroke_capture_smooths_and_ignores_clicks():
    capture = StrokeCapture()
    capture.down(10, 10)
    rng = np.random.default_rng(0)
    for x in range(11, 60):
        capture.move(x, 10 + rng.normal(0, 0.8))
    stroke = capture.up(60, 10)
    assert stroke.shape[1] == 2 and len(stroke) > 10
    assert np.allclose(stroke[0], [10, 10]) and np.allclose(stroke[-1], [60, 10])
    assert np.std(stroke[1:-1, 1] - 10) < 0.8  # jitter reduced
    capture.down(5, 5)
    assert capture.up(6, 5) is None  # a click is not a stroke
    assert capture.up(1, 1) is None  # no stroke in progress


def test_stroke_capture_of_100000_moves_keeps_a_bounded_stroke_along_its_whole_length():
    """Issue 26: a drag's moves each cost the same; the stroke kept is thinned evenly, ends exact."""
    capture = StrokeCapture(max_points=256)
    capture.down(0, 0)
    moves = 100_000
    lengths = []
    for i in range(1, moves + 1):
        capture.move(i * 0.01, np.sin(i * 1e-3))
        lengths.append(len(capture))
    assert max(lengths) <= 256
    points = capture.points
    assert np.array_equal(points[0], [0, 0]) and np.allclose(points[-1], [moves * 0.01, np.sin(moves * 1e-3)])
    gaps = np.diff(points[:, 0])
    assert (gaps > 0).all() and gaps.max() < 4 * moves * 0.01 / 256   # spread along the whole stroke
    assert capture.up() is not None


def test_thin_points_keeps_the_ends_and_leaves_short_or_malformed_input_alone():
    from sketchrig_nb.widgets._events import thin_points

    long = np.random.default_rng(3).uniform(0, 100, size=(100_000, 2))
    thinned = thin_points(long, 1000)
    assert len(thinned) == 1000 and np.array_equal(thinned[[0, -1]], long[[0, -1]])
    short = [[1, 2], [3, 4]]
    assert thin_points(short, 1000) is short
    ragged = [[1, 2], [3]]
    assert thin_points(ragged) is ragged


def _moves_along(n, centre=(200, 150), radius=(80, 40)):
    t = np.linspace(0, 2 * np.pi, n)
    return np.c_[centre[0] + radius[0] * np.cos(t) + 3 * np.sin(997 * t), centre[1] + radius[1] * np.sin(t)]


def test_a_100000_move_drag_is_handled_with_bounded_work_per_move(rig):
    """Issue 26: a 100,000-move live target drag in under 5 s of CPU; what each move hands on is bounded."""
    import time

    from sketchrig_nb.widgets._events import MAX_STROKE_POINTS

    tool = PosingTool(rig, width=400, height=300, live=True)
    drag(tool, feature_pixels(tool, -0.4), 3)
    tool.mode = "target"
    handed = []
    tool.viewport.on_stroke(lambda raw: handed.append(len(raw)), "move")
    lip = feature_pixels(tool, -0.4) + [0, 20]
    points = np.vstack([np.linspace(lip[0], lip[-1], 50_000), np.linspace(lip[-1], lip[0], 50_000)])
    start = time.process_time()
    drag(tool, points)
    seconds = time.process_time() - start
    assert tool.error == "" and tool.message.startswith("Posed") and tool.pose[0] > 0.1
    assert len(handed) == len(points) - 2 and max(handed) <= MAX_STROKE_POINTS
    assert seconds < 5, f"a 100,000-move drag took {seconds:.1f} s of CPU"


def test_a_100000_point_lasso_selects_in_bounded_time(rig):
    import time

    from sketchrig_nb.widgets import ArticulationTool

    tool = ArticulationTool(rig, width=400, height=300)
    lasso = _moves_along(100_000)
    start = time.process_time()
    drag(tool, lasso)
    dragged = time.process_time() - start
    assert tool.error == "" and tool.general is not None and tool.mode == "specific"
    selected = tool.general.vertex_ids
    tool.mode = "general"
    start = time.process_time()
    tool.set_general_lasso(lasso)                         # the API's lasso is thinned the same way
    assert time.process_time() - start < 5 and dragged < 5
    assert abs(len(tool.general.vertex_ids) - len(selected)) <= 0.02 * len(selected)


def test_smooth_stroke_keeps_straight_lines_straight():
    line = np.column_stack([np.linspace(0, 100, 51), np.full(51, 20.0)])
    assert np.allclose(smooth_stroke(line)[:, 1], 20.0)


def test_throttle_drops_intermediate_calls_but_delivers_the_last():
    clock, seen = FakeClock(), []
    throttle = Throttle(seen.append, 0.1, clock=clock)
    assert throttle(1)
    for value in (2, 3, 4):
        clock.now += 0.01
        assert not throttle(value)
    assert seen == [1] and throttle.pending
    throttle.flush()
    assert seen == [1, 4] and not throttle.pending
    clock.now += 0.2
    assert throttle(5) and seen == [1, 4, 5]


def test_throttle_interval_counts_from_the_end_of_a_slow_call():
    clock = FakeClock()

    def slow(_):
        clock.now += 0.5  # the call itself takes longer than the interval

    throttle = Throttle(slow, 0.1, clock=clock)
    throttle(1)
    clock.now += 0.05
    assert not throttle(2)  # the kernel gets time to drain queued events


# --------------------------------------------------------------------------- viewport
def test_viewport_buffers_are_float32_and_normals_unit(rig):
    viewport = Viewport(rig.rest_vertices, rig.faces, width=320, height=240)
    position = viewport.geometry.attributes["position"].array
    normal = viewport.geometry.attributes["normal"].array
    assert position.dtype == np.float32 and normal.dtype == np.float32
    assert viewport.geometry.index.array.dtype == np.uint32
    assert np.allclose(np.linalg.norm(normal, axis=1), 1, atol=1e-5)
    # The sheet faces +z: its normals point at the camera in front of it.
    assert np.all(normal[:, 2] > 0.5)
    assert to_browser(np.zeros((2, 3))).flags["C_CONTIGUOUS"]


def test_viewport_pushes_are_throttled_and_latest_wins(rig):
    viewport = Viewport(rig.rest_vertices, rig.faces, width=320, height=240, fps=30)
    clock = FakeClock()
    viewport._push.clock = clock
    viewport._push._last = -1.0
    before = viewport.pushes
    frames = [rig.deform(np.array([a, 0, 0])) for a in np.linspace(0, 1, 10)]
    for frame in frames:
        viewport.set_vertices(frame)
        clock.now += 0.001
    assert viewport.pushes == before + 1  # ten updates in 10 ms: one push now ...
    viewport.flush()
    assert viewport.pushes == before + 2  # ... and the latest when the interval ends
    assert np.allclose(viewport.geometry.attributes["position"].array, frames[-1], atol=1e-6)
    # Normals were recomputed for the moved mesh.
    moved = viewport.geometry.attributes["normal"].array
    assert not np.allclose(moved, Viewport(rig.rest_vertices, rig.faces).geometry.attributes["normal"].array)


def test_viewport_modes_route_the_pointer(rig):
    viewport = Viewport(rig.rest_vertices, rig.faces, width=320, height=240)
    assert PASSTHROUGH_CLASS not in viewport.canvas._dom_classes and not viewport.controls.enabled
    viewport.mode = "view"
    assert PASSTHROUGH_CLASS in viewport.canvas._dom_classes and viewport.controls.enabled
    strokes = []
    viewport.on_stroke(strokes.append)
    drag(viewport, [[10, 10], [50, 50]], 5)
    assert strokes == []  # no sketching in view mode
    viewport.mode = "sketch"
    drag(viewport, [[10, 10], [50, 50]], 5)
    assert len(strokes) == 1


def test_viewport_camera_follows_orbit_controls_and_overlays_reproject(rig):
    viewport = Viewport(rig.rest_vertices, rig.faces, width=320, height=240)
    camera = viewport.camera
    # The quaternion we set at creation is the one on screen (OrbitControls never sends its first lookAt).
    assert np.allclose(viewport.three_camera.quaternion, camera.quaternion)
    assert viewport.three_camera.aspect == pytest.approx(320 / 240)
    points = rig.rest_vertices[:50]
    viewport.set_overlays("test", [Overlay(points)])
    before = viewport.overlay_pixels(viewport.overlays("test")[0])
    orbited = camera.orbit(azimuth=25, elevation=10)
    # What OrbitControls sends back at the end of a drag in view mode: position, quaternion, target, in
    # the page's frame (the world moved by -viewport.origin, the camera's target).
    assert np.allclose(viewport.origin, camera.target) and np.allclose(viewport.controls.target, 0)
    shown = orbited.translated(-viewport.origin)
    viewport.mode = "view"
    with viewport.three_camera.hold_trait_notifications():
        viewport.three_camera.position = tuple(shown.position)
        viewport.three_camera.quaternion = tuple(shown.quaternion)
    assert viewport.camera == orbited.with_size(320, 240)
    after = viewport.overlay_pixels(viewport.overlays("test")[0])
    assert np.allclose(after, orbited.project(points)[0])
    assert np.abs(after - before).max() > 5


def test_outside_view_mode_the_kernels_camera_stays_the_one_shown(rig):
    """A page report in sketch mode (new orbit controls turning the camera) is undone, not adopted."""
    viewport = Viewport(rig.rest_vertices, rig.faces, width=320, height=240)
    camera = viewport.camera
    assert viewport.mode == "sketch"
    turned = camera.orbit(elevation=1.3).translated(-viewport.origin)     # about 20 px at this size
    viewport.three_camera.quaternion = tuple(turned.quaternion)
    assert viewport.camera == camera                                      # strokes still project through it
    assert np.allclose(viewport.three_camera.quaternion, camera.quaternion)   # and the page shows it again
    # The page's float32 round-off is neither adopted nor echoed back.
    rounded = np.array(camera.quaternion, np.float32).astype(float)
    viewport.three_camera.quaternion = tuple(rounded)
    assert viewport.camera == camera and np.allclose(viewport.three_camera.quaternion, rounded)


def test_viewport_set_camera_updates_three(rig):
    viewport = Viewport(rig.rest_vertices, rig.faces, width=300, height=200)
    camera = viewport.camera.orbit(azimuth=-30)
    viewport.set_camera(camera)
    assert np.allclose(viewport.three_camera.position, camera.position - camera.target)
    assert np.allclose(viewport.three_camera.quaternion, camera.quaternion)
    # The page's origin is the camera's target, whatever it is: OrbitControls' first look is at (0, 0, 0).
    panned = camera.translated([0.3, -0.2, 0.1])
    viewport.set_camera(panned)
    assert np.allclose(viewport.origin, panned.target) and viewport.controls.target == (0.0, 0.0, 0.0)
    assert np.allclose(viewport.world.position, -panned.target)
    assert np.allclose(viewport.three_camera.position, camera.position - camera.target)
    assert viewport._camera_from_three() == panned
    assert viewport.camera.width == 300 and viewport.camera.height == 200


def test_viewport_static_picture(rig):
    import base64
    import io

    from PIL import Image

    viewport = Viewport(rig.rest_vertices, rig.faces, width=160, height=120)
    bundle = viewport._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
    image = np.array(Image.open(io.BytesIO(base64.b64decode(bundle["image/png"]))).convert("RGB"))
    assert np.array_equal(image, viewport.snapshot())
    # The face is where the camera puts it: the drawn pixels' box is the projected vertices' box.
    pixels = viewport.camera.project(rig.rest_vertices)[0]
    drawn = np.argwhere(np.abs(image.astype(int) - 255).sum(axis=2) > 30)
    (top, left), (bottom, right) = drawn.min(axis=0), drawn.max(axis=0) + 1
    assert np.allclose([left, top, right, bottom], [*pixels.min(axis=0), *pixels.max(axis=0)], atol=1.5)
    # A camera turned away shows it elsewhere: the picture follows the camera, not a fixed frame.
    viewport.set_camera(_shifted(viewport.camera, [0.3, 0, 0]))
    moved = viewport.snapshot()
    shifted = viewport.camera.project(rig.rest_vertices)[0]
    drawn = np.argwhere(np.abs(moved.astype(int) - 255).sum(axis=2) > 30)
    assert abs(drawn[:, 1].min() - shifted[:, 0].min()) < 1.5 and abs(drawn[:, 1].min() - left) > 5


def _shifted(camera, offset):
    """The same camera moved by ``offset`` (world units), looking the same way."""
    from sketchrig_nb.camera import Camera

    return Camera(camera.position + offset, camera.quaternion, fov=camera.fov, width=camera.width,
                  height=camera.height, near=camera.near, far=camera.far, zoom=camera.zoom,
                  target=camera.target + offset)


# --------------------------------------------------------------------------- posing tool
@pytest.fixture
def tool(rig):
    return PosingTool(rig, width=400, height=300, live=False)


class _RecordingShell:
    """Stands in for IPython's shell: every display() and publish ends up in ``shown``."""

    def __init__(self):
        self.shown = []
        self.display_formatter = self
        self.display_pub = self

    def format(self, obj, include=None, exclude=None):
        self.shown.append(obj)
        return {"text/plain": repr(obj)}, {}

    def publish(self, data, metadata=None, **kwargs):
        self.shown.append(data)


def test_constructor_never_displays(rig, monkeypatch, capsys):
    from IPython.core.interactiveshell import InteractiveShell
    from IPython.display import display  # the binding a module-level import makes

    from sketchrig_nb.widgets import ArticulationTool

    # Every display path of IPython goes through InteractiveShell.instance() (or prints without a
    # shell), however display was imported: record there, and check stdout too.
    shell = _RecordingShell()
    monkeypatch.setattr(InteractiveShell, "initialized", classmethod(lambda cls: True))
    monkeypatch.setattr(InteractiveShell, "instance", classmethod(lambda cls, *a, **k: shell))
    display("probe")  # the recorder sees a display: this test can fail
    assert shell.shown[:1] == ["probe"]
    shell.shown.clear()
    PosingTool(rig, width=200, height=150)
    ArticulationTool(rig, width=200, height=150)
    Viewport(rig.rest_vertices, rig.faces, width=100, height=80)
    assert shell.shown == [], f"a constructor displayed {shell.shown!r}"
    assert capsys.readouterr().out == ""


def test_reference_stroke_makes_a_curve_on_the_surface(tool):
    stroke = feature_pixels(tool, -0.4)
    drag(tool, stroke, 3)
    curve = tool.reference
    assert curve is not None and len(curve) >= 8 and tool.error == ""
    # Its anchors lie on the mesh and project back onto the stroke.
    pixels = tool.camera.project(curve.points(tool.rig.rest_vertices))[0]
    dense = resample(stroke, 2000)
    distance = np.min(np.linalg.norm(pixels[:, None] - dense[None], axis=2), axis=1)
    assert distance.max() < 1.0
    assert tool.mode == "target" and tool.counts["reference"] == 1
    assert [o.color for o in tool.viewport.overlays("curves")] == ["#1aa31a"]


def test_target_stroke_poses_and_lowers_the_energy(tool):
    drag(tool, feature_pixels(tool, -0.4), 3)
    target = feature_pixels(tool, -0.4) + [0, 25]
    x0 = tool.x
    busy = []
    tool.observe(lambda change: busy.append(change["new"]), names="busy")
    drag(tool, target, 3)
    assert busy == [True, False]
    assert tool.error == "" and tool.counts["target"] == 1
    assert tool.pose[0] > 0.3  # the mouth opened
    assert eq2_energy(tool, tool.reference, target, x0, tool.x) < 0.5 * eq2_energy(tool, tool.reference, target, x0, x0)
    assert stroke_error(tool, tool.reference, target, tool.x) < stroke_error(tool, tool.reference, target, x0) / 3
    # The mesh on screen is the posed one (flushed, not waiting for the throttle).
    assert np.allclose(tool.viewport.geometry.attributes["position"].array, tool.rig.deform(tool.x), atol=1e-5)
    assert tool.energy == pytest.approx(tool.result.energy)
    # The target is drawn in 3D, so it stays on the face when the camera moves.
    assert [o.points.shape[1] for o in tool.viewport.overlays("curves")] == [3, 3]


def test_a_stroke_beyond_reach_is_named_shown_and_kept(tool):
    drag(tool, feature_pixels(tool, -0.4), 3)
    drag(tool, feature_pixels(tool, -0.4) + [0, 20], 3)
    assert "beyond" not in tool.message and tool.viewport.overlays("reach") == [] and not tool.reach.beyond
    # Far below what the jaw can open: the pose is kept, the limit named, the part not followed drawn in red.
    drag(tool, feature_pixels(tool, -0.4) + [0, 140], 3)
    assert tool.error == "" and tool.counts["target"] == 2 and tool.pose[0] == pytest.approx(1.0)
    assert "beyond what this rig can do" in tool.message and "jawOpen is at its limit" in tool.message
    assert tool.reach.beyond and tool.reach.at_limits[0] == "jawOpen"
    missed = tool.viewport.overlays("reach")
    assert missed and {o.color for o in missed} == {"#d0021b"}
    assert tool.viewport.overlays()[-len(missed):] == missed      # drawn over the target
    assert tool.state()["reach"]["at_limits"][0] == "jawOpen"
    tool.undo()                      # another pose: the red belongs to the one undone
    assert tool.viewport.overlays("reach") == []


def test_undo_redo_reset(tool):
    drag(tool, feature_pixels(tool, -0.4), 3)
    drag(tool, feature_pixels(tool, -0.4) + [0, 20], 3)
    first = tool.x
    drag(tool, feature_pixels(tool, -0.4) + [0, 35], 3)
    second = tool.x
    assert not np.allclose(first, second)
    tool.undo()
    assert np.allclose(tool.x, first)
    tool.undo()
    assert np.allclose(tool.x, tool.rig.rest)
    assert not tool.can_undo
    tool.undo_button.click()  # nothing to undo: a message, no exception, no change
    assert "nothing to undo" in tool.error and np.allclose(tool.x, tool.rig.rest)
    tool.redo()
    tool.redo()
    assert np.allclose(tool.x, second)
    tool.reset_button.click()
    assert np.allclose(tool.x, tool.rig.rest)
    tool.undo()
    assert np.allclose(tool.x, second)


def test_reset_view_brings_the_camera_back_and_keeps_the_pose(tool):
    start = tool.camera
    drag(tool, feature_pixels(tool, -0.4), 3)
    drag(tool, feature_pixels(tool, -0.4) + [0, 20], 3)
    posed = tool.x
    tool.viewport.set_camera(_shifted(start, np.array([0.3, 0.1, 0.0])))
    tool.reset_button.click()                               # the pose, not the camera
    assert np.allclose(tool.x, tool.rig.rest) and "camera" in tool.message
    assert not np.allclose(tool.camera.position, start.position)
    tool.undo()
    tool.view_button.click()
    assert tool.error == "" and np.allclose(tool.x, posed) and "camera is back" in tool.message
    assert np.allclose(tool.camera.view_matrix, start.view_matrix)
    assert tool.viewport._camera_from_three() == start


SWIFTSHADER = "ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero) (0x0000C0DE)), SwiftShader driver)"


def test_software_webgl_turns_antialiasing_off_and_slows_live_updates(rig):
    from sketchrig_nb.widgets._webgl import is_software_renderer

    assert is_software_renderer(SWIFTSHADER) and is_software_renderer("llvmpipe (LLVM 15.0.6, 256 bits)")
    assert not is_software_renderer("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0, D3D11)")
    tool = PosingTool(rig, width=200, height=150, live_rate=20)
    viewport = tool.viewport
    renderer, push, live = viewport.renderer, viewport._push.interval, tool._live_throttle.interval
    viewport.probe.report("ANGLE (NVIDIA, NVIDIA GeForce RTX 3060 Direct3D11 vs_5_0 ps_5_0, D3D11)")
    assert viewport.renderer is renderer and renderer._antialias and not viewport.software_gl   # a GPU: no change
    assert (viewport._push.interval, tool._live_throttle.interval) == (push, live)
    assert "software" not in tool.message
    viewport.probe.report(SWIFTSHADER)
    assert viewport.software_gl and viewport.renderer is not renderer and not viewport.renderer._antialias
    assert viewport._renderer_box.children == (viewport.renderer,) and viewport.renderer.controls == [viewport.controls]
    assert viewport.controls.target == (0.0, 0.0, 0.0)  # the new controls' first look (at the origin) is right
    assert viewport._push.interval > push and tool._live_throttle.interval > live
    assert "software WebGL (SwiftShader): antialiasing is off" in tool.message
    # The new controls report orbits (a pan, in view mode) like the old ones did.
    orbited = _shifted(tool.camera, np.array([0.2, 0.0, 0.0]))
    viewport.mode = "view"
    viewport.controls.target = tuple(orbited.target - viewport.origin)
    assert np.allclose(tool.camera.target, orbited.target)


def test_sliders_and_pose_stay_in_sync_both_ways(tool):
    tool.sliders[1].value = 0.4
    assert tool.pose[1] == pytest.approx(0.4)
    assert np.allclose(tool.viewport.vertices, tool.rig.deform(tool.x))
    tool.pose = [0.2, 0.1, 0.7]
    assert [s.value for s in tool.sliders] == pytest.approx([0.2, 0.1, 0.7])
    # A slider dragged through many values is one undo step.
    for value in np.linspace(0, 1, 11):
        tool.sliders[2].value = float(value)
    tool.undo()
    assert tool.pose == pytest.approx([0.2, 0.1, 0.7])
    assert tool.sliders[2].value == pytest.approx(0.7)


def test_moved_sliders_are_highlighted_listed_and_shown_first(tool):
    from sketchrig_nb.widgets._sliders import MOVED_CLASS

    panel = tool.slider_box
    assert [s.description for s in panel.children] == list(tool.rig.names) and "at rest" in tool.moved_summary.value
    # A slider dragged keeps its place under the pointer, but is highlighted and listed at once.
    tool.sliders[2].value = 0.6
    assert panel.children[2] is tool.sliders[2] and MOVED_CLASS in tool.sliders[2]._dom_classes
    assert "browUp 0.60" in tool.moved_summary.value and tool.moved() == ["browUp"]
    # Any other change (a sketched pose, undo, an assignment) brings the moved ones to the top, largest first.
    tool.pose = [0.0, 0.3, 0.6]
    assert [s.description for s in panel.children] == ["browUp", "mouthWide", "jawOpen"]
    assert [MOVED_CLASS in s._dom_classes for s in tool.sliders] == [False, True, True]
    assert "2 moved" in tool.moved_summary.value and tool.moved() == ["browUp", "mouthWide"]
    assert tool.moved_summary.value.index("browUp") < tool.moved_summary.value.index("mouthWide")
    # A shape that would read "0.00" has not visibly moved: not listed, not highlighted.
    tool.pose = [0.003, 0.3, 0.6]
    assert "jawOpen" not in tool.moved_summary.value and "2 moved" in tool.moved_summary.value
    assert MOVED_CLASS not in tool.sliders[0]._dom_classes
    tool.reset()
    assert not any(MOVED_CLASS in s._dom_classes for s in tool.sliders) and tool.moved() == []
    assert "at rest" in tool.moved_summary.value


def test_bad_pose_assignment_is_refused(tool):
    with pytest.raises(traitlets.TraitError):
        tool.pose = [2.0, 0.0, 0.0]
    with pytest.raises((ValueError, traitlets.TraitError)):
        tool.pose = [0.0, 0.0]
    assert np.allclose(tool.x, tool.rig.rest)


def test_errors_are_shown_and_state_is_unchanged(tool):
    # A target before any reference.
    tool.mode = "target"
    drag(tool, feature_pixels(tool, -0.4), 3)
    assert "reference" in tool.error and np.allclose(tool.x, tool.rig.rest)
    assert "reference" in tool.status.value
    # A reference stroke that misses the mesh (the sheet does not reach the corners of the view).
    tool.mode = "reference"
    drag(tool, [[2, 2], [60, 3]], 4)
    assert "missed the mesh" in tool.error and tool.reference is None
    # A good reference, then a bad stroke: the good one survives.
    drag(tool, feature_pixels(tool, -0.4), 3)
    good = tool.reference
    tool.mode = "reference"
    drag(tool, [[2, 2], [60, 3]], 4)
    assert tool.reference is good and tool.error
    # The next success clears the error line.
    drag(tool, feature_pixels(tool, -0.4) + [0, 10], 3)
    assert tool.error == ""


def test_unexpected_errors_leave_a_traceback_in_the_output(tool, monkeypatch):
    drag(tool, feature_pixels(tool, -0.4), 3)

    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr("sketchrig_nb.widgets.posing_tool.solve_pose", broken)
    drag(tool, feature_pixels(tool, -0.4) + [0, 20], 3)
    assert "RuntimeError: solver exploded" in tool.error
    assert tool.busy is False and np.allclose(tool.x, tool.rig.rest)
    assert any("solver exploded" in item.get("text", "") for item in tool.output.outputs)
    assert np.allclose(tool.viewport.vertices, tool.rig.rest_vertices)


def test_previous_reference_becomes_a_constraint_in_one_click(tool):
    lip = feature_pixels(tool, -0.35)
    drag(tool, lip, 3)
    drag(tool, lip + [0, 15], 3)
    used = tool.reference
    tool.constraint_button.click()
    assert tool.constraints == [used] and tool.reference is None and tool.mode == "reference"
    # Now move the brow while the lip constraint holds the mouth in place.
    brow = feature_pixels(tool, 0.4, (0.2, 0.6))
    held = used.points(tool.viewport.vertices)
    drag(tool, brow, 3)
    drag(tool, brow - [0, 12], 3)
    assert tool.error == ""
    assert tool.pose[2] > 0.2
    assert np.abs(used.points(tool.viewport.vertices) - held).max() < 1e-4  # brow moves ~0.1
    colors = [o.color for o in tool.viewport.overlays("curves")]
    assert colors.count("#ff8c00") == 1


def test_constraint_mode_adds_a_constraint(tool):
    tool.mode = "constraint"
    drag(tool, feature_pixels(tool, 0.4, (0.2, 0.6)), 3)
    assert len(tool.constraints) == 1 and tool.error == ""
    tool.clear_button.click()
    assert tool.constraints == [] and tool.reference is None


def acknowledge_pushes(viewport):
    """Act as the page: pythreejs syncs an attribute's version back once it applied a new array."""
    position = viewport.geometry.attributes["position"]

    def applied(change):
        position.version = position.version + 1

    position.observe(applied, names="array")
    applied(None)  # the push made when the tool was built


def test_live_posing_follows_the_pen(rig, monkeypatch):
    tool = PosingTool(rig, width=400, height=300, live=True, live_rate=1e9)
    tool.viewport._push.interval = 0.0
    acknowledge_pushes(tool.viewport)
    drag(tool, feature_pixels(tool, -0.4), 3)
    shown = []
    original = tool.viewport.set_vertices

    def spy(vertices, flush=False, **kwargs):
        shown.append(tool.reference.points(vertices)[:, 1].mean())
        original(vertices, flush, **kwargs)

    tool.viewport.set_vertices = spy
    calls = []
    import sketchrig_nb.widgets.posing_tool as posing_module
    real_pose = posing_module.solve_pose

    def recording_pose(*args, **kwargs):
        result = real_pose(*args, **kwargs)
        calls.append((kwargs["x0"].copy(), kwargs["anchor"].copy(), result.x.copy(), args, kwargs))
        return result

    monkeypatch.setattr(posing_module, "solve_pose", recording_pose)
    target = feature_pixels(tool, -0.4) + [0, 30]
    viewport = tool.viewport
    viewport.handle_mouse_down(*target[0])
    for point in target[1:]:
        viewport.handle_mouse_move(*point)
    assert len(tool.live_solves) >= 3 and tool.viewport.acks >= 3
    assert np.allclose(tool.x, tool.rig.rest)  # live solves are previews, not poses
    rest = tool.reference.points(rig.rest_vertices)[:, 1].mean()
    assert len(shown) >= 3 and all(y < rest - 0.01 for y in shown)  # the mouth opened while drawing
    viewport.handle_mouse_up(*target[-1])
    assert tool.pose[0] > 0.3 and len(tool._history) == 2
    # Warm starts: every live solve after the first begins where the previous ended, anchored at rest ...
    live, final = calls[:-1], calls[-1]
    assert len(live) >= 3 and np.allclose(live[0][0], rig.rest)
    for (_, _, previous, *_), (x0, anchor, *_) in zip(live[:-1], live[1:]):
        assert np.allclose(x0, previous) and np.allclose(anchor, rig.rest)
    # ... but the pose kept is the stroke's from its anchor, whatever the previews found (issue 23):
    # exactly pose() of the same stroke from the start, the same function on the same inputs.
    assert np.array_equal(final[0], rig.rest) and np.array_equal(final[1], rig.rest)
    args, options = final[3], {k: v for k, v in final[4].items() if k not in ("x0", "anchor")}
    assert np.array_equal(tool.x, real_pose(*args, **options).x)
    final = tool.reference.points(tool.viewport.vertices)[:, 1].mean()
    assert abs(shown[-2] - final) < 0.25 * abs(final - rest)  # the last preview was nearly the pose


def test_a_stroke_posed_back_to_where_it_started_takes_the_live_preview_off_the_screen(rig, monkeypatch):
    """A release whose pose equals the pose before the stroke fires no change of ``pose``: the mesh is put back."""
    tool = PosingTool(rig, width=400, height=300, live=True, live_rate=1e9)
    tool.viewport._push.interval = 0.0
    acknowledge_pushes(tool.viewport)
    drag(tool, feature_pixels(tool, -0.4), 3)
    target = feature_pixels(tool, -0.4) + [0, 30]
    tool._on_stroke_start(*target[0])
    tool._live_solve(target)
    assert not np.allclose(tool.viewport.vertices, rig.rest_vertices)      # the preview opened the mouth
    import sketchrig_nb.widgets.posing_tool as posing_module
    real_pose = posing_module.solve_pose

    def back_to_rest(*args, **kwargs):
        result = real_pose(*args, **kwargs)
        result.x = rig.rest.copy()
        return result

    monkeypatch.setattr(posing_module, "solve_pose", back_to_rest)
    tool._on_stroke_end(target)
    assert np.allclose(tool.x, rig.rest) and np.allclose(tool.viewport.vertices, rig.rest_vertices)


def test_autosave_writes_loadable_files_atomically(rig, tmp_path):
    folder = tmp_path / "session"
    tool = PosingTool(rig, width=400, height=300, autosave=folder, live=False)
    assert (folder / "rig.json").exists() and (folder / "rig.npz").exists()
    drag(tool, feature_pixels(tool, -0.4), 3)
    drag(tool, feature_pixels(tool, -0.4) + [0, 20], 3)
    session = json.loads((folder / "session.json").read_text())
    assert session["pose"] == pytest.approx(tool.pose) and session["counts"]["target"] == 1
    curves = load_curves(folder / "curves")
    assert np.array_equal(curves["reference"].corners, tool.reference.corners)
    loaded = load_rig(folder / "rig")
    assert np.array_equal(loaded.deltas, rig.deltas)
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]  # written then renamed
    restored = PosingTool.from_autosave(folder, width=400, height=300)
    assert restored.pose == pytest.approx(tool.pose)
    assert np.array_equal(restored.reference.barycentric, tool.reference.barycentric)
    assert restored.message == "Restored from autosave."
    restored.undo()
    assert np.allclose(restored.x, rig.rest)


def test_autosave_from_two_threads_ends_with_the_latest_state(rig, tmp_path, older_then_newer):
    """A save that took its state first is written before a newer one, never after (two kernel threads)."""
    folder = tmp_path / "session"
    tool = PosingTool(rig, width=400, height=300, autosave=folder, live=False)
    older_then_newer(tool, tool._autosave)
    assert json.loads((folder / "session.json").read_text())["taken_by"] == "newer", "an older save was written last"


def test_autosave_interrupted_between_files_restores_and_says_so(rig, tmp_path):
    folder = tmp_path / "session"
    tool = PosingTool(rig, width=400, height=300, autosave=folder, live=False)
    drag(tool, feature_pixels(tool, -0.4), 3)
    drag(tool, feature_pixels(tool, -0.4) + [0, 20], 3)
    # Curves changed outside a save (a kill can no longer do this: saves are all or nothing, test_io_kill):
    # the old session beside new curves.
    save_curves(folder / "curves", {**tool.curves(), "constraint_0": tool.reference})
    restored = PosingTool.from_autosave(folder, width=400, height=300)
    assert "interrupted between two files" in restored.message
    assert restored.pose == pytest.approx(tool.pose) and len(restored.constraints) == 1


def test_tools_of_different_sizes_coexist(rig):
    small = PosingTool(rig, width=240, height=180, live=False)
    large = PosingTool(rig, width=640, height=480, live=False)
    assert (small.camera.width, small.camera.height) == (240, 180)
    assert large.viewport.renderer.width == 640 and large.viewport.canvas.width == 640
    drag(small, feature_pixels(small, -0.4), 3)
    drag(small, feature_pixels(small, -0.4) + [0, 12], 3)
    assert small.pose[0] > 0.1 and np.allclose(large.x, rig.rest) and large.reference is None


def test_camera_orbit_keeps_curves_on_the_surface(tool):
    drag(tool, feature_pixels(tool, -0.4), 3)
    drag(tool, feature_pixels(tool, -0.4) + [0, 20], 3)
    revision = tool.revision
    orbited = tool.camera.orbit(azimuth=20)
    tool.viewport.set_camera(orbited)
    assert tool.revision > revision
    reference = [o for o in tool.viewport.overlays("curves") if o.color == "#1aa31a"][0]
    expected = orbited.project(tool.reference.points(tool.rig.deform(tool.x)))[0]
    assert np.allclose(tool.viewport.overlay_pixels(reference), expected)
    # Strokes drawn in the new view are picked with the new camera.
    tool.mode = "reference"
    drag(tool, feature_pixels(tool, -0.4), 3)
    assert tool.error == "" and polyline_length(tool.reference.points(tool.rig.rest_vertices)) > 0


def test_demo_face_lip_stroke_opens_the_jaw():
    datasets = pytest.importorskip("sketchrig_nb.datasets")
    try:
        rig = datasets.demo_face()
        features = datasets.demo_face_features()
        camera = datasets.demo_camera(480, 360)
    except (AttributeError, ImportError) as error:  # the demo face is still being written
        pytest.skip(f"demo face unavailable: {error}")
    tool = PosingTool(rig, camera=camera, width=480, height=360, live=False)
    lip = tool.camera.project(rig.rest_vertices[features["lower_lip"]])[0]
    drag(tool, lip, 2)
    drag(tool, lip + [0, 25], 2)
    assert tool.error == ""
    assert tool.pose[rig.names.index("jawOpen")] > 0.1


def test_geometry_waits_for_the_browser(rig):
    viewport = Viewport(rig.rest_vertices, rig.faces, width=320, height=240, fps=1e9)
    clock = FakeClock()
    viewport._push.clock = clock
    before = viewport.pushes
    viewport.set_vertices(rig.deform(np.array([0.1, 0, 0])))
    viewport.set_vertices(rig.deform(np.array([0.2, 0, 0])))
    viewport.set_vertices(rig.deform(np.array([0.3, 0, 0])))
    assert viewport.pushes == before + 1  # one message in flight until the page acknowledges it
    assert viewport.geometry_wait() > 0
    position = viewport.geometry.attributes["position"]
    clock.now += 0.01
    position.version = position.version + 1  # the page applied it
    assert viewport.pushes == before + 2  # the latest (0.3) goes at once, the 0.2 frame never does
    assert np.allclose(position.array, rig.deform(np.array([0.3, 0, 0])), atol=1e-6)
    clock.now += viewport.ack_timeout + 0.01  # a page that never answers does not stall us
    viewport.set_vertices(rig.rest_vertices)
    assert viewport.pushes == before + 3


# --------------------------------------------------------------------------- articulation tool
from sketchrig_nb.io import load_rig as _load_rig  # noqa: E402
from sketchrig_nb.rigs.sketch import SketchRig  # noqa: E402
from sketchrig_nb.widgets import ArticulationTool  # noqa: E402


def box_lasso(camera, centre, half_size, count=40):
    """A loop of pixels around the projection of a world-space rectangle in the z = 0.2 plane."""
    t = np.linspace(0, 2 * np.pi, count, endpoint=False)
    world = np.column_stack([centre[0] + half_size[0] * np.cos(t), centre[1] + half_size[1] * np.sin(t),
                             np.full(count, 0.2)])
    return camera.project(world)[0]


@pytest.fixture
def articulation(rig):
    return ArticulationTool(rig, width=400, height=300)


def make_one(tool, drop_px=20):
    camera = tool.camera
    drag(tool, box_lasso(camera, (0.0, -0.4), (0.45, 0.25)), 1)
    drag(tool, box_lasso(camera, (0.0, -0.4), (0.25, 0.06)), 1)
    tool.controls["estimated"].click()
    reference_pixels = camera.project(tool.reference)[0]
    drag(tool, reference_pixels + [0, drop_px], 1)


def test_articulation_four_steps_make_a_deformer(articulation):
    tool = articulation
    camera = tool.camera
    vertices = tool.rest_vertices
    general = box_lasso(camera, (0.0, -0.4), (0.45, 0.25))
    drag(tool, general, 1)
    assert tool.error == "" and tool.mode == "specific" and tool.general is not None
    # The camera is locked between the lassos, and the tool says so.
    tool.controls["mode"].value = "view"
    assert tool.mode == "specific" and "locked" in tool.error and tool.controls["mode"].value == "specific"
    specific = box_lasso(camera, (0.0, -0.4), (0.25, 0.06))
    drag(tool, specific, 1)
    # Step 3 is a choice: the tool waits there with the estimate shown, and says the next stroke is a reference.
    assert tool.error == "" and tool.mode == "reference" and "reference" in tool.next_stroke.value
    assert not tool.controls["estimated"].disabled
    regions = tool.regions
    # Weights of eq. 4: 1 inside the specific lasso, 0 outside the general one, between in between.
    inside = np.abs(vertices[:, 0]) < 0.2
    inside &= np.abs(vertices[:, 1] + 0.4) < 0.04
    assert np.all(regions.weights[inside] == 1.0)
    assert np.all(regions.weights[np.abs(vertices[:, 1] + 0.4) > 0.3] == 0.0)
    top = np.argmax(vertices[:, 1])
    # Light display (default): skin where the weight is 0, so no edge where eq. 4 falls to 0; blue tint at 1.
    colors = tool.viewport._colors.astype(int)
    assert tuple(colors[top]) == BASE_COLOR
    # The tint grows with the weight from nothing: colour distance from the skin is proportional to it.
    general = np.asarray(regions.general)
    distance = np.linalg.norm(colors[general] - BASE_COLOR, axis=1)
    weights = regions.weights[general]
    assert weights.min() < 0.1 and np.allclose(distance, distance.max() * weights, atol=1.5)
    full = colors[np.flatnonzero(inside)[0]]
    assert full[2] > full[0] + 60 and full.sum() > 300  # blue, yet light enough to show the shading
    # Paper colours: white unselected, blue for weight 1; off: the plain skin.
    tool.controls["weight_display"].value = "paper"
    colors = tool.viewport._colors
    assert tuple(colors[top]) == (255, 255, 255)
    assert tuple(colors[np.flatnonzero(inside)[0]]) == (0, 0, 255)
    tool.weight_display = "off"
    assert np.all(tool.viewport._colors == BASE_COLOR)
    # The estimated reference runs along the specific region, left to right.
    assert tool.reference.shape[1] == 3 and np.ptp(tool.reference[:, 0]) > 0.3
    assert np.abs(tool.reference[:, 1] + 0.4).max() < 0.05
    tool.controls["estimated"].click()
    assert tool.error == "" and tool.mode == "target" and "target" in tool.next_stroke.value
    assert tool.controls["estimated"].disabled and tool.reference is tool.estimated_reference
    # Target stroke 20 px below: a preview deformer moves the region down.
    drag(tool, camera.project(tool.reference)[0] + [0, 20], 1)
    assert tool.error == "" and tool.preview is not None
    moved = tool.preview_vertices(1.0)
    assert moved[inside, 1].mean() < vertices[inside, 1].mean() - 0.02
    assert np.allclose(tool.preview_vertices(0.0), vertices)
    tool.alpha = 0.5
    assert np.allclose(tool.viewport.vertices, tool.preview_vertices(0.5))
    tool.controls["name"].value = "jaw_drop"
    tool.controls["add"].click()
    assert tool.error == "" and tool.rig.names == ("jaw_drop",) and tool.deformer_names == ["jaw_drop"]
    deformer = tool.rig.deformers[0]
    assert set(regions.specific) <= set(deformer.vertex_ids) <= set(regions.general)
    assert np.allclose(tool.viewport.vertices, vertices) and tool.mode == "general"


def test_articulation_says_when_a_target_folds_the_surface(articulation):
    tool = articulation
    make_one(tool, drop_px=20)
    assert tool.error == "" and "folds" not in tool.message
    tool.start_over()
    make_one(tool, drop_px=150)
    assert tool.error == "" and "folds the surface over" in tool.message and "wider general lasso" in tool.message


def test_articulation_options_change_the_preview(rig):
    spheres = {"ball": (np.array([0.0, -0.4, -0.5]), 0.75)}
    tool = ArticulationTool(rig, width=400, height=300, spheres=spheres)
    make_one(tool)
    assert tool.preview.method in ("linear", "rotation")
    tool.interpolation = "rotation"
    assert tool.preview.method == "rotation" and tool.error == ""
    tool.interpolation = "linear"
    assert tool.preview.method == "linear"
    tool.sphere = "ball"
    assert tool.error == "" and tool.preview.constraint is not None
    # Following the sphere keeps moved vertices at their distance from it.
    ids = tool.preview.vertex_ids[tool.preview.weights == 1]
    centre, radius = spheres["ball"]
    before = np.linalg.norm(tool.rest_vertices[ids] - centre, axis=1)
    after = np.linalg.norm(tool.preview_vertices(1.0)[ids] - centre, axis=1)
    assert np.allclose(before, after, atol=1e-6)


def test_articulation_errors_leave_state_unchanged(articulation):
    tool = articulation
    camera = tool.camera
    drag(tool, [[2, 2], [40, 3], [30, 30]], 1)  # a lasso that selects nothing
    assert "selects no vertex" in tool.error and tool.general is None and tool.mode == "general"
    drag(tool, box_lasso(camera, (0.0, -0.4), (0.45, 0.25)), 1)
    general = tool.general
    drag(tool, box_lasso(camera, (0.0, 0.6), (0.1, 0.05)), 1)  # specific lasso outside V_g
    assert "specific lasso" in tool.error and tool.general is general and tool.regions is None
    tool.controls["add"].click()
    assert "nothing" in tool.error or "no deformer" in tool.error
    assert tool.rig.n_params == 0


def test_articulation_reference_can_be_redrawn(articulation):
    tool = articulation
    camera = tool.camera
    drag(tool, box_lasso(camera, (0.0, -0.4), (0.45, 0.25)), 1)
    drag(tool, box_lasso(camera, (0.0, -0.4), (0.25, 0.06)), 1)
    estimated = tool.reference
    # After the lassos the next stroke is the reference, with no click: the sketched curve replaces the estimate.
    assert tool.mode == "reference"
    stroke = feature_pixels(tool, -0.35, (-0.3, 0.3))
    drag(tool, stroke, 2)
    assert tool.error == "" and tool.mode == "target" and not np.array_equal(tool.reference, estimated)
    assert np.abs(tool.reference[:, 1] + 0.35).max() < 0.03
    assert np.array_equal(tool.estimated_reference, estimated)
    # The target now moves the sketched curve: the deformer's reference is the one drawn.
    drag(tool, camera.project(tool.reference)[0] + [0, 15], 1)
    # (the deformer may run it the other way, to pair it with the target's direction)
    used = tool.preview.reference
    assert tool.error == "" and (np.array_equal(used, tool.reference) or np.array_equal(used[::-1], tool.reference))
    assert not np.allclose(tool.preview.reference[:, 1], estimated[:, 1].mean(), atol=0.02)
    # Back to the estimate is one click in Reference mode.
    tool.controls["mode"].value = "reference"
    tool.controls["estimated"].click()
    assert tool.mode == "target" and np.array_equal(tool.reference, estimated) and tool.preview is None


def test_delete_and_rename_deformers(articulation):
    tool = articulation
    make_one(tool)
    tool.add_to_rig()
    make_one(tool, drop_px=-15)
    tool.add_to_rig()
    assert tool.deformer_names == ["deformer_1", "deformer_2"]
    tool.controls["list"].value = "deformer_1"
    tool.controls["rename_to"].value = "jaw"
    tool.controls["rename"].click()
    assert tool.rig.names == ("jaw", "deformer_2")
    tool.controls["rename_to"].value = "deformer_2"
    tool.controls["rename"].click()  # a name already taken: refused, nothing changes
    assert tool.error and tool.rig.names == ("jaw", "deformer_2")
    tool.controls["list"].value = "deformer_2"
    tool.controls["delete"].click()
    assert tool.rig.names == ("jaw",) and tool.controls["list"].options == ("jaw",)


def test_articulated_rig_goes_to_the_posing_tool_and_to_disk(rig, tmp_path):
    folder = tmp_path / "articulation"
    tool = ArticulationTool(rig, width=400, height=300, autosave=folder)
    make_one(tool, drop_px=25)
    session = json.loads((folder / "session.json").read_text())
    assert session["lassos"]["general"] is not None and session["target"] is not None
    tool.add_to_rig()
    loaded = _load_rig(folder / "rig")
    assert isinstance(loaded, SketchRig) and loaded.names == tool.rig.names
    assert np.allclose(loaded.deform(np.array([0.7])), tool.rig.deform(np.array([0.7])))
    # Pose the new rig by sketching: the reference along the lip, the target below.
    posing = tool.posing_tool(live=False)
    lip = feature_pixels(posing, -0.4, (-0.2, 0.2))
    drag(posing, lip, 2)
    drag(posing, lip + [0, 12], 2)
    assert posing.error == "" and posing.pose[0] > 0.2
    # A half-made deformer survives a dead kernel: replayed from the autosave, in the weight display chosen.
    make_one(tool, drop_px=10)
    tool.weight_display = "paper"
    restored = ArticulationTool.from_autosave(folder, width=400, height=300)
    assert restored.weight_display == "paper" and np.array_equal(restored.viewport._colors, tool.viewport._colors)
    assert restored.rig.names == tool.rig.names and restored.error == ""
    assert np.allclose(restored.target, tool.target) and restored.preview is not None


def test_posing_tool_follows_a_growing_sketch_rig(rig):
    articulation = ArticulationTool(rig, width=400, height=300)
    make_one(articulation)
    articulation.add_to_rig()
    posing = articulation.posing_tool(live=False)
    posing.pose = [0.5]
    make_one(articulation, drop_px=-10)
    articulation.add_to_rig()
    posing.set_rig(articulation.rig)
    assert posing.pose == [0.5, 0.0] and len(posing.sliders) == 2


def test_articulation_poses_saves_loads_and_exports_the_rig_it_builds(rig, tmp_path):
    """Issue 25: from strokes to a rig in one place (the Pose & save page)."""
    folder = tmp_path / "my_rig"
    tool = ArticulationTool(rig, width=400, height=300, folder=folder)
    panel = tool.rig_panel
    # Nothing to add, save or export before a deformer exists; Add to rig is not highlighted.
    assert tool.controls["add"].disabled and tool.controls["add"].button_style == ""
    assert panel.buttons["save"].disabled and panel.buttons["export"].disabled and panel.buttons["load"].disabled
    make_one(tool, drop_px=25)
    assert not tool.controls["add"].disabled and tool.controls["add"].button_style == "primary"
    tool.controls["add"].click()
    posing = panel.posing
    assert posing.rig.names == tool.rig.names and not panel.buttons["save"].disabled
    # Posed with its slider, then with strokes: the Posing tab's own tool.
    posing.sliders[0].value = 0.4
    assert posing.pose == [0.4]
    lip = feature_pixels(posing, -0.4, (-0.2, 0.2))
    posing.stroke(lip, mode="reference")
    posing.stroke(lip + [0, 12], mode="target")
    assert posing.error == "" and posing.pose[0] != 0.4 and posing.pose[0] > 0.2
    x = list(posing.pose)
    panel.buttons["save"].click()
    assert posing.error == "" and (folder / "rig.json").is_file() and (folder / "session.json").is_file()
    panel.buttons["export"].click()
    assert posing.error == "" and (folder / "rig.glb").is_file()
    # A new tool over the same mesh loads the same deformer and pose.
    again = ArticulationTool(rig, width=400, height=300, folder=folder)
    assert not again.rig_panel.buttons["load"].disabled
    again.rig_panel.buttons["load"].click()
    assert again.rig_panel.posing.error == "" and again.rig.names == tool.rig.names
    assert again.rig_panel.posing.pose == x and again.deformer_names == list(tool.rig.names)
    assert np.allclose(again.rig.deform(np.array(x)), tool.rig.deform(np.array(x)))
    # Renaming keeps the pose; a rig of another mesh is refused in a sentence.
    again.rename(again.rig.names[0], "jaw")
    assert again.rig_panel.posing.rig.names == ("jaw",) and again.rig_panel.posing.pose == x
    other = ArticulationTool((rig.rest_vertices * 2, rig.faces), width=400, height=300, folder=folder)
    other.rig_panel.buttons["load"].click()
    assert "another mesh" in other.rig_panel.posing.error and other.rig.names == ()


def test_an_open_lasso_is_closed_with_a_note(articulation):
    loop = box_lasso(articulation.camera, (0.0, -0.4), (0.45, 0.25))
    drag(articulation, loop[: len(loop) // 2], 1)
    assert articulation.error == "" and articulation.mode == "specific"
    assert "closed with a straight line" in articulation.message
    drag(articulation, box_lasso(articulation.camera, (0.0, -0.4), (0.25, 0.06)), 1)
    assert "closed" not in articulation.message


def test_every_articulation_option_says_what_it_does(articulation):
    for name in ("weight_display", "sphere", "interpolation"):
        assert len(articulation.controls[name].tooltip) > 40


# --------------------------------------------------------------------------- player
from sketchrig_nb.video import (  # noqa: E402
    Animation,  # noqa: E402
    TrackedCurves,
    read_video,
)
from sketchrig_nb.widgets import Player  # noqa: E402


@pytest.fixture
def clip(rig):
    frames = 12
    x = np.zeros((frames, rig.n_params))
    x[:, 0] = np.linspace(0, 1, frames)
    animation = Animation(x=x, energy=np.zeros(frames), pixel_error=np.full(frames, 0.5), time=np.zeros(frames),
                          names=rig.names, fps=10.0)
    rng = np.random.default_rng(3)
    video = read_video(rng.integers(0, 255, (frames, 60, 80, 3), dtype=np.uint8), fps=10.0)
    points = np.tile(np.column_stack([np.linspace(10, 70, 8), np.full(8, 30.0)]), (frames, 1, 1, 1))
    tracks = TrackedCurves(points, np.ones(points.shape[:3], bool), ("lip",), fps=10.0, image_size=(80, 60))
    return animation, video, tracks


def test_player_shows_each_frame_on_the_face_and_the_video(rig, clip):
    animation, video, tracks = clip
    player = Player(rig, animation, video, tracks, width=320, height=240)
    assert player.play.max == 11 and player.slider.max == 11
    first = player.image.value
    assert first[:2] == b"\xff\xd8"  # a JPEG
    player.slider.value = 7  # what the Play widget does in the browser
    player.flush()
    assert player.frame == 7
    assert np.allclose(player.viewport.vertices, rig.deform(animation.x[7]))
    assert np.allclose(player.viewport.geometry.attributes["position"].array, rig.deform(animation.x[7]), atol=1e-6)
    assert player.image.value != first
    # The tracked curve is drawn over the frame, in RGB for the page.
    picture = player.frame_image(7)
    raw = video.rgb(7)
    assert picture.shape == raw.shape
    assert (picture[29:32, 15:65] != raw[29:32, 15:65]).any(axis=2).mean() > 0.5
    assert np.array_equal(picture[5:20], raw[5:20])
    assert "0.70 s" in player.readout.value


def test_player_keeps_real_time_by_dropping_frames_and_says_how_many(rig, clip, monkeypatch):
    clock = [100.0]
    monkeypatch.setattr("sketchrig_nb.widgets.player.time.perf_counter", lambda: clock[0])
    animation, video, tracks = clip                          # 12 frames at 10 fps: 1.2 s
    player = Player(rig, animation, width=160, height=120)
    assert player.play.interval > 1e8                         # the kernel keeps the clock, not the page
    shown = []
    monkeypatch.setattr(player, "_show", lambda frame, flush=False: shown.append(frame))
    player.play.playing = True                               # what the page's play button does
    # The kernel's clock ticks late once (0.15 s, then 0.55 s): frames 2, 3 and 4 are never shown.
    for t in (0.15, 0.55, 0.65, 0.75, 0.85, 0.95, 1.05, 1.15):
        clock[0] = 100 + t
        player.tick()
    assert shown == [1, 5, 6, 7, 8, 9, 10, 11] and player.frame == 11
    clock[0] = 101.21
    player.tick()                                            # the last frame has had its time: the pass is over
    last = player.last_pass
    assert last["frames"] == 12 and last["seconds"] == pytest.approx(1.21)
    assert last["dropped"] == 12          # _show is stubbed: no mesh went to the page
    assert "Played the 1.2 s clip in 1.2 s, in real time" in player.message
    assert player.frame == 0 and player.play.playing       # repeat is on: the next pass started


def test_player_says_how_many_meshes_never_reached_the_page(rig, clip, monkeypatch):
    clock = [100.0]
    monkeypatch.setattr("sketchrig_nb.widgets.player.time.perf_counter", lambda: clock[0])
    animation, video, tracks = clip
    player = Player(rig, animation, width=160, height=120)
    player.play.repeat = False
    player.play.playing = True
    for t in (0.15, 0.55, 0.65, 0.75, 0.85, 0.95, 1.05, 1.15, 1.25):
        clock[0] = 100 + t
        player.tick()
    # No page acknowledges a mesh here, so after the first push every push waits: most frames were dropped.
    assert not player.play.playing and player.last_pass["frames"] == 12
    assert player.last_pass["dropped"] == 12 - player.last_pass["shown"] and player.last_pass["dropped"] >= 3
    assert f"{player.last_pass['dropped']} of 12 frames were dropped" in player.message


def test_player_frame_by_frame_shows_every_frame(rig, clip):
    animation, video, tracks = clip
    player = Player(rig, animation, width=160, height=120, realtime=False)
    assert player.play.interval == 100
    player.play.playing = True
    for frame in range(1, 12):
        player.slider.value = frame                          # the page's Play widget ticks
    player.slider.value = 0                                  # and wraps round
    assert player.last_pass["frames"] == 12 and "frame by frame" in player.message


def test_player_refuses_mismatched_inputs(rig, clip):
    animation, video, tracks = clip
    with pytest.raises(ValueError, match="frames"):
        Player(rig, animation, read_video(video.frames[:5], fps=10.0))
    other = BlendShapeRig(rig.rest_vertices, rig.deltas[:2], rig.faces, ["a", "b"])
    with pytest.raises(ValueError, match="other parameters"):
        Player(other, animation)
    player = Player(rig, animation)  # a video is optional
    with pytest.raises(traitlets.TraitError):
        player.frame = 99
    assert player.frame == 0


def test_an_autosave_session_without_its_entries_is_a_file_error(rig, tmp_path):
    from sketchrig_nb.io import FileFormatError

    folder = tmp_path / "session"
    PosingTool(rig, width=200, height=150, autosave=folder, live=False)
    session = json.loads((folder / "session.json").read_text())
    del session["camera"]
    (folder / "session.json").write_text(json.dumps(session))
    with pytest.raises(FileFormatError, match=r"session.json lacks \['camera'\]"):
        PosingTool.from_autosave(folder)


def test_the_one_reach_into_ipycanvas_is_checked(monkeypatch):
    import warnings

    from sketchrig_nb.widgets import _ipycanvas as viewport
    assert viewport.IPYCANVAS_VERIFIED, "a new ipycanvas: check forget_current_canvas against it"
    assert viewport.forget_current_canvas()
    monkeypatch.setattr(viewport.canvas_module, "_CANVAS_MANAGER", None)
    monkeypatch.setattr(viewport, "_warned_ipycanvas", [])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert not viewport.forget_current_canvas() and not viewport.forget_current_canvas()
    assert len(caught) == 1 and "ipycanvas" in str(caught[0].message)


def test_live_pushes_send_positions_only_and_final_ones_normals_too(demo15):
    from sketchrig_nb.widgets import PosingTool
    tool = PosingTool(demo15, antialias=False)
    viewport = tool.viewport
    calls = []
    viewport.geometry.exec_three_obj_method = lambda name, *args: calls.append(name)
    normals_before = viewport.geometry.attributes["normal"].array.copy()
    sent = viewport.bytes_sent
    x = np.full(demo15.n_params, 0.4)
    viewport.set_vertices(demo15.deform(x), flush=True, live=True)
    assert calls == ["computeVertexNormals"] and viewport.bytes_sent - sent == demo15.n_vertices * 12
    np.testing.assert_array_equal(viewport.geometry.attributes["normal"].array, normals_before)
    sent = viewport.bytes_sent
    viewport.set_vertices(demo15.deform(x), flush=True)
    assert calls == ["computeVertexNormals"] and viewport.bytes_sent - sent == demo15.n_vertices * 24
    assert not np.array_equal(viewport.geometry.attributes["normal"].array, normals_before)
