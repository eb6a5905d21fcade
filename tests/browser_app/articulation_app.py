"""The ArticulationTool page the articulation browser test serves with Voila, and its state file.

``build()`` makes an :class:`~sketchrig_nb.widgets.ArticulationTool` on the
demo face and, after every change, writes the tool's state plus what a test
needs (the scripted strokes in view pixels, the previewed and the added
deformers' reference curves) to the JSON file named by
``SKETCHRIG_BROWSER_STATE``.
"""
from __future__ import annotations

import os
import threading
import time

import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.widgets import ArticulationTool
from sketchrig_nb.widgets._tool import write_json

WIDTH, HEIGHT = 640, 480


def ellipse(centre, half_size, count=48) -> np.ndarray:
    """A closed loop of ``count`` pixels (count, 2) around ``centre`` with half-axes ``half_size``."""
    t = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.column_stack([centre[0] + half_size[0] * np.cos(t), centre[1] + half_size[1] * np.sin(t)])


def strokes(camera) -> dict:
    """The four strokes of one deformer (jaw drop) in view pixels, as a person would draw them.

    The general lasso takes the mouth and chin, the specific one the lower
    lip; the sketched reference runs along the lower lip, a little below
    its middle line (so it differs from the estimated curve), and the
    target 25 px below that.
    """
    rig = datasets.demo_face()
    lip = camera.project(rig.rest_vertices[datasets.demo_face_features()["lower_lip"]])[0]
    low, high = lip.min(axis=0), lip.max(axis=0)
    centre, half = (low + high) / 2, (high - low) / 2
    # An arc over the body of the lower lip, from one corner region to the other.
    x = np.linspace(low[0] + 10, high[0] - 10, 14)
    y = low[1] + 0.7 * (high[1] - low[1]) * (1 - ((x - centre[0]) / half[0]) ** 2)
    reference = np.column_stack([x, y])
    return {
        "general": ellipse(centre + [0, 25], (half[0] * 1.7, half[1] * 4.0), 64).tolist(),
        "specific": ellipse(centre + [0, 8], (half[0] * 0.8, half[1] * 1.2), 40).tolist(),
        "reference": reference.tolist(),
        "target": (reference + [0, 25]).tolist(),
    }


class StateRecorder:
    """Writes the tool's state to a JSON file after every change (atomically)."""

    def __init__(self, tool, path, extras):
        self.tool, self.path, self.extras = tool, path, extras
        self.writes = 0
        # A state is taken and written at once: changes come on two kernel threads (see app.StateRecorder).
        self._lock = threading.RLock()
        tool.observe(self.write, names=["revision", "message", "error", "mode"])
        tool.viewport.on_stroke(self.write, "ready")
        posing = tool.rig_panel.posing
        posing.observe(self.write, names=["revision", "message", "error", "busy"])
        posing.viewport.on_stroke(self.write, "ready")
        self.write()

    def write(self, change=None):
        if not self.path:
            return
        with self._lock:
            self.writes += 1
            tool = self.tool
            listed = lambda a: None if a is None else np.asarray(a).tolist()  # noqa: E731
            state = tool.state()
            state.update(self.extras, writes=self.writes, time=time.time(), busy=tool.busy,
                         in_flight=tool.viewport.in_flight,
                         preview_reference=listed(None if tool.preview is None else tool.preview.reference),
                         deformer_references=[listed(d.reference) for d in tool.rig.deformers],
                         next_stroke=tool.next_stroke.value, pid=os.getpid(),
                         posing={"names": list(tool.rig_panel.posing.rig.names),
                                 "pose": list(tool.rig_panel.posing.pose), "error": tool.rig_panel.posing.error,
                                 "message": tool.rig_panel.posing.message, "busy": tool.rig_panel.posing.busy,
                                 "in_flight": tool.rig_panel.posing.viewport.in_flight,
                                 "counts": dict(tool.rig_panel.posing.counts)})
            write_json(self.path, state)


def build(width=WIDTH, height=HEIGHT, state_path=None):
    """The ArticulationTool the page shows, with a state file."""
    rig = datasets.demo_face()
    camera = datasets.demo_camera(width, height)
    tool = ArticulationTool(rig, camera=camera, width=width, height=height,
                            antialias=os.environ.get("SKETCHRIG_BROWSER_ANTIALIAS", "1") == "1")
    extras = {"size": [width, height], "scripted": strokes(tool.camera)}
    tool.recorder = StateRecorder(tool, state_path or os.environ.get("SKETCHRIG_BROWSER_STATE"), extras)
    return tool


def build_demo_page(width=WIDTH, height=HEIGHT, state_path=None):
    """The page ``sketchrig demo`` serves (:func:`sketchrig_nb.demo_app.page.build_demo`), with a state file.

    The Articulation tab saves into ``$SKETCHRIG_BROWSER_FOLDER``.
    """
    from sketchrig_nb.demo_app.page import build_demo

    tabs, _, tool = build_demo(width, height, folder=os.environ.get("SKETCHRIG_BROWSER_FOLDER"),
                               antialias=os.environ.get("SKETCHRIG_BROWSER_ANTIALIAS", "1") == "1")
    extras = {"size": [width, height], "scripted": strokes(tool.camera)}
    tool.recorder = StateRecorder(tool, state_path or os.environ.get("SKETCHRIG_BROWSER_STATE"), extras)
    return tabs
