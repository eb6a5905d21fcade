"""The page the browser test and benchmark serve with Voila: a PosingTool and a state file.

``build()`` makes a :class:`~sketchrig_nb.widgets.PosingTool` on the demo
face (or the ICT face with ``SKETCHRIG_BROWSER_FACE=ict``), marks a few
landmarks with screen-aligned squares of known colours, and after every
change writes the tool's state (pose, counts, camera on screen, ...) to the
JSON file named by ``SKETCHRIG_BROWSER_STATE``, so that a test can check
what the kernel received without reaching into the page; each target stroke
is recorded with the pose the tool kept and ``pose()`` of it from its start
(:func:`record_target_strokes`).
"""
from __future__ import annotations

import json
import os
import threading
import time

import numpy as np

from sketchrig_nb import BlendShapeRig
from sketchrig_nb.posing import _kernels, pose
from sketchrig_nb.widgets import PosingTool
from sketchrig_nb.widgets._tool import write_json

#: Marker colours: pure hues that neither the shaded skin nor the curves use.
MARKER_COLORS = [(255, 0, 255), (0, 255, 255), (255, 255, 0), (255, 0, 0), (0, 0, 255)]
WIDTH, HEIGHT = 640, 480


def sheet_face(n: int = 41) -> BlendShapeRig:
    """A small bumpy sheet facing +z with a 'mouth' that opens, widens, and a 'brow' (for tests)."""
    u, v = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    z = 0.3 * np.exp(-(u ** 2 + v ** 2) * 2)
    vertices = np.column_stack([u.ravel(), v.ravel(), z.ravel()])
    a = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    faces = np.vstack([np.column_stack([a, a + 1, a + n + 1]), np.column_stack([a, a + n + 1, a + n])])
    mouth = np.exp(-(vertices[:, 0] ** 2 / 0.2 + (vertices[:, 1] + 0.4) ** 2 / 0.05))
    brow = np.exp(-((vertices[:, 0] - 0.4) ** 2 + (vertices[:, 1] - 0.4) ** 2) / 0.05)
    open_ = np.zeros_like(vertices)
    open_[:, 1] = -0.3 * mouth
    wide = np.zeros_like(vertices)
    wide[:, 0] = 0.2 * mouth * vertices[:, 0]
    raise_ = np.zeros_like(vertices)
    raise_[:, 1] = 0.2 * brow
    return BlendShapeRig(vertices, np.stack([open_, wide, raise_]), faces, ["jawOpen", "mouthWide", "browUp"])


def _demo(width, height):
    from sketchrig_nb import datasets

    rig = datasets.demo_face()
    features = datasets.demo_face_features()
    camera = datasets.demo_camera(width, height)
    lip = features["lower_lip"]
    # Away from the mouth, so that neither the pose nor the curves drawn there cover them.
    marks = [features[k][0] for k in ("nose_tip", "eye_front_L", "eye_front_R")]
    marks += [features["brow_L"][-1], features["brow_R"][0]]
    return rig, camera, lip, np.array(marks), np.concatenate([features["lower_lip"], features["chin"]])


def _ict(width, height):
    from sketchrig_nb import datasets
    from sketchrig_nb.camera import Camera

    path = datasets.ict_facekit_path()
    if path is None:
        raise FileNotFoundError("SKETCHRIG_BROWSER_FACE=ict needs SKETCHRIG_DATA with ict-facekit/")
    names = os.environ.get("SKETCHRIG_BROWSER_SHAPES")
    rig = datasets.load_ict_facekit(path, expressions=names.split(",") if names else None, skin_only=True)
    landmarks = rig.landmarks
    # Multi-PIE 68: 54..59 the lower outer lip (corner to corner), 30 nose tip, 8 chin, 36/45 eye corners.
    lip = landmarks[[54, 55, 56, 57, 58, 59, 48]]
    face = rig.rest_vertices[landmarks]
    centre = face.mean(axis=0)
    camera = Camera.look_at(centre + [0, 0, 70], centre, fov=30, width=width, height=height, near=1, far=1000)
    marks = landmarks[[30, 8, 36, 45, 19]]
    return rig, camera, lip, marks, landmarks[[48, 54, 57, 8]]


