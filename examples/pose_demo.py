"""Pose the demo face from two strokes and write a picture: the README's first example.

    python examples/pose_demo.py [out.png]
"""
import sys

import numpy as np

import sketchrig_nb as sk
from sketchrig_nb import datasets, render

rig = datasets.demo_face()  # a BlendShapeRig of 29 ARKit-named shapes, generated offline
camera = datasets.demo_camera(360, 400)
surface = sk.Surface(rig.rest_vertices, rig.faces)

# Strokes stand in for a person's: along the lower lip, then a target 12 px lower in the middle.
lip = camera.project(rig.rest_vertices[datasets.demo_face_features()["lower_lip"]])[0]
reference = sk.project_stroke(surface, camera, lip)
bend = np.sin(np.linspace(0, np.pi, len(lip)))
target = lip + np.column_stack([np.zeros(len(lip)), 12 * bend])

result = sk.pose(rig, camera, reference, target)
moved = {name: round(float(value), 3) for name, value in zip(rig.names, result.x) if value}
print(f"pose found in {result.time * 1e3:.1f} ms, {result.pixel_error:.2f} px from the target stroke:")
print(moved)
print("returned to rest by the cleanup stage:", result.reset_names or "none")

posed = rig.deform(result.x)
before = render.snapshot(rig.rest_vertices, rig.faces, camera, curves=[reference.points(rig.rest_vertices)],
                         strokes=[target])
after = render.snapshot(posed, rig.faces, camera, curves=[reference.points(posed)], strokes=[target])
path = sys.argv[1] if len(sys.argv) > 1 else "pose_demo.png"
from PIL import Image  # noqa: E402  (Pillow is a dependency of the snapshot renderer)

Image.fromarray(render.side_by_side([before, after], ["sketched: reference green, target blue", "posed"])).save(path)
print("wrote", path)
