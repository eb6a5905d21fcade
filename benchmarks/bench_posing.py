"""Posing benchmark: rig evaluation and `pose` against the paper's downhill simplex.

Run from the repository root::

    python benchmarks/bench_posing.py            # demo face, plus ICT when SKETCHRIG_DATA is set
    python benchmarks/bench_posing.py --quick    # fewer targets, no converged simplex on 53 shapes
    python benchmarks/bench_posing.py --scaling-only   # 15 to 500 parameters, dense and local rigs
    python benchmarks/bench_posing.py --prior-cost-only   # the artist prior against prior=None

Every figure is a median over repeats measured side by side in one run on
this machine; ratios matter more than absolute times on a shared machine.
Targets are made by projecting the reference curve's anchors posed at known
random parameters, so the true pose is known and the image-space error is
the mean pixel distance of the posed anchors from where the true pose puts
them.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import median_seconds

from sketchrig_nb import datasets
from sketchrig_nb.camera import Camera
from sketchrig_nb.posing import PoseCache, backend, pose
from sketchrig_nb.rigs import BlendShapeRig
from sketchrig_nb.surface import Surface, project_stroke

ICT_CAMERA = Camera.look_at([0, -5, 60], [0, -5, 0], fov=30, width=640, height=480)
LOWER_LIP_LANDMARKS = [54, 55, 56, 57, 58, 59, 48]


def demo_case():
    rig = datasets.demo_face().subset(datasets.DEMO_FIFTEEN)
    camera = datasets.demo_camera(640, 480)
    ids = datasets.demo_face_features()["lower_lip"]
    return rig, camera, _curve(rig, camera, rig.rest_vertices[ids])


def sketch_case():
    """The 15-deformer SketchRig built from scripted strokes (sketchrig_nb.datasets.demo_rig), lower lip."""
    from sketchrig_nb.datasets.demo_rig import FaceFeatures, build_demo_rig
    features = FaceFeatures.demo()
    rig, camera = build_demo_rig(features)
    return rig, camera, _curve(rig, camera, rig.rest_vertices[features.lines["lower_lip"]])


def ict_cases():
    path = datasets.ict_facekit_path()
    if path is None:
        return []
    rig53 = datasets.load_ict_facekit(path)
    landmarks = datasets.ict_landmarks(path)
    curve = _curve(rig53, ICT_CAMERA, rig53.rest_vertices[landmarks[LOWER_LIP_LANDMARKS]])
    return [("ICT 15 shapes", rig53.subset(datasets.ICT_MOUTH_FIFTEEN), ICT_CAMERA, curve),
            ("ICT 53 shapes", rig53, ICT_CAMERA, curve)]


def _curve(rig, camera, points):
    return project_stroke(Surface(rig.rest_vertices, rig.faces), camera, camera.project(points)[0])


def targets_for(rig, camera, curve, count, seed):
    """(x_true, target stroke) pairs from known random poses (about half the shapes on)."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(count):
        x = rng.uniform(0, 0.8, rig.n_params) * (rng.uniform(size=rig.n_params) < 0.5)
        cases.append((x, project_anchors(rig, camera, curve, x)))
    return cases


def project_anchors(rig, camera, curve, x):
    return camera.project(curve.points_from_subset(rig.deform(x, curve.vertex_ids)))[0]


def evaluation_row(name, rig, curve, repeats=200):
    x = np.random.default_rng(0).uniform(0, 1, rig.n_params)
    full = median_seconds(lambda: rig.deform(x), repeats)
    subset = median_seconds(lambda: rig.deform(x, curve.vertex_ids), repeats * 5)
    print(f"| {name} | {rig.n_vertices} | {rig.n_params} | {full * 1e3:.2f} ms ({1 / full:,.0f}/s) | "
          f"{len(curve.vertex_ids)} | {subset * 1e6:.0f} us |")


SOLVERS = {
    "irls (default)": dict(),
    "irls tol 1e-8": dict(tol=1e-8),
    "simplex tol 0.05 (paper)": dict(solver="simplex"),
    "simplex converged": dict(solver="simplex", tol=1e-10, max_evaluations=40000),
}