def _sheet(width, height):
    rig = sheet_face()
    vertices = rig.rest_vertices
    row = np.flatnonzero((np.abs(vertices[:, 1] + 0.4) < 1e-9) & (np.abs(vertices[:, 0]) <= 0.4))
    lip = row[np.argsort(vertices[row, 0])]
    marks = np.array([np.argmin(np.linalg.norm(vertices - p, axis=1))
                      for p in ([0, 0.2, 0], [-0.6, 0.6, 0], [0.6, 0.6, 0], [-0.7, -0.1, 0], [0.7, -0.1, 0])])
    mouth = np.flatnonzero((np.abs(vertices[:, 1] + 0.45) < 0.15) & (np.abs(vertices[:, 0]) <= 0.45))
    return rig, None, lip, marks, mouth


def load_face(width=WIDTH, height=HEIGHT, face=None):
    """(rig, camera, lip vertex ids, marker vertex ids, mouth vertex ids) for the chosen face."""
    face = face or os.environ.get("SKETCHRIG_BROWSER_FACE", "demo")
    if face == "ict":
        return _ict(width, height)
    if face == "sheet":
        return _sheet(width, height)
    try:
        return _demo(width, height)
    except (ImportError, AttributeError):  # the demo face is not there yet: a sheet keeps the page testable
        return _sheet(width, height)


def geometry_accounting(viewport) -> dict:
    """The viewport's back-pressure bookkeeping (and what the page reported of its WebGL), for the tests."""
    return {"sent": viewport.sent, "applied": viewport.applied, "page_version": viewport._last_version,
            "version_base": viewport._version_base,
            "position_model": viewport.geometry.attributes["position"].model_id,
            "renderer": viewport.probe.renderer, "software_gl": viewport.software_gl,
            "antialias": bool(viewport.renderer._antialias), "push_interval": viewport._push.interval}


class StateRecorder:
    """Writes the tool's state to a JSON file after every change (atomically).

    Changes come on two kernel threads under JupyterLab 4 and Notebook 7
    (the page's reports on a subshell's, a stroke's end on the main one): a
    state is taken and written under one lock, so the file always ends with
    the latest. Taken outside it, a state read on one thread before the
    other wrote a newer one could be written last: the file then said, for
    good, that the last mesh was still in flight (or the kernel busy), and a
    test waiting for it timed out (seen as "timed out waiting for the page to
    acknowledge the last mesh sent" with acks, page_version and in_flight of
    the write before the last acknowledgement).
    """

    def __init__(self, tool, path, extras):
        self.tool, self.path, self.extras = tool, path, extras
        self.writes = 0
        self.trace = None  # trace_geometry's log(**record), when tracing
        self._lock = threading.RLock()  # re-entrant: reading the state must not deadlock on a change it causes
        tool.observe(self.write, names=["revision", "message", "error", "busy"])
        tool.viewport.on_stroke(self.write, "ready")  # the page applied a mesh: tests wait for that
        self.write()

    def write(self, change=None):
        if not self.path:
            return
        with self._lock:
            self.writes += 1
            state = self.tool.state()
            state.update(self.extras, revision=self.tool.revision, writes=self.writes, time=time.time(),
                         busy=self.tool.busy, live_solves=[list(s) for s in self.tool.live_solves],
                         pushes=self.tool.viewport.pushes, acks=self.tool.viewport.acks,
                         in_flight=self.tool.viewport.in_flight, **geometry_accounting(self.tool.viewport))
            write_json(self.path, state)
            if self.trace is not None:
                self.trace(wrote=state["writes"], acks=state["acks"], in_flight=state["in_flight"],
                           page_version=state["page_version"], busy=state["busy"])


def record_target_strokes(tool, records):
    """Append to ``records``, after each target stroke, what the tool kept and ``pose()`` of it from its start.

    The pose before the stroke is taken when the pen goes down (after the
    tool's own handler), and on release, after the tool posed, the public
    ``pose()`` runs on the stroke the tool received from that pose (x0 =
    anchor), with the tool's reference, constraints, camera, solver and
    pose_options: the pose kept must be that, whatever the live previews found.
    ``same_kernels``: the compiled kernels were in use both when the pen went
    down and after both solves, or neither time (they replace the numpy ones
    once, for good), so both solves ran on the same kernels.
    """
    started = {}

    def start(x, y):
        started["x"] = tool.x if tool.mode == "target" and tool.reference is not None else None
        started["compiled"] = _kernels.ready()

    def end(stroke):
        before = started.pop("x", None)
        if before is None:
            return
        expected = pose(tool.rig, tool.camera, tool.reference, stroke, tool.constraints, x0=before, anchor=before,
                        solver=tool.solver, **tool.pose_options).x
        records.append({"stroke": np.asarray(stroke).tolist(), "before": before.tolist(), "kept": tool.x.tolist(),
                        "from_start": expected.tolist(), "same_kernels": started["compiled"] == _kernels.ready()})
        tool.recorder.write()

    tool.viewport.on_stroke(start, "start")
    tool.viewport.on_stroke(end, "end")


