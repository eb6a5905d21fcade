"""Write the shipped example for ``sketchrig animate --curves``: curves on GRID's bbaf2n and on the demo face.

The "video" polylines are the detector's landmarks on frame 0 of
``$SKETCHRIG_DATA/grid/bbaf2n.mpg`` (:func:`sketchrig_nb.video.automatic_curves`);
the "mesh" polylines are the same landmarks of the demo face
(:func:`sketchrig_nb.video.rig_landmarks`, found on its renders) seen by
``datasets.demo_camera(640, 480)``, the view ``sketchrig export-demo-rig``
writes as camera.json. Both run image-left to image-right, point for point.

    python examples/build_example_curves.py   # needs SKETCHRIG_DATA/grid and the video extra
"""
from __future__ import annotations

import json
import sys

import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.datasets.examples import example_path
from sketchrig_nb.video import LANDMARK_LAYOUTS, automatic_curves, read_video, rig_landmarks

CLIP = "bbaf2n"
#: The face's curves without the chin (the jaw line is the detector's least sure landmarks).
NAMES = ("brow_R", "brow_L", "upper_lid_R", "lower_lid_R", "upper_lid_L", "lower_lid_L",
         "outer_upper_lip", "outer_lower_lip")


def example_curves(video, rig, camera) -> dict:
    """{name: {"video": [[x, y], ...], "mesh": [[x, y], ...]}} in pixels, rounded to 0.01 px."""
    frame0, _ = automatic_curves(video, 0, names=NAMES)
    ids = rig_landmarks(rig)
    spec = LANDMARK_LAYOUTS["68"]["curves"]
    mesh = {n: camera.project(rig.rest_vertices[ids[spec[n]]])[0] for n in NAMES}
    return {n: {"video": np.round(frame0[n], 2).tolist(), "mesh": np.round(mesh[n], 2).tolist()} for n in NAMES}


def curves_text(curves) -> str:
    """The curves file as JSON with one polyline a line."""
    lines = []
    for name, entry in curves.items():
        polylines = ",\n".join(f'    "{key}": {json.dumps(entry[key])}' for key in ("video", "mesh"))
        lines.append(f'  "{name}": {{\n{polylines}\n  }}')
    return "{\n" + ",\n".join(lines) + "\n}\n"


def main() -> int:
    grid = datasets.grid_path()
    if grid is None or not (grid / f"{CLIP}.mpg").exists():
        print(f"needs $SKETCHRIG_DATA/grid/{CLIP}.mpg", file=sys.stderr)
        return 1
    camera = datasets.demo_camera(640, 480)
    curves = example_curves(read_video(grid / f"{CLIP}.mpg", max_frames=2), datasets.demo_face(), camera)
    example_path("grid_bbaf2n_curves.json").write_text(curves_text(curves))
    example_path("demo_camera.json").write_text(json.dumps(camera.to_dict(), indent=1) + "\n")
    print(f"wrote {example_path('grid_bbaf2n_curves.json')} and {example_path('demo_camera.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
