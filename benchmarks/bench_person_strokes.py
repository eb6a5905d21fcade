"""Posing benchmark on strokes like a person's: is the pose one an artist would set?

Run from the repository root::

    python benchmarks/bench_person_strokes.py            # demo face, plus ICT-15 and ICT-53 when SKETCHRIG_DATA is set
    python benchmarks/bench_person_strokes.py --quick    # fewer strokes per curve

Strokes come from :func:`sketchrig_nb.strokes.person_stroke`: a curve's
image at a pose a person might mean (:func:`sketchrig_nb.strokes.intended_pose`,
one to three shapes), redrawn with an offset of up to 2 px, 0.5 px tremor,
a bump of up to 1.5 px, ends up to 8 % long or short, slow (2 px) or fast
(12 px) point spacing, and for one stroke in three an intent exaggerated
1.5 x beyond what the rig can reach. Curves: upper and lower lip, brow,
upper lid alone, and lips, brows and upper lids two at once.

Three methods side by side: ``eq. 2 alone`` (IRLS, ``prior=None``),
``artist (default)`` (one convex problem,
``prior="artist"``, see :mod:`sketchrig_nb.posing.prior`) and ``simplex``
(the paper's downhill simplex, ``solver="simplex"``). Per method:

fit
    mean distance (px) of the posed curve's points from the drawn stroke
    (nearest point of the stroke polyline), median and 90th percentile.
shapes
    parameters with |x| > 0.05, median and max.
opposing
    poses with a pair named as opposites (Left/Right, Smile/Frown on one
    side, brow Down/Up, eyeWide/eyeBlink, eyeLook In/Out and Up/Down) both
    above 0.3: names are an independent check, the method finds pairs from
    the rig.
far
    largest image motion (px) of the features far from the strokes (brows
    and lids for mouth strokes, lips for brow and lid strokes), median and max.
jitter
    largest parameter change when the stroke moves by 0.5 px (random
    direction), median and max.
time
    median of ``pose`` (ms).
"""
from __future__ import annotations

import argparse
import re
import time

import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.camera import Camera
from sketchrig_nb.datasets.demo_rig import FaceFeatures
from sketchrig_nb.posing import pose
from sketchrig_nb.strokes import distance_to_polyline, intended_pose, person_stroke, resample_polyline
from sketchrig_nb.surface import Surface, project_stroke

#: Frames ICT-FaceKit like demo_camera frames the demo face (brow to chin over ~60 % of the height).
ICT_CAMERA = Camera.look_at([0, -1, 51], [0, -1, 10], fov=30, width=640, height=480)
MOUTH = ("upper_lip", "lower_lip")
EYES = ("brow_L", "brow_R", "upper_lid_L", "upper_lid_R", "lower_lid_L", "lower_lid_R")
#: (curves drawn, features measured as far from them)
CURVE_SETS = (
    (("upper_lip",), EYES), (("lower_lip",), EYES), (("brow_L",), MOUTH), (("upper_lid_L",), MOUTH),
    (("upper_lip", "lower_lip"), EYES), (("brow_L", "brow_R"), MOUTH), (("upper_lid_L", "upper_lid_R"), MOUTH),
)
METHODS = {
    "eq. 2 alone": {"prior": None},
    "artist (default)": {},
    "simplex": {"solver": "simplex"},
}
_OPPOSITE_NAMES = (("Left", "Right"), ("Smile", "Frown"), ("Down", "InnerUp"), ("Down", "OuterUp"),
                   ("Wide", "Blink"), ("LookIn", "LookOut"), ("LookUp", "LookDown"))


def named_opposites(names):
    """Index pairs named as opposites, an independent check of the pairs the method finds from the rig.

    ``a`` and ``b`` are opposites when swapping one word of a pair in
    ``_OPPOSITE_NAMES`` turns one into the other (``mouthSmile_L`` and
    ``mouthFrown_L``), a side suffix of only one of them ignored
    (``browDown_L`` and the demo face's ``browInnerUp``).
    """
    def unsided(name):
        return re.sub(r"_[LR]$", "", name)

    pairs = []
    for i, a in enumerate(names):
        for j in range(i + 1, len(names)):
            b = names[j]
            for left, right in _OPPOSITE_NAMES:
                for p, q in ((a, b), (b, a)):
                    swapped = p.replace(left, right)
                    if left in p and (swapped == q or (unsided(swapped) == q) or (swapped == unsided(q))):
                        pairs.append((i, j))
    return sorted(set(pairs))


def reference_curve(rig, camera, vertex_ids):
    """A reference curve along a feature: its rest image, resampled to 24 points, projected onto the mesh."""
    pixels = camera.project(rig.rest_vertices[vertex_ids])[0]
    stroke = resample_polyline(pixels, 24)
    return project_stroke(Surface(rig.rest_vertices, rig.faces), camera, stroke)