def build(width=WIDTH, height=HEIGHT, state_path=None, face=None):
    """The PosingTool the page shows, with landmark markers and a state file."""
    rig, camera, lip, marks, mouth = load_face(width, height, face)
    tool = PosingTool(rig, camera=camera, width=width, height=height,
                      live=os.environ.get("SKETCHRIG_BROWSER_LIVE", "1") == "1",
                      antialias=os.environ.get("SKETCHRIG_BROWSER_ANTIALIAS", "1") == "1")
    vertices = rig.rest_vertices
    colors = MARKER_COLORS[:len(marks)]
    tool.viewport.set_markers(vertices[marks], colors, size=7)
    pixels = tool.camera.project(vertices[lip])[0]
    mouth_pixels = tool.camera.project(vertices[mouth])[0]
    low, high = mouth_pixels.min(axis=0) - 12, mouth_pixels.max(axis=0) + 40
    extras = {
        "face": face or os.environ.get("SKETCHRIG_BROWSER_FACE", "demo"), "n_vertices": int(rig.n_vertices),
        "rest": [float(v) for v in rig.rest], "size": [width, height],
        "markers": {"points": vertices[marks].tolist(), "colors": [list(c) for c in colors]},
        "strokes": {"reference": pixels.tolist(), "target": (pixels + [0, 28]).tolist()},
        "mouth_box": [float(low[0]), float(low[1]), float(high[0]), float(high[1])],
        "target_strokes": [],
    }
    tool.recorder = StateRecorder(tool, state_path or os.environ.get("SKETCHRIG_BROWSER_STATE"), extras)
    record_target_strokes(tool, extras["target_strokes"])
    if os.environ.get("SKETCHRIG_BROWSER_TRACE"):
        tool.recorder.trace = trace_geometry(tool.viewport, os.environ["SKETCHRIG_BROWSER_TRACE"])
    return tool


# --------------------------------------------------------------------------- player page
#: The Player page's clip: frames, rate, and the frame where the jaw is widest open.
PLAYER_FRAMES, PLAYER_FPS = 24, 8.0
PLAYER_SIZE = (480, 360)


def player_clip(rig, frames=PLAYER_FRAMES, fps=PLAYER_FPS):
    """An animation that opens the jaw and closes it again, a video of a bar that moves with it, its track."""
    from sketchrig_nb import Animation, TrackedCurves, read_video

    t = np.arange(frames) / (frames - 1)
    x = np.tile(np.asarray(rig.rest, float), (frames, 1))
    x[:, rig.names.index("jawOpen")] = 0.8 * np.sin(np.pi * t)
    animation = Animation(x=x, energy=np.zeros(frames), pixel_error=np.full(frames, 0.5), time=np.zeros(frames),
                          names=rig.names, fps=fps)
    height, width = 120, 160
    video = np.full((frames, height, width, 3), 40, np.uint8)
    rows = (30 + 60 * np.sin(np.pi * t)).astype(int)
    for frame, row in enumerate(rows):
        video[frame, row:row + 8, 20:140] = (60, 200, 240)  # BGR: a yellow bar going down and up
    points = np.stack([np.column_stack([np.linspace(20, 140, 8), np.full(8, row + 4.0)]) for row in rows])[:, None]
    tracks = TrackedCurves(points, np.ones(points.shape[:3], bool), ("bar",), fps=fps, image_size=(width, height))
    return animation, read_video(video, fps=fps), tracks


