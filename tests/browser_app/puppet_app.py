"""The pages ``tests/test_browser_puppet.py`` serves with Voila: a bare Webcam, and a PuppetTool.

Each writes its state to the JSON file named by ``SKETCHRIG_BROWSER_STATE``
(what the kernel received, posed and measured), so the test checks the
kernel's side without reaching into it.
"""
from __future__ import annotations

import base64
import json
import os
import threading
import time

import cv2
import numpy as np

from sketchrig_nb.video import inner_lip_gap
from sketchrig_nb.widgets import Webcam
from sketchrig_nb.widgets._tool import write_json

#: Pixels (width, height) of the grey thumbnail kept of each frame posed, by which the test finds
#: the clip's frame the camera sent (fine enough to tell a talking face's frames apart).
THUMBNAIL = (40, 30)


def thumbnail(image) -> str:
    """A frame (H, W, 3) BGR as a base64 (30, 40) uint8 grey thumbnail."""
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return base64.b64encode(cv2.resize(grey, THUMBNAIL, interpolation=cv2.INTER_AREA).tobytes()).decode()


def webcam_state(webcam) -> dict:
    """The Webcam's figures, JSON-ready."""
    return {"running": webcam.running, "status": webcam.status, "received": webcam.frames_received,
            "refused": webcam.frames_refused, "sent": webcam.frames_sent, "dropped": webcam.frames_dropped,
            "missed": webcam.frames_missed,
            "lost": webcam.frames_lost, "latency_median": webcam.latency_median,
            "latency_p95": webcam.latency_p95, "mesh_latency_median": webcam.mesh_latency_median,
            "mesh_latency_p95": webcam.mesh_latency_p95, "shown": webcam.frames_shown, "stages": webcam.latency_stages,
            "label": webcam.camera_label, "threads": threading.active_count(),
            "watching": webcam._watch is not None,
            "thread_names": sorted(t.name for t in threading.enumerate()), "pid": os.getpid()}


class Recorder:
    """Writes ``state()`` to a JSON file (atomically, under one lock) at most ``rate`` times a second,
    and at once on a status change."""

    def __init__(self, state, path, rate=10.0):
        self.state, self.path, self.interval = state, path, 1.0 / rate
        self._lock = threading.RLock()
        self._last = 0.0

    def write(self, force=False):
        if not self.path:
            return
        with self._lock:
            now = time.time()
            if not force and now - self._last < self.interval:
                return
            self._last = now
            write_json(self.path, dict(self.state(), time=now))


def build_webcam(state_path=None):
    """A Webcam alone, started, with a callback that keeps the frames' ids and sizes."""
    webcam = Webcam(width=320, height=240, fps=25, encoding=os.environ.get("SKETCHRIG_BROWSER_ENCODING", "jpeg"))
    seen = {"ids": [], "shape": None, "mean": None}

    def on_frame(image, frame_id, captured):
        seen["ids"].append(int(frame_id))
        seen["shape"], seen["mean"] = list(image.shape), float(image.mean())
        recorder.write()

    recorder = Recorder(lambda: dict(webcam_state(webcam), **seen), state_path or
                        os.environ.get("SKETCHRIG_BROWSER_STATE"))
    webcam.on_frame(on_frame)
    webcam.observe(lambda change: recorder.write(force=True), names=["status", "running"])
    webcam.recorder = recorder
    recorder.write(force=True)
    webcam.start()
    return webcam


def build_puppet(state_path=None):
    """A PuppetTool on the ICT face (ICT-15 by default; ``SKETCHRIG_BROWSER_SHAPES=all`` for all 53) fed by a Webcam.

    The state holds the Webcam's figures, the tool's and the viewport's
    geometry accounting. Each frame posed is a line of ``<state>.frames.jsonl``
    (appended, so the state stays small): frame id, kernel seconds, status,
    jawOpen, the face's inner-lip gap (world units), the frame's thumbnail
    (:func:`thumbnail`) and when it was posed (``time.time()``, seconds).
    """
    from sketchrig_nb import datasets
    from sketchrig_nb.widgets import PuppetTool

    path = datasets.ict_facekit_path()
    if path is None:
        raise FileNotFoundError("the puppet page needs SKETCHRIG_DATA with ict-facekit/")
    shapes = os.environ.get("SKETCHRIG_BROWSER_SHAPES", "ict15")
    names = None if shapes == "all" else list(datasets.ICT_MOUTH_FIFTEEN)
    rig = datasets.load_ict_facekit(path, expressions=names, skin_only=True)
    webcam = Webcam(width=320, height=240, fps=25, encoding=os.environ.get("SKETCHRIG_BROWSER_ENCODING", "jpeg"))
    size = int(os.environ.get("SKETCHRIG_BROWSER_VIEW", "400"))
    tool = PuppetTool(rig, source=webcam, width=size, height=size,
                      antialias=os.environ.get("SKETCHRIG_BROWSER_ANTIALIAS", "1") == "1")
    jaw = rig.names.index("jawOpen")
    lips = np.asarray(tool.pipeline.landmark_ids)
    state_path = state_path or os.environ.get("SKETCHRIG_BROWSER_STATE")
    frames_path = f"{state_path}.frames.jsonl" if state_path else None
    frames = []
    # The page's figures start again after this many posed frames: the first frames pay for compiling
    # and the detector's start, which says nothing of the steady latency.
    warm = {"frames": int(os.environ.get("SKETCHRIG_BROWSER_WARMUP", "25")), "done": False}

    def on_frame(image, frame_id, captured):
        # Runs after the tool's own callback (added first): its pose of this frame is known.
        gap = float(inner_lip_gap(rig.deform(tool._shown)[lips][None])[0])
        frames.append(tool.live_status)
        if frames_path:
            with open(frames_path, "a") as out:
                out.write(json.dumps([int(frame_id), tool.frame_seconds, tool.live_status, float(tool._shown[jaw]),
                                      gap, thumbnail(image), time.time()]) + "\n")
        if not warm["done"] and frames.count("posed") >= warm["frames"]:
            warm["done"] = True
            webcam.reset_figures()
        recorder.write()

    def state():
        viewport = tool.viewport
        return dict(webcam_state(webcam), frames_posed=tool.frames_posed, live_status=tool.live_status,
                    pose_rate=tool.pose_rate, message=tool.message, error=tool.error, shapes=len(rig.names),
                    names=list(rig.names),
                    n_vertices=int(rig.n_vertices), frames_recorded=len(frames), sent_meshes=viewport.sent,
                    applied_meshes=viewport.applied, mesh_in_flight=viewport.in_flight,
                    recording=tool.recording, warmed_up=warm["done"])

    recorder = Recorder(state, state_path)
    webcam.on_frame(on_frame)
    webcam.observe(lambda change: recorder.write(force=True), names=["status", "running"])
    tool.observe(lambda change: recorder.write(force=True), names=["message", "error", "live_status"])
    tool.recorder = recorder
    recorder.write(force=True)
    return tool
