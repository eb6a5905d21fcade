"""GRID benchmark: ICT-FaceKit (15 shapes) animated from every GRID clip with the defaults, no coordinates given.

Run from the repository root (needs SKETCHRIG_DATA and the ``video`` extra)::

    python benchmarks/bench_grid.py                      # all clips, both curve sets
    python benchmarks/bench_grid.py --clips bbaf2n --head-motion none

Per clip and curve set ("lips": outer lips; "face": brows, lids, outer lips),
through :func:`sketchrig_nb.video.animate_video`:

- ``corr``: correlation over frames of the posed face's inner-lip gap (mean
  distance between ICT's inner-lip landmark vertices 61-63 and 67-65,
  whatever shapes open the mouth) with the speaker's inner-lip gap measured
  from the detector's own landmarks on every frame (independent of the
  optical-flow tracks, which follow the outer lips only);
- ``untracked``: the largest value any shape of an untracked feature reaches
  (brows and blinks with "lips"; none with "face");
- ``px``: mean pixel error of the poses (eq. 2 residual);
- fps of detection (every frame), tracking and animating.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.video import animate_video, detect_landmarks, read_video
from sketchrig_nb.video.auto import ICT_VIDEO_FIFTEEN as ICT_FIFTEEN

UNTRACKED = {"lips": ("brow", "eye"), "face": ()}
INNER_UP, INNER_DOWN = [61, 62, 63], [67, 66, 65]


def lip_gap(points):
    """(F,) mean inner-lip gap of (F, 68, 2 or 3) landmarks."""
    return np.linalg.norm(points[:, INNER_UP] - points[:, INNER_DOWN], axis=-1).mean(axis=1)


def run_clip(path, rig, curve_set, head_motion, landmarks):
    video = read_video(path)
    started = time.perf_counter()
    result = animate_video(video, rig, curves=curve_set, head_motion=head_motion)
    total = time.perf_counter() - started
    x = result.animation.x
    posed = np.stack([rig.deform(p)[rig.landmarks] for p in x])
    corr = float(np.corrcoef(lip_gap(posed), lip_gap(landmarks))[0, 1])
    untracked = [i for i, n in enumerate(rig.names) if n.startswith(UNTRACKED[curve_set])]
    peak = float(x[:, untracked].max()) if untracked else float("nan")
    animate_seconds = float(result.animation.time.sum())
    return {"corr": corr, "untracked": peak, "px": float(np.nanmean(result.animation.pixel_error)),
            "frames": video.count, "total": total, "animate": animate_seconds,
            "reference": result.reference_frame}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="*", default=None, help="clip names without .mpg; all by default")
    parser.add_argument("--sets", nargs="*", default=["lips", "face"], choices=["lips", "face"])
    parser.add_argument("--head-motion", default="auto", help="auto, similarity, affine, homography or none")
    args = parser.parse_args(argv)
    folder = datasets.grid_path()
    if folder is None or datasets.ict_facekit_path() is None:
        raise SystemExit("needs SKETCHRIG_DATA with grid/ and the ICT-FaceKit (see /work/shared/data/README)")
    head = None if args.head_motion == "none" else args.head_motion
    clips = sorted(p.stem for p in folder.glob("*.mpg")) if args.clips is None else args.clips
    rig = datasets.load_ict_facekit(datasets.ict_facekit_path(), ICT_FIFTEEN)
    print(f"head_motion={args.head_motion}")
    print(f"{'clip':<16} {'set':<5} {'corr':>6} {'untracked':>9} {'px':>5} {'ref':>4} {'det fps':>8} "
          f"{'track+anim fps':>14} {'anim fps':>8}")
    for clip in clips:
        video = read_video(folder / f"{clip}.mpg")
        started = time.perf_counter()
        landmarks = detect_landmarks(video)
        detect_fps = video.count / (time.perf_counter() - started)
        for curve_set in args.sets:
            r = run_clip(folder / f"{clip}.mpg", rig, curve_set, head, landmarks)
            print(f"{clip:<16} {curve_set:<5} {r['corr']:>6.3f} {r['untracked']:>9.2f} {r['px']:>5.2f} "
                  f"{r['reference']:>4d} {detect_fps:>8.1f} {r['frames'] / r['total']:>14.1f} "
                  f"{r['frames'] / r['animate']:>8.1f}", flush=True)


if __name__ == "__main__":
    main()