class PlayerRecorder:
    """Writes the Player's state (frame, what the viewport shows, acknowledgements) to a JSON file."""

    def __init__(self, player, path, extras):
        self.player, self.path, self.extras = player, path, extras
        self.writes = 0
        self.frames_shown = set()
        self._lock = threading.RLock()  # a state is taken and written at once: see StateRecorder
        player.observe(self.write, names=["frame", "message"])
        player.viewport.on_stroke(self.write, "ready")
        self.write()

    def write(self, change=None):
        if not self.path:
            return
        with self._lock:
            self.writes += 1
            player, viewport = self.player, self.player.viewport
            self.frames_shown.add(int(player.frame))
            jaw = player.rig.names.index("jawOpen")
            # What the kernel last put on the face, read back from the mesh: its jaw opening.
            shown = float(viewport.vertices[self.extras["probe"], 1].mean())
            state = dict(self.extras, writes=self.writes, time=time.time(), busy=False, frame=int(player.frame),
                         playing=bool(player.play.playing), jaw=float(player.animation.x[player.frame, jaw]),
                         probe_y=shown, frames_seen=sorted(self.frames_shown), pushes=viewport.pushes,
                         acks=viewport.acks, in_flight=viewport.in_flight, **geometry_accounting(viewport),
                         error=getattr(player, "error", ""), camera=viewport.camera.to_dict(),
                         message=player.message, last_pass=player.last_pass, dropped=player.dropped)
            write_json(self.path, state)


def build_player(width=PLAYER_SIZE[0], height=PLAYER_SIZE[1], state_path=None):
    """A Player on the demo face (or the test sheet), with the clip of :func:`player_clip` and a state file."""
    from sketchrig_nb.widgets import Player

    rig, camera, lip, marks, mouth = load_face(width, height)
    animation, video, tracks = player_clip(rig)
    player = Player(rig, animation, video, tracks, camera=camera, width=width, height=height,
                    antialias=os.environ.get("SKETCHRIG_BROWSER_ANTIALIAS", "1") == "1",
                    realtime=os.environ.get("SKETCHRIG_BROWSER_REALTIME", "1") == "1")
    jaw = rig.names.index("jawOpen")
    widest = int(np.argmax(animation.x[:, jaw]))
    moved = np.linalg.norm(rig.deform(animation.x[widest]) - rig.rest_vertices, axis=1)
    probe = np.flatnonzero(moved > 0.5 * moved.max())  # the vertices the jaw moves most
    pixels = player.viewport.camera.project(rig.rest_vertices[moved > 0.1 * moved.max()])[0]
    low, high = pixels.min(axis=0) - 10, pixels.max(axis=0) + 10
    rest_y = float(rig.rest_vertices[probe, 1].mean())
    extras = {"n_frames": animation.n_frames, "fps": animation.fps, "size": [width, height], "widest": widest,
              "probe": probe.tolist(), "rest_probe_y": rest_y,
              "widest_probe_y": float(rig.deform(animation.x[widest])[probe, 1].mean()),
              "mouth_box": [float(low[0]), float(low[1]), float(high[0]), float(high[1])]}
    player.recorder = PlayerRecorder(player, state_path or os.environ.get("SKETCHRIG_BROWSER_STATE"), extras)
    return player


def trace_geometry(viewport, path):
    """Append to ``path`` one JSON line per position message sent and per version report (debugging).

    Set ``SKETCHRIG_BROWSER_TRACE`` to a file to get it for the PosingTool page
    (``Page.settle`` then writes the page's side next to it, ``<file>.page``).
    Each line has the time, the thread (under JupyterLab 4 and Notebook 7 the
    reports come on a kernel subshell's thread as well as the main one) and
    the viewport's counts.
    """
    position = viewport.geometry.attributes["position"]
    send = position._send
    start = time.time()

    def log(**record):
        with open(path, "a") as handle:
            handle.write(json.dumps(dict(t=round(time.time() - start, 4), th=threading.current_thread().name,
                                          sent=viewport.sent,
                                          applied=viewport.applied, **record)) + "\n")

    def traced_send(msg, buffers=None):
        log(out=msg.get("method"), keys=sorted(msg.get("state", {})), nbuf=len(buffers or []))
        return send(msg, buffers)

    position._send = traced_send
    position.observe(lambda change: log(version=change["new"]), names="version")
    original = position.set_state

    def traced_set_state(state):
        log(received=sorted(state), state={k: v for k, v in state.items() if k != "array"})
        return original(state)

    position.set_state = traced_set_state
    return log
