"""The live pipeline on GRID clips fed as a 320 x 240 camera at 25 fps, in the kernel (issue: live puppeteering).

For each clip and rig, the frames (centre-cropped to 4:3 and scaled to
320 x 240, as a webcam sends them) are pushed one by one into
:class:`~sketchrig_nb.video.live.LivePipeline` the way the Puppet tool does,
and separately through the offline :func:`~sketchrig_nb.video.animate_video`
on the same frames. Printed per clip:

- ``posed/s``: frames the kernel poses a second (1 / mean seconds a push);
- ``p50`` / ``p95``: milliseconds a push takes (the kernel's share of the latency);
- ``dropped``: frames a real-time 25 fps camera would have sent while the
  kernel was busy (dropped, never queued: the page keeps one frame in flight);
- ``r offline``: correlation of the face's inner-lip gap, live against offline,
  over the frames the live pipeline posed (after its neutral second);
- ``r speaker``: the live face's lip gap against the speaker's (dlib's landmarks).

Run: ``python benchmarks/bench_puppet.py [--clips bbaf2n lwbsza] [--rigs ict15 ict53] [--quick]``.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.video import animate_video, detect_landmarks, read_video
from sketchrig_nb.video.auto import ICT_VIDEO_FIFTEEN
from sketchrig_nb.video.landmarks import inner_lip_gap
from sketchrig_nb.video.live import LivePipeline

SIZE = (320, 240)


def camera_frames(path, max_frames=None) -> np.ndarray:
    """(F, 240, 320, 3) uint8 BGR: the clip centre-cropped to 4:3 and scaled, as a webcam would send it."""
    video = read_video(path, max_frames=max_frames)
    height, width = video.frames.shape[1:3]
    crop = min(width, height * 4 // 3), min(height, width * 3 // 4)
    left, top = (width - crop[0]) // 2, (height - crop[1]) // 2
    return np.stack([cv2.resize(f[top:top + crop[1], left:left + crop[0]], SIZE, interpolation=cv2.INTER_AREA)
                     for f in video.frames])


def live_run(frames, rig, fps=25.0):
    """(steps, seconds a push, frames a real-time camera drops) for frames pushed one by one."""
    pipeline = LivePipeline(rig, fps=fps)
    steps, seconds = [], []
    for frame in frames:
        started = time.perf_counter()
        steps.append(pipeline.push(frame))
        seconds.append(time.perf_counter() - started)
    return steps, np.array(seconds), _dropped(np.array(seconds), fps)


def _dropped(seconds, fps) -> int:
    """Frames a camera at ``fps`` sends while the kernel is busy: the page sends the newest when it is free."""
    clock, dropped, period = 0.0, 0, 1.0 / fps
    for f, spent in enumerate(seconds):
        arrival = f * period
        if clock > arrival + period:              # a later frame had already arrived: this one was dropped
            dropped += 1
            continue
        clock = max(clock, arrival) + spent
    return dropped


def gap(rig, x):
    return inner_lip_gap(np.stack([rig.deform(p)[rig.landmarks] for p in x]))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", nargs="*", default=None, help="GRID clip names (all by default)")
    parser.add_argument("--rigs", nargs="*", default=["ict15", "ict53"], choices=["ict15", "ict53"])
    parser.add_argument("--quick", action="store_true", help="two clips, 50 frames")
    args = parser.parse_args()
    grid = Path(datasets.data_path()) / "grid"
    names = args.clips or sorted(p.stem for p in grid.glob("*.mpg"))
    if args.quick:
        names = names[:2]
    rigs = {name: datasets.load_ict_facekit(datasets.ict_facekit_path(),
                                            ICT_VIDEO_FIFTEEN if name == "ict15" else None) for name in args.rigs}
    print(f"{'clip':14} {'rig':6} {'frames':>6} {'posed/s':>8} {'p50 ms':>7} {'p95 ms':>7} {'dropped':>8} "
          f"{'r offline':>9} {'r speaker':>9}")
    for clip in names:
        frames = camera_frames(grid / f"{clip}.mpg", 50 if args.quick else None)
        speaker = inner_lip_gap(detect_landmarks(read_video(frames)))
        for rig_name, rig in rigs.items():
            steps, seconds, dropped = live_run(frames, rig)
            posed = np.array([s.status == "posed" for s in steps])
            live_gap = gap(rig, np.stack([s.x for s in steps]))
            offline_gap = gap(rig, animate_video(read_video(frames), rig).animation.x)
            r_offline = np.corrcoef(live_gap[posed], offline_gap[posed])[0, 1]
            r_speaker = np.corrcoef(live_gap[posed], speaker[posed])[0, 1]
            print(f"{clip:14} {rig_name:6} {len(frames):6d} {1 / seconds.mean():8.1f} "
                  f"{1e3 * np.median(seconds):7.1f} {1e3 * np.percentile(seconds, 95):7.1f} {dropped:8d} "
                  f"{r_offline:9.3f} {r_speaker:9.3f}", flush=True)


if __name__ == "__main__":
    main()