def solve_rows(name, rig, camera, curve, cases, solvers, repeats=5):
    """Median time, energy, pixel error per solver; returns per-solver arrays.

    A target's time is the median of ``repeats`` runs for the fast solvers
    (one run of the simplex takes long enough to be its own average).
    """
    results = {}
    for label, kwargs in solvers.items():
        times, energies, errors = [], [], []
        for _x_true, target in cases:
            runs = [pose(rig, camera, curve, target, **kwargs) for _ in range(repeats if "irls" in label else 1)]
            result = runs[0]
            times.append(float(np.median([run.time for run in runs])))
            energies.append(result.energy)
            found = project_anchors(rig, camera, curve, result.x)
            errors.append(np.linalg.norm(found - target, axis=1).mean())
        results[label] = (np.array(times), np.array(energies), np.array(errors))
        print(f"| {name} | {label} | {np.median(times) * 1e3:.1f} ms | {np.median(energies):.4f} | "
              f"{np.median(errors):.3f} px | {np.max(errors):.3f} px |")
    return results


def ratios(name, results):
    """Speed-up of the default IRLS, and how often each IRLS setting ends no higher than the simplex.

    "No higher" allows the issue's 1 % and nothing more, also at exact fits
    (where the converged simplex reaches 1e-11 world units).
    """
    fast_t = results["irls (default)"][0]
    line = f"| {name} |"
    for label in ("simplex tol 0.05 (paper)", "simplex converged"):
        if label not in results:
            line += " - | - | - |"
            continue
        slow_t, slow_e, _ = results[label]
        shares = [np.mean(results[irls][1] <= slow_e * 1.01) for irls in ("irls (default)", "irls tol 1e-8")]
        line += f" {np.median(slow_t) / np.median(fast_t):,.0f}x | {shares[0]:.0%} | {shares[1]:.0%} |"
    print(line)


def prior_cost(cases, count, repeats=7):
    """The default pose (the artist prior) against ``prior=None`` on known poses, warm kernels, side by side.

    Each target is posed both ways in turn, ``repeats`` times; a target's time is the median of its runs.
    Each target has its own PoseCache, as the posing tool has one per stroke.
    """
    print("\n### The artist prior's cost: default against prior=None, same targets, interleaved\n")
    print("| rig | default median | prior=None median | ratio of medians | median of per-target ratios |")
    print("|---|---|---|---|---|")
    for name, rig, camera, curve in cases:
        default, plain = [], []
        for _x_true, target in targets_for(rig, camera, curve, count, 11):
            cache = PoseCache()
            runs = [(pose(rig, camera, curve, target, cache=cache).time,
                     pose(rig, camera, curve, target, prior=None, cache=cache).time) for _ in range(repeats)]
            default.append(np.median([a for a, _ in runs]))
            plain.append(np.median([b for _, b in runs]))
        default, plain = np.array(default), np.array(plain)
        print(f"| {name} | {np.median(default) * 1e3:.2f} ms | {np.median(plain) * 1e3:.2f} ms | "
              f"{np.median(default) / np.median(plain):.2f}x | {np.median(default / plain):.2f}x |", flush=True)


def dense_deltas(base_rig, size, rng):
    """(size, V, 3) random sparse mixtures of the real shapes: every shape moves much of the face."""
    mix = rng.uniform(0, 1, (size, base_rig.n_params)) * (rng.uniform(size=(size, base_rig.n_params)) < 0.1)
    mix /= np.maximum(mix.sum(axis=1, keepdims=True), 1e-9)
    return np.einsum("sk,kvc->svc", mix, base_rig.deltas)


def local_deltas(base_rig, size, rng, radius=0.12):
    """(size, V, 3) local shapes, as production rigs have: one real shape's motion within a ball.

    Each shape takes a random real shape's deltas under a smooth falloff
    (1 - (r / R)^2)^2 around a random moving vertex, R = ``radius`` x the
    face's height; so most shapes leave a given curve alone.
    """
    vertices = base_rig.rest_vertices
    moving = np.flatnonzero(np.abs(base_rig.deltas).max(axis=(0, 2)) > 0)
    scale = radius * np.ptp(vertices[:, 1])
    deltas = np.empty((size, len(vertices), 3))
    for s in range(size):
        centre = vertices[rng.choice(moving)]
        falloff = np.clip(1 - np.sum((vertices - centre) ** 2, axis=1) / scale ** 2, 0, None) ** 2
        deltas[s] = base_rig.deltas[rng.integers(base_rig.n_params)] * falloff[:, None]
    return deltas


