"""Which shapes video poses turn on when only the lips are tracked: nothing the lips cannot see.

Run from the repository root (needs SKETCHRIG_DATA and the ``video`` extra)::

    python benchmarks/bench_video_shapes.py                  # every GRID clip, ICT-15 and ICT-53
    python benchmarks/bench_video_shapes.py --clips bbaf2n --active measurable

Every clip is animated from the outer lips alone (``animate_video(curves="lips")``),
with the engine's own choice of searched shapes (``active="auto"``, the
default here) or animate_video's ``measurable`` default. Per clip and rig, over
every frame:

- ``brow/eye``: the largest value any brow or eye shape reaches (the lips
  cannot measure them);
- ``futile``: frames with a shape at 0.5 or more whose value moves the lip
  curves by less than 0.5 px (the most any reference point's image moves
  when that shape alone goes back to rest);
- ``corr``: the inner-lip-gap correlation with the speaker's, as in
  ``bench_grid.py``;
- ``anim fps``: animating alone, wall clock (the machine is shared: a hint).
"""
from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.posing.backend import warm_up
from sketchrig_nb.video import animate_video, detect_landmarks, read_video
from sketchrig_nb.video import inner_lip_gap as lip_gap
from sketchrig_nb.video.auto import ICT_VIDEO_FIFTEEN
from sketchrig_nb.video.sequence import VIDEO_PRIOR

UNMEASURED = ("brow", "eye")


def futile_frames(result, rig, on=0.5, pixels=0.5):
    """(count of frames, worst example): a shape at ``on`` or more that moves the reference curves < ``pixels``."""
    camera, references = result.camera, list(result.references.values())
    ids = np.unique(np.concatenate([c.vertex_ids for c in references]))
    count, worst = 0, None
    for f, x in enumerate(result.animation.x):
        pixels_at = _curve_pixels(rig, camera, references, ids, x)
        futile = False
        for k in np.flatnonzero(np.abs(x - rig.rest) >= on):
            back = x.copy()
            back[k] = rig.rest[k]
            motion = np.linalg.norm(pixels_at - _curve_pixels(rig, camera, references, ids, back), axis=1).max()
            if motion < pixels:
                futile = True
                worst = worst or (f, rig.names[k], float(x[k]), float(motion))
        count += futile
    return count, worst


def _curve_pixels(rig, camera, references, ids, x):
    vertices = np.zeros((rig.n_vertices, 3))
    vertices[ids] = rig.deform(x, ids)
    return np.vstack([camera.project(c.points(vertices))[0] for c in references])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="*", default=None, help="clip names without .mpg; all by default")
    parser.add_argument("--active", default="auto", choices=["auto", "measurable"],
                        help="the engine's rule (auto) or animate_video's measurable_shapes")
    parser.add_argument("--price", type=float, default=None,
                        help="the artist prior's price (animate's VIDEO_PRIOR when not given)")
    args = parser.parse_args(argv)
    warm_up()
    folder, ict = datasets.grid_path(), datasets.ict_facekit_path()
    if folder is None or ict is None:
        raise SystemExit("needs SKETCHRIG_DATA with grid/ and the ICT-FaceKit")
    full = datasets.load_ict_facekit(ict)
    rigs = {"ICT-15": datasets.load_ict_facekit(ict, ICT_VIDEO_FIFTEEN), "ICT-53": full}
    clips = sorted(p.stem for p in folder.glob("*.mpg")) if args.clips is None else args.clips
    options = {} if args.active == "measurable" else {"active": "auto"}
    if args.price is not None:
        options["prior"] = replace(VIDEO_PRIOR, price=args.price)
    print(f"active={args.active} price={args.price or VIDEO_PRIOR.price}")
    print(f"{'clip':<16} {'rig':<7} {'brow/eye':>8} {'futile':>6} {'corr':>6} {'anim fps':>8}  worst futile")
    for clip in clips:
        video = read_video(folder / f"{clip}.mpg")
        landmarks = detect_landmarks(video)
        for name, rig in rigs.items():
            result = animate_video(video, rig, curves="lips", landmarks=landmarks, **options)
            x = result.animation.x
            unmeasured = [i for i, n in enumerate(rig.names) if n.startswith(UNMEASURED)]
            peak = float(np.abs(x[:, unmeasured] - rig.rest[unmeasured]).max())
            futile, worst = futile_frames(result, rig)
            posed = np.stack([rig.deform(p)[rig.landmarks] for p in x])
            corr = float(np.corrcoef(lip_gap(posed), lip_gap(landmarks))[0, 1])
            fps = len(x) / result.seconds["animate"]
            print(f"{clip:<16} {name:<7} {peak:>8.2f} {futile:>6d} {corr:>6.3f} {fps:>8.0f}  {worst or ''}",
                  flush=True)


if __name__ == "__main__":
    main()
