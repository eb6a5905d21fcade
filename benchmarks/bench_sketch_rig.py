"""Sketch-rig benchmark: the 15-deformer SketchRig next to a 15-shape blend-shape rig.

Run from the repository root::

    python benchmarks/bench_sketch_rig.py            # full run
    python benchmarks/bench_sketch_rig.py --quick    # fewer repeats and targets

Both rigs live on the demo face (same mesh). The SketchRig is the one
``sketchrig_nb.datasets.demo_rig`` builds from scripted strokes (eyelids,
eyebrows, cheeks, jaw, six lip motions). Figures are medians over repeats
measured side by side in one run; ratios matter more than absolute times on
a shared machine. Pose targets are the reference curve's anchors posed at
known parameters and projected, so the image error of the found pose is the
mean pixel distance from where the true pose puts the anchors.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import median_seconds

from sketchrig_nb import datasets
from sketchrig_nb.datasets.demo_rig import FaceFeatures, build_demo_rig
from sketchrig_nb.posing import pose
from sketchrig_nb.surface import Surface, project_stroke  # noqa: E402


def evaluation_rows(name, rig, subsets, repeats):
    """Full-mesh and subset evaluation times; α changes every call, as in a solve."""
    rng = np.random.default_rng(0)
    xs = rng.uniform(0.05, 1, (64, rig.n_params))
    counter = iter(range(10 ** 9))
    full = median_seconds(lambda: rig.deform(xs[next(counter) % 64]), repeats)
    print(f"| {name} | full mesh ({rig.n_vertices} vertices) | {full * 1e3:.2f} ms |")
    for label, ids in subsets.items():
        fresh = median_seconds(lambda ids=ids: rig.deform(xs[next(counter) % 64], ids), repeats * 10)
        same = median_seconds(lambda ids=ids: rig.deform(xs[0], ids), repeats * 10)
        print(f"| {name} | {label} ({len(ids)} vertices), new x each call | {fresh * 1e6:.0f} us |")
        print(f"| {name} | {label} ({len(ids)} vertices), same x | {same * 1e6:.0f} us |")


def pose_rows(name, rig, camera, curves, count, seed):
    """Median pose() time and image error per solver over targets from known parameters."""
    rng = np.random.default_rng(seed)
    for curve_name, curve in curves.items():
        moving = np.flatnonzero(rig.influence(curve.vertex_ids) > 1e-9)
        cases = []
        for _ in range(count):
            x = np.zeros(rig.n_params)
            x[moving] = rng.uniform(0.1, 0.9, moving.size)
            cases.append((x, camera.project(curve.points(rig.deform(x)))[0]))
        for solver in ("irls", "simplex"):
            times, errors, misses = [], [], []
            for x_true, target in cases:
                result = pose(rig, camera, curve, target, solver=solver)
                times.append(result.time)
                found = camera.project(curve.points(rig.deform(result.x)))[0]
                errors.append(np.linalg.norm(found - target, axis=1).mean())
                misses.append(np.abs(result.x - x_true)[moving].max())
            print(f"| {name} | {curve_name} ({moving.size} params move it) | {solver} | "
                  f"{np.median(times) * 1e3:.1f} ms | {np.median(errors):.3f} px | {np.max(errors):.3f} px | "
                  f"{np.median(misses):.3f} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and targets")
    args = parser.parse_args()
    repeats, count = (20, 3) if args.quick else (100, 8)

    features = FaceFeatures.demo()
    started = time.perf_counter()
    sketch, camera = build_demo_rig(features)
    print(f"built the 15-deformer SketchRig from scripted strokes in {time.perf_counter() - started:.1f} s\n")
    blend = datasets.demo_face().subset(datasets.DEMO_FIFTEEN)
    surface = Surface(sketch.rest_vertices, sketch.faces)
    curves = {}
    for line in ("lower_lip", "upper_lid_L", "brow_R"):
        stroke = camera.project(sketch.rest_vertices[features.lines[line]])[0]
        curves[line] = project_stroke(surface, camera, stroke)
    union = np.unique(np.concatenate([c.vertex_ids for c in curves.values()]))
    region = np.unique(np.concatenate([d.vertex_ids for d in sketch.deformers]))
    subsets = {"lower-lip curve": curves["lower_lip"].vertex_ids, "three curves": union,
               "150 random region vertices": np.sort(np.random.default_rng(1).choice(region, 150, replace=False))}

    print("| rig | evaluation | median time |")
    print("| --- | --- | --- |")
    evaluation_rows("SketchRig (15 deformers)", sketch, subsets, repeats)
    evaluation_rows("BlendShapeRig (15 shapes)", blend, subsets, repeats)

    print("\n| rig | reference curve | solver | median time | median error | worst error | median |x - x_true| |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    pose_rows("SketchRig", sketch, camera, curves, count, seed=2)
    pose_rows("BlendShapeRig", blend, camera, {"lower_lip": curves["lower_lip"]}, count, seed=2)


if __name__ == "__main__":
    main()