def scaling(base_rig, camera, curve, sizes, seed=3, count=5, kind="dense"):
    """Synthetic linear rigs of many parameters over the same mesh: dense or local shapes.

    Dense: random sparse mixtures of the real shapes (each moves much of
    the face, so every parameter reaches the curve). Local: each shape is
    one real shape's motion within a ball (:func:`local_deltas`), as in
    production rigs. "Error" is against the known pose's anchors; with
    many shapes a sketch under-determines the pose and points may slide
    along the drawn curve, so the mean distance of the posed points from
    the drawn curve (the pose's ``pixel_error``) is shown too. Each size is
    posed with the default (the artist prior) and with ``prior=None``
    (eq. 2 alone), side by side.
    """
    rng = np.random.default_rng(seed)
    print(f"\n### Scaling: synthetic linear rigs over the same mesh, {kind} shapes\n")
    print("| parameters | prior | searched (auto) | median pose (CPU) | median error | max error "
          "| max off the drawn curve |")
    print("|---|---|---|---|---|---|---|")
    for size in sizes:
        deltas = (dense_deltas if kind == "dense" else local_deltas)(base_rig, size, rng)
        rig = BlendShapeRig(base_rig.rest_vertices, deltas, base_rig.faces, [f"p{i}" for i in range(size)])
        cases = targets_for(rig, camera, curve, count, seed + size)
        for label, options in (("artist (default)", {}), ("None", {"prior": None})):
            times, cpu, errors, off_curve, searched = [], [], [], [], 0
            for _x_true, target in cases:
                # The thread's CPU time beside the wall time: on a shared 2-core machine the
                # wall time also counts the turns other processes took on the core.
                start = time.thread_time()
                result = pose(rig, camera, curve, target, **options)
                cpu.append(time.thread_time() - start)
                times.append(result.time)
                searched = len(result.active)
                errors.append(np.linalg.norm(project_anchors(rig, camera, curve, result.x) - target, axis=1).mean())
                off_curve.append(result.pixel_error)
            wall, own = np.median(times) * 1e3, np.median(cpu) * 1e3
            print(f"| {size} | {label} | {searched} | {wall:.1f} ms ({own:.1f} ms) | {np.median(errors):.3f} px | "
                  f"{np.max(errors):.3f} px | {np.max(off_curve):.3f} px |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer targets; skip the slowest simplex runs")
    parser.add_argument("--targets", type=int, default=None, help="targets per rig (default 10, quick 4)")
    parser.add_argument("--scaling-only", action="store_true", help="only the scaling section")
    parser.add_argument("--prior-cost-only", action="store_true",
                        help="only the artist prior's cost against prior=None")
    args = parser.parse_args(argv)
    backend.use("compiled")          # compile or load now: no pose here runs the numpy stand-ins
    count = args.targets or (4 if args.quick else 10)

    if args.scaling_only:
        name, base, camera, curve = (ict_cases() or [("demo face 15 shapes", *demo_case())])[-1]
        for kind in ("dense", "local"):
            scaling(base, camera, curve, (15, 50, 100, 200, 500), kind=kind)
        return
    cases = [("demo face 15 shapes", *demo_case()), ("SketchRig 15 deformers", *sketch_case())] + ict_cases()
    if args.prior_cost_only:
        return prior_cost(cases, count)
    if len(cases) == 2:
        print("(SKETCHRIG_DATA is not set: ICT-FaceKit rows skipped)")

    print("### Rig evaluation (paper: ~90 poses/s for blend shapes)\n")
    print("| rig | vertices | parameters | full mesh | curve vertices | subset |")
    print("|---|---|---|---|---|---|")
    for name, rig, _camera, curve in cases:
        evaluation_row(name, rig, curve)

    print(f"\n### pose(): {count} targets from known poses, lower-lip curve (paper: < 5 s a pose)\n")
    print("| rig | solver | median time | median energy | median error | max error |")
    print("|---|---|---|---|---|---|")
    all_results = {}
    for name, rig, camera, curve in cases:
        solvers = dict(SOLVERS)
        if args.quick and rig.n_params > 20:
            solvers.pop("simplex converged")
        all_results[name] = solve_rows(name, rig, camera, curve, targets_for(rig, camera, curve, count, 11),
                                       solvers)

    print("\n### Ratios (irls against the simplex, same targets)\n")
    print("| rig | speed-up vs paper's simplex | energy no higher (default / tol 1e-8) | | "
          "speed-up vs converged simplex | energy no higher (default / tol 1e-8) | |")
    print("|---|---|---|---|---|---|---|")
    for name, results in all_results.items():
        ratios(name, results)
    prior_cost(cases, count)

    name, base, camera, curve = cases[-1] if len(cases) > 2 else cases[0]
    sizes = (15, 50, 100) if args.quick else (15, 50, 100, 200, 500)
    for kind in ("dense", "local"):
        scaling(base, camera, curve, sizes, kind=kind)


if __name__ == "__main__":
    main()
