"""Video benchmark: curve tracking and per-frame animation, in frames per second.

Run from the repository root::

    python benchmarks/bench_video.py            # GRID clip + ICT face when SKETCHRIG_DATA is set
    python benchmarks/bench_video.py --repeats 1

Tracking: ten feature curves (brows, lids, outer and inner lips; 16 points
each) through GRID's id2_vcd_swwp2s.mpg (360x288, 75 frames), or through a
rendered video of the demo face when the data is absent. Animation: the
ICT-FaceKit face with 15 shapes (the paper's count), posed jointly on eight
retargeted curves per frame, or the demo face. The goal is real time, 25 fps,
for both. Figures are medians over repeats; the machine may be shared, so
each row also reports its slowest repeat.
"""
from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.camera import Camera
from sketchrig_nb.curves import stroke_along
from sketchrig_nb.surface import Surface, project_stroke
from sketchrig_nb.video import LANDMARK_LAYOUTS, animate, marked_colors, read_video, render_video, track_curves
from sketchrig_nb.video.retargeting import neutral_frame, reference_strokes, retarget

GRID_CURVES = datasets.GRID_FRAME0_CURVES
ICT_FIFTEEN = ("jawOpen", "mouthSmile_L", "mouthSmile_R", "mouthFunnel", "mouthPucker", "mouthStretch_L",
               "mouthStretch_R", "browInnerUp_L", "browInnerUp_R", "browDown_L", "browDown_R", "browOuterUp_L",
               "browOuterUp_R", "eyeBlink_L", "eyeBlink_R")
DEMO_CURVES = ("upper_lip", "lower_lip", "brow_L", "brow_R", "upper_lid_L", "lower_lid_L", "upper_lid_R",
               "lower_lid_R")


def timed(func, repeats):
    """(result of the last call, median seconds, slowest seconds)."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - start)
    return result, float(np.median(times)), float(np.max(times))


def grid_video():
    folder = datasets.grid_path()
    if folder is None or not (folder / "id2_vcd_swwp2s.mpg").exists():
        return None
    return read_video(folder / "id2_vcd_swwp2s.mpg")


def demo_video(frames=48):
    """The demo face rendered at 360x288 with marked features, jaw/smile/brow/blink animated."""
    rig = datasets.demo_face()
    camera = datasets.demo_camera(360, 288).dolly(0.8)
    features = datasets.demo_face_features()
    t = np.arange(frames) / frames
    x = np.zeros((frames, rig.n_params))
    for name, values in {"jawOpen": 0.45 * np.sin(np.pi * t) ** 2, "browInnerUp": 0.8 * np.sin(1.5 * np.pi * t) ** 2,
                         "mouthSmile_L": 0.7 * np.sin(2 * np.pi * t).clip(0)}.items():
        x[:, rig.names.index(name)] = values
    marks = np.concatenate([features[n] for n in (*DEMO_CURVES, "mouth_upper", "mouth_lower")])
    front = rig.faces[rig.rest_vertices[rig.faces].mean(axis=1)[:, 2] > -1.0]
    video = render_video(rig, camera, x, marked_colors(rig.rest_vertices, marks, radius=0.2), faces=front)
    strokes = {n: stroke_along(camera, rig.rest_vertices[features[n]], 24, 3) for n in DEMO_CURVES}
    return video, strokes


def ict_setup(tracks):
    """ICT face with 15 shapes, a front camera, reference curves from its 68 landmarks, retargeted targets."""
    path = datasets.ict_facekit_path()
    rig = datasets.load_ict_facekit(path, ICT_FIFTEEN)
    centre = rig.rest_vertices[rig.landmarks].mean(axis=0)
    camera = Camera.look_at(centre + [0, 0, 60.0], centre, fov=20, width=640, height=480)
    surface = Surface(rig.rest_vertices, rig.faces)
    names = [n for n in tracks.names if not n.startswith("inner")]
    references = {n: project_stroke(surface, camera, camera.project(
        rig.rest_vertices[rig.landmarks[LANDMARK_LAYOUTS["68"]["curves"][n]]])[0]) for n in names}
    targets = retarget(tracks, reference_strokes(rig, camera, references), reference_frame=neutral_frame(tracks))
    return "ICT-FaceKit, 15 shapes", rig, camera, references, targets


def demo_setup(tracks, strokes):
    rig = datasets.demo_face().subset(datasets.DEMO_FIFTEEN)
    camera = datasets.demo_camera(360, 288).dolly(0.8)
    surface = Surface(rig.rest_vertices, rig.faces)
    references = {n: project_stroke(surface, camera, strokes[n]) for n in DEMO_CURVES}
    targets = retarget(tracks, reference_strokes(rig, camera, references))
    return "demo face, 15 shapes", rig, camera, references, targets


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    args = parser.parse_args(argv)
    rows = []

    video = grid_video()
    if video is not None:
        source, curves = "GRID id2_vcd_swwp2s (360x288)", {n: np.array(c) for n, c in GRID_CURVES.items()}
    else:
        video, curves = demo_video()
        source = "demo face render (360x288)"
    tracks, median, slowest = timed(lambda: track_curves(video, curves), args.repeats)
    rows.append((f"tracking, {len(curves)} curves x 16 points", source, video.count, median, slowest))

    if datasets.ict_facekit_path() is not None and video is not None and "GRID" in source:
        label, rig, camera, references, targets = ict_setup(tracks)
    else:
        label, rig, camera, references, targets = demo_setup(tracks, curves)
    frames = targets.n_frames
    result, median, slowest = timed(lambda: animate(rig, camera, references, targets, progress=False), args.repeats)
    rows.append((f"animation, {len(references)} curves, serial", label, frames, median, slowest))
    if args.workers > 1:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            animate(rig, camera, references, targets, executor=pool, progress=False)        # warm the workers
            _, median, slowest = timed(lambda: animate(rig, camera, references, targets, executor=pool,
                                                       progress=False), args.repeats)
        rows.append((f"animation, {args.workers} processes", label, frames, median, slowest))

    print(f"\n{'stage':<40} {'input':<32} {'frames':>6} {'fps':>8} {'fps (slowest)':>14}")
    for stage, data, count, median, slowest in rows:
        print(f"{stage:<40} {data:<32} {count:>6d} {count / median:>8.1f} {count / slowest:>14.1f}")
    print(f"\nanimation: {result}; mean pixel error {np.nanmean(result.pixel_error):.2f} px; "
          f"goal 25 fps (real time)")


if __name__ == "__main__":
    main()
