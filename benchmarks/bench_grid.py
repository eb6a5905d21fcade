"""GRID benchmark: ICT-FaceKit (15 shapes) animated from every GRID clip with the defaults, no coordinates given.

Run from the repository root (needs SKETCHRIG_DATA and the ``video`` extra)::

    python benchmarks/bench_grid.py                      # all clips, both curve sets
    python benchmarks/bench_grid.py --clips bbaf2n --head-motion none
    python benchmarks/bench_grid.py --synthetic            # the round trip with known weights

Per clip and curve set ("lips": outer lips; "face": brows, lids, outer lips, chin),
through :func:`sketchrig_nb.video.animate_video`:

- ``corr``: correlation over frames of the posed face's inner-lip gap (mean
  distance between ICT's inner-lip landmark vertices 61-63 and 67-65,
  whatever shapes open the mouth) with the speaker's inner-lip gap measured
  from the detector's landmarks on every frame. What it compares: the
  pipeline tracks the *outer* lips (12 landmarks), by default the optical
  flow blended with the detector on every frame (``drift="blend"``); the
  measure reads the *inner* lips (8 other landmarks) from a separate run of
  the same detector. dlib is deterministic, so that run returns the same
  landmarks: the measure is independent of the flow, and of which landmarks
  are posed, but not of the detector's own errors, which both share
  (``--drift none`` gives the flow-only figures, independent of it);
- ``untracked``: the largest value any shape of an untracked feature reaches
  (brows and blinks with "lips"; none with "face");
- ``px``: mean pixel error of the poses (eq. 2 residual);
- fps of detection (dlib on every frame, for the measure above), tracking
  (optical flow, 10 curves x 16 points + 13 stable points, and the chin with "face"), head motion with
  eq. 8, animating, and the last three together, wall clock, then the last
  three in CPU time (``time.process_time``: OpenCV's flow runs on every core). The machine is shared:
  compare rows of one run, not runs; ``--repeat 3`` reports each stage's least time of three runs.

``--synthetic``: a round trip with known answers. ICT (15 shapes, then all 53)
is posed from known smooth weights while its head drifts 2 cm towards the
camera and across, nods +-5 deg, turns +-6 deg and rolls +-3 deg; the curves
and stable points are its 68 landmarks projected (perfect tracks). Recovered
weights against true ones: mean absolute error over every shape and frame, and
the correlation per animated shape, for each head-motion model (``--seed`` draws
other weights; 0 is the issue's figure).
"""
from __future__ import annotations

import argparse
import time

import _mediapipe_reference
import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.posing import backend
from sketchrig_nb.video import animate_video, detect_landmarks, read_video
from sketchrig_nb.video import inner_lip_gap as lip_gap
from sketchrig_nb.video.auto import ICT_VIDEO_FIFTEEN as ICT_FIFTEEN

UNTRACKED = {"lips": ("brow", "eye"), "face": ()}
INNER_UP, INNER_DOWN = [61, 62, 63], [67, 66, 65]


def run_clip(video, rig, curve_set, head_motion, measured, second_gap=None, repeat=1, measure_ids=None, **options):
    """One clip and curve set through animate_video, ``repeat`` times: the poses of the last run (every run
    poses the same), each stage's time the least of the runs (what the machine can do when nothing else runs)."""
    runs = []
    for _ in range(repeat):
        started = time.perf_counter()
        result = animate_video(video, rig, curves=curve_set, head_motion=head_motion, **options)
        runs.append((time.perf_counter() - started, dict(result.seconds), dict(getattr(result, "cpu_seconds", {}))))
    total = min(r[0] for r in runs)
    s = {k: min(r[1][k] for r in runs) for k in runs[0][1]}
    cpu = {k: min(r[2][k] for r in runs) for k in runs[0][2]}         # an older package has no cpu_seconds
    x = result.animation.x
    # The face's lip gap is read at the rig's own landmark vertices (ICT's ids), or at the ones found (the demo).
    ids = rig.landmarks if measure_ids is None else measure_ids
    posed = np.stack([rig.deform(p)[ids] for p in x])
    corr = float(np.corrcoef(lip_gap(posed), lip_gap(measured))[0, 1])
    corr_second = _correlation(lip_gap(posed), second_gap)
    untracked = [i for i, n in enumerate(rig.names) if n.startswith(UNTRACKED[curve_set])]
    peak = float(x[:, untracked].max()) if untracked else float("nan")
    return {"corr": corr, "corr_second": corr_second, "untracked": peak,
            "px": float(np.nanmean(result.animation.pixel_error)),
            "frames": video.count, "total": total, "track": s["track"], "animate": s["animate"],
            "head": s["head_motion"], "detect": s["detect"], "reference": result.reference_frame,
            "cpu": sum(cpu.get(k, np.nan) for k in ("track", "head_motion", "animate"))}


