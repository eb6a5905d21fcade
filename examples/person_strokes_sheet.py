"""The same person-like strokes posed by eq. 2 alone and by the artist's prior: docs/person_strokes.png.

    python examples/person_strokes_sheet.py [out.png]      # ICT-FaceKit rows too when SKETCHRIG_DATA is set

Each row: the stroke(s) drawn on the rest face (reference green, stroke
blue), the pose of ``pose(..., prior=None)`` (eq. 2 + eq. 3 alone, the
default before the prior) and that of ``pose(...)`` (``prior="artist"``),
each labelled with the shapes it uses (|x| > 0.05). Strokes come from
:func:`sketchrig_nb.strokes.person_stroke` (seeded).
"""
from __future__ import annotations

import sys

import numpy as np

from sketchrig_nb import datasets, render
from sketchrig_nb.camera import Camera
from sketchrig_nb.datasets.demo_rig import FaceFeatures
from sketchrig_nb.posing import pose
from sketchrig_nb.strokes import person_stroke, resample_polyline
from sketchrig_nb.surface import Surface, project_stroke


def reference(rig, camera, ids):
    """A 24-point reference curve along a feature's rest image."""
    pixels = resample_polyline(camera.project(rig.rest_vertices[ids])[0], 24)
    return project_stroke(Surface(rig.rest_vertices, rig.faces), camera, pixels)


def meant(rig, camera, curve, shapes):
    """The curve's image at a pose of named shapes: what the person means."""
    x = rig.rest.copy()
    for name, value in shapes.items():
        x[rig.names.index(name)] = value
    return camera.project(curve.points_from_subset(rig.deform(x, curve.vertex_ids)))[0]


def row(rig, camera, curves, strokes, title):
    """Three pictures (drawn, eq. 2 alone, artist) side by side, and the shapes each pose uses."""
    many = len(curves) > 1
    ref = list(curves) if many else curves[0]
    target = list(strokes) if many else strokes[0]
    pictures, labels, used = [], [], {}
    rest_curves = [c.points(rig.rest_vertices) for c in curves]
    pictures.append(render.snapshot(rig.rest_vertices, rig.faces, camera, curves=rest_curves, strokes=strokes,
                                    supersample=2))
    labels.append(f"{title}: drawn")
    for name, options in (("eq. 2 alone", {"prior": None}), ("artist", {})):
        result = pose(rig, camera, ref, target, **options)
        posed = rig.deform(result.x)
        on = {rig.names[k]: round(float(result.x[k]), 2) for k in np.flatnonzero(np.abs(result.x) > 0.05)}
        used[name] = on
        pictures.append(render.snapshot(posed, rig.faces, camera, curves=[c.points(posed) for c in curves],
                                        strokes=strokes, supersample=2))
        labels.append(f"{name}: {len(on)} shape{'' if len(on) == 1 else 's'}")
    return render.side_by_side(pictures, labels), used


def demo_rows(rng):
    rig, camera, lines = datasets.demo_face(), datasets.demo_camera(360, 300), FaceFeatures.demo().lines
    lower = reference(rig, camera, lines["lower_lip"])
    upper = reference(rig, camera, lines["upper_lip"])
    # The case: the lower lip drawn 18 px lower in the middle, by hand.
    rest = camera.project(lower.points(rig.rest_vertices))[0]
    bend = np.sin(np.linspace(0, np.pi, len(rest)))
    yield row(rig, camera, [lower], [person_stroke(rest + np.outer(18 * bend, [0, 1]), rng)], "demo, lip 18 px down")
    smile = {"mouthSmile_L": 0.7, "mouthSmile_R": 0.7, "jawOpen": 0.2}
    strokes = [person_stroke(meant(rig, camera, c, smile), rng) for c in (upper, lower)]
    yield row(rig, camera, [upper, lower], strokes, "demo, smile")


def ict_rows(rng):
    path = datasets.ict_facekit_path()
    if path is None:
        return
    rig = datasets.load_ict_facekit(path, skin_only=True, workers=2)
    lines = FaceFeatures.ict(path).lines
    camera = Camera.look_at([0, -1, 51], [0, -1, 10], fov=30, width=360, height=300)
    upper, lower = (reference(rig, camera, lines[k]) for k in ("upper_lip", "lower_lip"))
    brow = reference(rig, camera, lines["brow_L"])
    open_mouth = {"jawOpen": 0.35, "mouthSmile_L": 0.4, "mouthSmile_R": 0.4}
    strokes = [person_stroke(1.3 * (meant(rig, camera, c, open_mouth) - meant(rig, camera, c, {}))
                             + meant(rig, camera, c, {}), rng) for c in (upper, lower)]
    yield row(rig, camera, [upper, lower], strokes, "ICT-53, lips beyond reach")
    yield row(rig, camera, [lower], [person_stroke(meant(rig, camera, lower, {"mouthFrown_L": 0.6,
                                                                              "mouthFrown_R": 0.6}), rng)],
              "ICT-53, frown")
    yield row(rig, camera, [brow], [person_stroke(meant(rig, camera, brow, {"browInnerUp_L": 0.7}), rng)],
              "ICT-53, brow up")


def main(path="person_strokes.png"):
    from PIL import Image
    rng = np.random.default_rng(12)
    rows = []
    for picture, used in (*demo_rows(rng), *ict_rows(rng)):
        rows.append(picture)
        for name, shapes in used.items():
            print(f"  {name}: {shapes}")
    width = max(r.shape[1] for r in rows)
    padded = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    Image.fromarray(np.vstack(padded)).save(path)
    print("wrote", path)


if __name__ == "__main__":
    main(*sys.argv[1:2])
