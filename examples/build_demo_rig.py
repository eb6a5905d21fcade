"""Build the paper's 15-deformer face rig from scripted strokes, save, reload, pose, and draw it.

    python examples/build_demo_rig.py [output-folder]      # default /tmp/sketchrig_demo_rig
    python examples/build_demo_rig.py --ict [folder]       # the ICT-FaceKit face (SKETCHRIG_DATA set)

The builder itself is :mod:`sketchrig_nb.datasets.demo_rig`.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import cv2
import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.datasets.demo_rig import FaceFeatures, build_demo_rig


# ------------------------------------------------------------------- main
def _pose_examples(rig, features, camera, truth):
    """Pose the rig towards targets made from a known pose, one curve at a time.

    Each reference curve is a stroke along a feature projected onto the
    rest mesh; its target stroke is where the known pose puts it. Returns
    [(line, reference, target, result)].
    """
    from sketchrig_nb.posing import pose
    from sketchrig_nb.surface import Surface, project_stroke
    surface = Surface(rig.rest_vertices, rig.faces)
    posed = rig.deform(truth)
    results, x = [], rig.rest.copy()
    for line in ("upper_lid_R", "brow_L", "lower_lip", "upper_lip"):
        stroke = camera.project(rig.rest_vertices[features.lines[line]])[0]
        reference = project_stroke(surface, camera, stroke)
        target = camera.project(reference.points(posed))[0]
        result = pose(rig, camera, reference, target, x0=x)      # warm start: poses build up
        x = result.x
        results.append((line, reference, target, result))
    return results


def main(argv=None):
    from sketchrig_nb.io import load_rig, save_rig
    from sketchrig_nb.render import region_colors, side_by_side, snapshot, weight_colors

    argv = sys.argv[1:] if argv is None else argv
    use_ict = "--ict" in argv
    argv = [a for a in argv if a != "--ict"]
    out = Path(argv[0] if argv else "/tmp/sketchrig_demo_rig")
    out.mkdir(parents=True, exist_ok=True)
    if use_ict:
        path = datasets.ict_facekit_path()
        if path is None:
            raise SystemExit("--ict needs SKETCHRIG_DATA pointing at a folder holding ict-facekit/")
        features = FaceFeatures.ict(path)
    else:
        features = FaceFeatures.demo()
    started = time.perf_counter()
    rig, camera = build_demo_rig(features)
    print(f"built {rig} in {time.perf_counter() - started:.2f} s")
    for deformer in rig.deformers:
        print(f"  {deformer}")
    save_rig(out / "face_rig", rig)
    loaded = load_rig(out / "face_rig")
    x = np.linspace(0.2, 0.9, rig.n_params)
    assert np.array_equal(loaded.deform(x), rig.deform(x)), "save/load must round-trip exactly"
    print(f"saved and reloaded exactly: {out / 'face_rig.json'}")

    vertices, faces = rig.rest_vertices, rig.faces
    snapshot(vertices, faces, camera, path=out / "regions.png", vertex_colors=region_colors(rig.weights()))
    tiles = [snapshot(vertices, faces, camera.with_size(320, 240), vertex_colors=weight_colors(w),
                      curves=[(d.reference, (0, 200, 0)), (d.target, (30, 90, 255))])
             for d, w in zip(rig.deformers, rig.weights())]
    for row in range(0, len(tiles), 5):
        image = side_by_side(tiles[row:row + 5], list(rig.names[row:row + 5]))
        cv2.imwrite(str(out / f"deformers_{row // 5}.png"), image[:, :, ::-1])
    poses = {
        "rest": np.zeros(rig.n_params),
        "blink_smile": _vector(rig, blink_L=1.0, blink_R=1.0, smile_L=1.0, smile_R=1.0, cheek_up_L=0.6,
                               cheek_up_R=0.6),
        "surprise": _vector(rig, brow_up_L=1.0, brow_up_R=1.0, jaw_open=1.0, upper_lip_up=0.5),
        "sneer": _vector(rig, brow_up_L=0.8, blink_R=0.6, upper_lip_up=1.0, frown_R=1.0, lower_lip_down=0.7),
    }
    images = [snapshot(rig.deform(p), faces, camera) for p in poses.values()]
    cv2.imwrite(str(out / "poses.png"), side_by_side(images, list(poses))[:, :, ::-1])
    truth = poses["sneer"]
    tiles = []
    for line, reference, target, result in _pose_examples(loaded, features, camera, truth):
        moved = [i for i in result.active if result.x[i] != 0 or truth[i] != 0]
        found = ", ".join(f"{loaded.names[i]} {result.x[i]:.3f} (true {truth[i]:.2f})" for i in moved)
        print(f"pose from {line}: {result.pixel_error:.3f} px in {result.time * 1e3:.0f} ms: {found}")
        tiles.append(snapshot(loaded.deform(result.x), faces, camera, curves=[reference.points(loaded.rest_vertices)],
                              strokes=[target]))
    labels = ["lid", "+ brow", "+ lower lip", "+ upper lip"]
    cv2.imwrite(str(out / "posing.png"), side_by_side(tiles, labels)[:, :, ::-1])
    print(f"snapshots in {out}")


def _vector(rig, **values):
    x = np.zeros(rig.n_params)
    for name, value in values.items():
        x[rig.index(name)] = value
    return x


if __name__ == "__main__":
    main()