def _correlation(a, b):
    """Correlation of two (F,) series over the frames where both are known; NaN without b."""
    if b is None:
        return float("nan")
    known = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[known], b[known])[0, 1])


#: ``--rigs``: ICT's hand-picked 15 and all 53 shapes with its own landmark ids; "-found" with the ids
#: the detector finds on renders of the rest face (video.find_landmarks); the demo face has no ids of its own.
BENCH_RIGS = ("ict15", "ict53", "ict53-found", "demo-found")


def _bench_rig(name):
    """(name, rig, landmark ids or None for the rig's own) of a ``--rigs`` entry."""
    from sketchrig_nb.video import find_landmarks

    if name == "demo-found":
        rig = datasets.demo_face()
    else:
        rig = datasets.load_ict_facekit(datasets.ict_facekit_path(), ICT_FIFTEEN if name == "ict15" else None)
    found = find_landmarks(rig.rest_vertices, rig.faces).ids if name.endswith("-found") else None
    if found is not None and getattr(rig, "landmarks", None) is not None:
        error = np.linalg.norm(rig.rest_vertices[found] - rig.rest_vertices[rig.landmarks], axis=1)[17:] * 10
        print(f"{name}: found landmarks {np.median(error):.1f} mm median, {error.max():.1f} mm at most from "
              f"the rig's own on the 51 inner-face points")
    return name, rig, found


