"""The before/after picture sheet of bench_smoothness (issue 25), drawn with sketchrig_nb.render."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from bench_smoothness import NOTEBOOK_POSE, SETTINGS, mesh_edges, normal_jumps, notebook_rig
from PIL import Image

from sketchrig_nb import datasets, render
from sketchrig_nb.camera import Camera
from sketchrig_nb.datasets.demo_rig import FaceFeatures, build_demo_rig

SIZE = (300, 225)
#: Creases show best in a light that rakes across the face from above.
RAKE = np.array([0.35, 0.75, 0.0])


def _close_camera(camera, centre, span):
    """A camera looking along ``camera``'s direction at ``centre`` with about ``span`` world units in view."""
    forward = camera.forward
    distance = span / (2 * np.tan(np.radians(15)))
    return Camera.look_at(np.asarray(centre) - forward * distance, centre, fov=30, width=SIZE[0], height=SIZE[1])


def _heat(rest, posed, faces, scale=25.0):
    """Vertex colours (V, 3): base colour, reddening with the largest normal-jump increase of an edge there."""
    edges = mesh_edges(faces)
    increase = normal_jumps(posed, faces, edges) - normal_jumps(rest, faces, edges)
    per_vertex = np.zeros(len(rest))
    np.maximum.at(per_vertex, edges[:, 0], increase)
    np.maximum.at(per_vertex, edges[:, 1], increase)
    t = np.clip(per_vertex / scale, 0.0, 1.0)[:, None]
    return ((1 - t) * np.array([205, 190, 180]) + t * np.array([220, 20, 20])).astype(np.uint8)


def _panel(rig, x, view, heat):
    posed = rig.deform(x)
    light = -view.forward + RAKE
    if heat:
        colours = _heat(rig.rest_vertices, posed, rig.faces)
        return render.snapshot(posed, rig.faces, view, vertex_colors=colours, light=light, supersample=2)
    return render.snapshot(posed, rig.faces, view, light=light, supersample=2)


def _pose(rig, values):
    x = np.zeros(rig.n_params)
    for name, value in values.items():
        x[rig.index(name)] = value
    return x


def _cases():
    """(title, {stage: (rig, x)}, view) for the worst cases the benchmark finds."""
    built = {}
    for stage, settings in SETTINGS.items():
        notebook, notebook_camera = notebook_rig(**settings)
        demo, demo_camera = build_demo_rig(**settings)
        built[stage] = {"notebook": notebook, "demo": demo}
        path = datasets.ict_facekit_path()
        if path is not None:
            built[stage]["ICT"], ict_camera = build_demo_rig(FaceFeatures.ict(path), **settings)
    notebook, demo = built["after"]["notebook"], built["after"]["demo"]
    chin = notebook.rest_vertices[notebook.deformers[notebook.index("lowerLipDown")].vertex_ids].mean(axis=0)
    cases = [
        ("notebook 01, the seam pose",
         {s: (r["notebook"], _pose(r["notebook"], NOTEBOOK_POSE)) for s, r in built.items()},
         _close_camera(notebook_camera, chin, 7.0)),
        ("notebook 01: jawDrop at 1",
         {s: (r["notebook"], _pose(r["notebook"], {"jawDrop": 1.0})) for s, r in built.items()},
         _close_camera(notebook_camera, chin, 8.0)),
    ]
    brow = demo.deformers[demo.index("brow_up_L")]
    cases.append(("demo face: brow_up_L at 1",
                  {s: (r["demo"], _pose(r["demo"], {"brow_up_L": 1.0})) for s, r in built.items()},
                  _close_camera(demo_camera, brow.reference.mean(axis=0), 6.0)))
    jaw = demo.deformers[demo.index("jaw_open")]
    centre = demo.rest_vertices[jaw.vertex_ids].mean(axis=0)
    for title, view in (("demo face: jaw_open at 1, from below", demo_camera.orbit(elevation=-20)),
                        ("demo face: jaw_open at 1, the jawline", demo_camera.orbit(azimuth=50, elevation=-20))):
        cases.append((title, {s: (r["demo"], _pose(r["demo"], {"jaw_open": 1.0})) for s, r in built.items()},
                      _close_camera(view, centre, 10.0)))
    smile = demo.deformers[demo.index("smile_L")]
    cases.append(("demo face: smile_L at 1",
                  {s: (r["demo"], _pose(r["demo"], {"smile_L": 1.0})) for s, r in built.items()},
                  _close_camera(demo_camera, smile.reference.mean(axis=0), 5.0)))
    if "ICT" in built["after"]:
        ict = built["after"]["ICT"]
        brow = ict.deformers[ict.index("brow_up_L")]
        cases.append(("ICT-FaceKit: brow_up_L at 1",
                      {s: (r["ICT"], _pose(r["ICT"], {"brow_up_L": 1.0})) for s, r in built.items()},
                      _close_camera(ict_camera, brow.reference.mean(axis=0), 7.0)))
    return cases


def picture_sheet(path) -> np.ndarray:
    """Write the sheet (one row per case: before, after, each shaded and with its increase in red) as PNG."""
    rows = []
    for title, stages, view in _cases():
        images, labels = [], []
        for stage in ("before", "after"):
            rig, x = stages[stage]
            images += [_panel(rig, x, view, heat=False), _panel(rig, x, view, heat=True)]
            labels += [f"{title}: {stage}", f"{stage}: normal-jump increase (red: 25 deg)"]
        row = render.side_by_side(images, labels)
        rows.append(row)
    width = max(r.shape[1] for r in rows)
    padded = [np.pad(r, ((0, 6), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows]
    sheet = np.vstack(padded)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    # 256 colours keep the shading's gradients and a third of the bytes.
    Image.fromarray(sheet).quantize(256, dither=Image.Dither.FLOYDSTEINBERG).save(path, optimize=True)
    return sheet
