"""The page ``sketchrig demo`` shows: the Posing and Articulation tools on the demo face, in two tabs.

Built here rather than in ``app.ipynb`` so that the browser tests serve
exactly the demo's widgets (``tests/browser_app/demo.ipynb``).
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["build_demo", "FOLDER_VARIABLE"]

#: The environment variable naming where the Articulation tab saves its rig (``sketchrig demo`` sets it
#: to ``sketched_rig`` in the folder it was started from: the kernel runs in the package's folder).
FOLDER_VARIABLE = "SKETCHRIG_DEMO_FOLDER"


def build_demo(width: int = 640, height: int = 480, folder=None, antialias: bool = True):
    """The demo's two tools in a Tab; returns (tab, posing tool, articulation tool).

    Parameters
    ----------
    width, height : int
        Each view's size, pixels.
    folder : str or Path, optional
        Where the Articulation tab's Pose & save page saves (``$SKETCHRIG_DEMO_FOLDER``,
        else ``~/sketched_rig``).
    antialias : bool
        Smooth edges in the 3D views.
    """
    import ipywidgets as widgets

    from .. import datasets
    from ..widgets import ArticulationTool, PosingTool

    if folder is None:
        folder = os.environ.get(FOLDER_VARIABLE) or Path.home() / "sketched_rig"
    rig = datasets.demo_face()
    camera = datasets.demo_camera(width, height)
    posing = PosingTool(rig, camera=camera, width=width, height=height, antialias=antialias)
    articulation = ArticulationTool(rig, camera=camera, width=width, height=height, antialias=antialias,
                                    folder=folder)
    tabs = widgets.Tab(children=[posing, articulation])
    for index, title in enumerate(("Posing", "Articulation")):
        tabs.set_title(index, title)
    return tabs, posing, articulation