def _tracked_landmarks(detector, mesh, dlib_landmarks):
    """animate_video's ``landmarks=`` for ``--detector``: {} for its own (dlib), else MediaPipe's or the mean."""
    if detector == "dlib":
        return {}
    mapped = _mediapipe_reference.landmarks_68(mesh)
    return {"landmarks": mapped if detector == "mediapipe" else 0.5 * (mapped + dlib_landmarks)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rigs", nargs="*", default=["ict15", "ict53"], choices=BENCH_RIGS,
                        help="rigs to animate (ict53-found / demo-found: landmarks found on renders)")
    parser.add_argument("--clips", nargs="*", default=None, help="clip names without .mpg; all by default")
    parser.add_argument("--sets", nargs="*", default=["lips", "face"], choices=["lips", "face"])
    parser.add_argument("--head-motion", default="perspective",
                        help="perspective (animate_video's default), auto, similarity, affine, homography or none")
    parser.add_argument("--drift", default="blend", help="animate_video's drift: blend (default), landmarks, none")
    parser.add_argument("--detector-gain", type=float, default=None, help="animate_video's detector_gain")
    parser.add_argument("--no-offsets", action="store_true", help="animate_video(offsets=False)")
    parser.add_argument("--models", nargs="*", default=["none", "similarity", "affine", "perspective",
                                                        "perspective, guessed focal"],
                        help="head-motion models of the synthetic round trip")
    parser.add_argument("--shapes", nargs="*", type=int, default=[15, 53], help="rig sizes of the synthetic trip")
    parser.add_argument("--seed", type=int, default=0, help="the synthetic trip's random weights")
    parser.add_argument("--detector", default="dlib", choices=["dlib", "mediapipe", "mean"],
                        help="landmarks the pipeline tracks with: dlib (animate_video's own), MediaPipe's face "
                             "mesh read as the 68 points, or the mean of the two (MediaPipe must be importable)")
    parser.add_argument("--sheet", default=None, metavar="PNG",
                        help="with MediaPipe: write the frames where dlib and MediaPipe disagree most (first clip)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="run each clip and set this many times and report each stage's least time")
    parser.add_argument("--synthetic", action="store_true",
                        help="only the synthetic round trip (ICT from known weights, moving head), every head model")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    # Rates are of the compiled kernels: load them first, or the first clip runs partly on numpy's.
    backend.warm_up()
    if args.synthetic:
        return synthetic_main(args.models, not args.no_offsets, args.shapes, args.seed)
    folder = datasets.grid_path()
    if folder is None or datasets.ict_facekit_path() is None:
        raise SystemExit("needs SKETCHRIG_DATA with grid/ and the ICT-FaceKit (see /work/shared/data/README)")
    head = None if args.head_motion == "none" else args.head_motion
    clips = sorted(p.stem for p in folder.glob("*.mpg")) if args.clips is None else args.clips
    rigs = [_bench_rig(name) for name in args.rigs]
    options = {"drift": None if args.drift == "none" else args.drift, "offsets": not args.no_offsets}
    if args.detector_gain is not None:
        options["detector_gain"] = args.detector_gain
    print(f"head_motion={args.head_motion} {options}")
    second = _mediapipe_reference.available()
    if not second:
        print("MediaPipe not importable: no second-detector columns (see benchmarks/_mediapipe_reference.py)")
        if args.detector != "dlib":
            raise SystemExit(f"--detector {args.detector} needs MediaPipe")
    print(f"the pipeline tracks {args.detector}'s landmarks")
    print(f"{'clip':<16} {'rig':<10} {'set':<5} {'corr':>6} {'corr mp':>7} {'dlib~mp':>7} {'untracked':>9} {'px':>5} "
          f"{'ref':>4} {'det fps':>8} {'track fps':>9} "
          f"{'head+eq8 fps':>12} {'anim fps':>8} {'track+head+anim fps':>19} {'(cpu)':>6}")
    for clip in clips:
        video = read_video(folder / f"{clip}.mpg")
        started = time.perf_counter()
        landmarks = detect_landmarks(video)
        detect_fps = video.count / (time.perf_counter() - started)
        mesh = _mediapipe_reference.face_mesh(video) if second else None      # one pass serves all three uses
        second_gap = None if mesh is None else _mediapipe_reference.inner_lip_gap(mesh)
        agreement = _correlation(lip_gap(landmarks), second_gap)
        if second and args.sheet and clip == clips[0]:
            dlib_lips = np.stack([landmarks[:, INNER_UP], landmarks[:, INNER_DOWN]], axis=1)
            _mediapipe_reference.disagreement_sheet(video, dlib_lips, _mediapipe_reference.inner_lips(mesh),
                                                    args.sheet)
        tracked = _tracked_landmarks(args.detector, mesh, landmarks)
        for (rig_name, rig, ids), curve_set in ((r, c) for r in rigs for c in args.sets):
            r = run_clip(video, rig, curve_set, head, landmarks, second_gap, args.repeat, measure_ids=ids,
                         landmark_vertices=ids, **options, **tracked)
            together = r["track"] + r["head"] + r["animate"]
            print(f"{clip:<16} {rig_name:<10} {curve_set:<5} {r['corr']:>6.3f} {r['corr_second']:>7.3f} "
                  f"{agreement:>7.3f} "
                  f"{r['untracked']:>9.2f} {r['px']:>5.2f} "
                  f"{r['reference']:>4d} {detect_fps:>8.1f} {r['frames'] / r['track']:>9.1f} "
                  f"{r['frames'] / r['head']:>12.1f} {r['frames'] / r['animate']:>8.1f} "
                  f"{r['frames'] / together:>19.1f} {r['frames'] / r['cpu']:>6.1f}", flush=True)


# ------------------------------------------------------------------ synthetic round trip with head motion
def _rotation(yaw, pitch, roll):
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return rz @ rx @ ry


def synthetic_weights(names, frames, rng):
    """(F, d) smooth weights in [0, 0.8]: each of the 15 video shapes pulses on and off; others stay 0.

    Every shape is at rest on frame 0 (each pulse train starts after a
    delay of up to half a period): frame 0 is eq. 8's reference frame, the
    one the mesh at rest matches, as a video's neutral frame does.
    """
    t = np.arange(frames) / 25.0
    x = np.zeros((frames, len(names)))
    for name in ICT_FIFTEEN:
        k = names.index(name)
        phase, rate = rng.uniform(0, 2 * np.pi), rng.uniform(0.4, 1.2)
        x[:, k] = rng.uniform(0.3, 0.8) * np.clip(np.sin(2 * np.pi * rate * t - phase / 2), 0, None) ** 2
    return x


def synthetic_round_trip(n_shapes, head_models, frames=75, seed=0, still=False, offsets=True):
    """ICT posed from known weights with a drifting, nodding, turning head; curves and stable points from its
    68 projected landmarks (perfect tracks); recovered by retarget + animate. Returns rows per head model."""
    from sketchrig_nb.video import animate, curves_from_landmarks, front_camera, landmark_references
    from sketchrig_nb.video.auto import CURVE_SETS, measurable_shapes
    from sketchrig_nb.video.offsets import animate_with_offsets
    from sketchrig_nb.video.retargeting import reference_strokes, retarget
    rng = np.random.default_rng(seed)
    path = datasets.ict_facekit_path()
    rig = datasets.load_ict_facekit(path, ICT_FIFTEEN) if n_shapes == 15 else datasets.load_ict_facekit(path)
    camera = front_camera(rig, rig.landmarks)
    truth = synthetic_weights(list(rig.names), frames, rng)
    centre = rig.rest_vertices[rig.landmarks].mean(axis=0) - [0, 0, 8.0]      # turn about a point inside the head
    t = np.arange(frames) / 25.0
    angles = np.radians(np.c_[6 * np.sin(2 * np.pi * 0.3 * t), 5 * np.sin(2 * np.pi * 0.5 * t + 1),
                              3 * np.sin(2 * np.pi * 0.2 * t)])
    shift = np.c_[1.5 * np.sin(2 * np.pi * 0.25 * t), 1.0 * np.sin(2 * np.pi * 0.4 * t), 2.0 * t / t[-1]]
    if still:                                          # the baseline: what posing and eq. 8 lose without head motion
        angles, shift = 0 * angles, 0 * shift
    landmarks = np.empty((frames, 68, 2))
    for f in range(frames):
        moved = (rig.deform(truth[f])[rig.landmarks] - centre) @ _rotation(*angles[f]).T + centre + shift[f]
        landmarks[f] = camera.project(moved)[0]
    tracks = curves_from_landmarks(landmarks)
    tracks.image_size = (camera.width, camera.height)
    references = landmark_references(rig, camera, rig.landmarks, CURVE_SETS["face"])
    drawn = reference_strokes(rig, camera, references)
    active = measurable_shapes(rig, references.values())
    rows = []
    focal = (camera.height / 2) / np.tan(np.radians(camera.fov) / 2)
    for model in head_models:
        if model in ("perspective", "perspective, guessed focal"):
            from sketchrig_nb.video.head_motion import stabilise_perspective
            fixed = stabilise_perspective(tracks, rig.rest_vertices[rig.landmarks], 0,
                                          focal if model == "perspective" else None)
            targets = retarget(fixed, drawn)
        else:
            targets = retarget(tracks, drawn, head_motion=model)
        if offsets:
            x = animate_with_offsets(rig, camera, references, targets, active=active)[0].x
        else:
            x = animate(rig, camera, references, targets, progress=False, active=active).x
        animated = [k for k in range(rig.n_params) if np.ptp(truth[:, k]) > 0]
        corr = {rig.names[k]: float(np.corrcoef(x[:, k], truth[:, k])[0, 1]) if np.ptp(x[:, k]) > 0 else 0.0
                for k in animated}
        label = ("still head, " if still else "") + str(model) + ("" if offsets else ", no offsets")
        rows.append((n_shapes, label, float(np.abs(x - truth).mean()), corr))
    return rows


def synthetic_main(models, offsets=True, shapes=(15, 53), seed=0):
    print(f"{'shapes':>6} {'head':<34} {'MAE':>6} {'jawOpen r':>9}  correlation per animated shape")
    models = [None if m == "none" else m for m in models]
    runs = [(n, models, False) for n in shapes] + [(n, [None], True) for n in shapes]
    for n, chosen, still in runs:
        for count, model, mae, corr in synthetic_round_trip(n, chosen, seed=seed, still=still, offsets=offsets):
            print(f"{count:>6} {model:<34} {mae:>6.4f} {corr['jawOpen']:>9.3f}  "
                  + " ".join(f"{k}={v:.2f}" for k, v in corr.items()), flush=True)


if __name__ == "__main__":
    main()