def make_cases(rig, camera, lines, count, seed):
    """(curve names, far names, references, strokes, intended x) for every curve set, ``count`` each."""
    rng = np.random.default_rng(seed)
    opposing = named_opposites(rig.names)
    cases = []
    for drawn, far in CURVE_SETS:
        references = [reference_curve(rig, camera, lines[name]) for name in drawn]
        ids = np.concatenate([lines[name] for name in drawn])
        far_ids = np.concatenate([lines[name] for name in far])
        for trial in range(count):
            x = intended_pose(rig, ids, rng, far_ids, opposing=opposing)
            overshoot = 1.5 if trial % 3 == 2 else 1.0
            spacing = "fast" if trial % 2 else "slow"
            strokes = []
            for curve in references:
                rest_px = camera.project(curve.points(rig.rest_vertices))[0]
                posed_px = camera.project(curve.points_from_subset(rig.deform(x, curve.vertex_ids)))[0]
                strokes.append(person_stroke(rest_px + overshoot * (posed_px - rest_px), rng, spacing=spacing))
            cases.append((drawn, far, references, strokes, x))
    return cases


def _pose(rig, camera, references, strokes, options):
    if len(references) == 1:
        return pose(rig, camera, references[0], strokes[0], **options)
    return pose(rig, camera, list(references), list(strokes), **options)


def measure(rig, camera, lines, cases, options, jitter_seed=1):
    rng = np.random.default_rng(jitter_seed)
    rows = {"fit": [], "shapes": [], "opposing": [], "far": [], "jitter": [], "time": []}
    opposing = named_opposites(rig.names)
    for _, far, references, strokes, _ in cases:
        started = time.perf_counter()
        result = _pose(rig, camera, references, strokes, options)
        rows["time"].append(time.perf_counter() - started)
        x = result.x
        fit = [distance_to_polyline(camera.project(c.points_from_subset(rig.deform(x, c.vertex_ids)))[0], s).mean()
               for c, s in zip(references, strokes)]
        rows["fit"].append(float(np.mean(fit)))
        rows["shapes"].append(int((np.abs(x - rig.rest) > 0.05).sum()))
        rows["opposing"].append(int(any(x[i] > 0.3 and x[j] > 0.3 for i, j in opposing)))
        far_ids = np.concatenate([lines[name] for name in far])
        moved = camera.project(rig.deform(x, far_ids))[0] - camera.project(rig.rest_vertices[far_ids])[0]
        rows["far"].append(float(np.linalg.norm(moved, axis=1).max()))
        angle = rng.uniform(0, 2 * np.pi)
        shift = 0.5 * np.array([np.cos(angle), np.sin(angle)])
        moved_result = _pose(rig, camera, references, [s + shift for s in strokes], options)
        rows["jitter"].append(float(np.abs(moved_result.x - x).max()))
    return {k: np.array(v) for k, v in rows.items()}


def report(name, rig, camera, lines, cases):
    print(f"\n### {name}: {rig.n_params} shapes, {len(cases)} poses\n")
    print("| method | fit px median / p90 | shapes median / max | opposing both > 0.3 | "
          "far px median / max | jitter 0.5 px median / max | time ms median |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    results = {}
    for method, options in METHODS.items():
        if method == "simplex" and rig.n_params > 30 and QUICK:
            continue
        r = measure(rig, camera, lines, cases, options)
        results[method] = r
        print(f"| {method} | {np.median(r['fit']):.2f} / {np.percentile(r['fit'], 90):.2f} | "
              f"{np.median(r['shapes']):.0f} / {r['shapes'].max()} | {r['opposing'].sum()} of {len(cases)} | "
              f"{np.median(r['far']):.2f} / {r['far'].max():.2f} | {np.median(r['jitter']):.3f} / "
              f"{r['jitter'].max():.3f} | {np.median(r['time']) * 1e3:.1f} |", flush=True)
    return results


def demo_setup():
    features = FaceFeatures.demo()
    return datasets.demo_face(), datasets.demo_camera(640, 480), features.lines


def ict_setup():
    path = datasets.ict_facekit_path()
    if path is None:
        return None
    rig = datasets.load_ict_facekit(path, skin_only=True, workers=2)
    return rig, ICT_CAMERA, FaceFeatures.ict(path).lines


def selected_rigs(only):
    """(title, rig, camera, feature lines) of the demo face, ICT-15 and ICT-53, those named in ``only``.

    ICT's are skipped with a line saying so when SKETCHRIG_DATA does not hold it.
    """
    if "demo" in only:
        yield ("Demo face", *demo_setup())
    if not only & {"ict15", "ict53"}:
        return
    setup = ict_setup()
    if setup is None:
        print("\nICT-FaceKit: set SKETCHRIG_DATA to run it")
        return
    rig53, camera, lines = setup
    if "ict15" in only:
        yield "ICT-15", rig53.subset(datasets.ICT_MOUTH_FIFTEEN), camera, lines
    if "ict53" in only:
        yield "ICT-53", rig53, camera, lines


QUICK = False


def main():
    global QUICK
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="2 strokes per curve set instead of 5")
    parser.add_argument("--only", choices=("demo", "ict15", "ict53"), action="append")
    args = parser.parse_args()
    QUICK = args.quick
    count = 2 if args.quick else 5
    for title, rig, camera, lines in selected_rigs(set(args.only or ("demo", "ict15", "ict53"))):
        report(title, rig, camera, lines, make_cases(rig, camera, lines, count, 0))


if __name__ == "__main__":
    main()
