"""The live pipeline (video.live): one frame at a time, the offline pipeline's steps and answers."""
from __future__ import annotations

import numpy as np
import pytest

from sketchrig_nb import datasets
from sketchrig_nb._validation import InputError
from sketchrig_nb.camera import Camera
from sketchrig_nb.video import read_video, render_video
from sketchrig_nb.video.landmarks import inner_lip_gap


def needs_detector():
    from sketchrig_nb.video import detector_available
    if not detector_available():
        pytest.skip('the face-landmark detector is not installed (pip install -e ".[video]")')


@pytest.fixture(scope="module")
def demo_clip():
    """The demo face rendered opening and closing its jaw (320 x 240, 25 fps), with its poses."""
    needs_detector()
    from sketchrig_nb.video import marked_colors, rig_landmarks
    from sketchrig_nb.video.mesh_landmarks import LIGHT
    rig = datasets.demo_face()
    ids = rig_landmarks(rig)
    rest = rig.rest_vertices
    centre, extent = rest[ids].mean(axis=0), float(np.ptp(rest[ids], axis=0).max())
    camera = Camera.look_at(centre + [0.0, 0.0, 1.3 * extent / np.tan(np.radians(10))], centre, fov=20,
                            width=320, height=240)
    poses = np.tile(rig.rest, (36, 1))
    poses[:, rig.names.index("jawOpen")] = 0.5 * np.clip(np.sin(np.linspace(-1.5, 2 * np.pi, 36)), 0, None)
    colours = marked_colors(rest, radius=0.02 * extent)
    return rig, ids, poses, render_video(rig, camera, poses, colours, light=LIGHT)


def _gap(rig, ids, poses):
    return inner_lip_gap(np.stack([rig.deform(x)[ids] for x in poses]))


def test_the_demo_face_follows_a_rendered_face_opening_its_mouth(demo_clip):
    from sketchrig_nb.video import animate_video
    from sketchrig_nb.video.live import LivePipeline
    rig, ids, poses, video = demo_clip
    live = LivePipeline(rig, neutral_seconds=0.2)
    steps = [live.push(frame) for frame in video.frames]
    statuses = [s.status for s in steps]
    # 0.2 s is 5 frames: the fifth completes the neutral's window and is posed.
    assert statuses[:4] == ["neutral"] * 4 and set(statuses[4:]) == {"posed"}, statuses
    posed = np.array([s.status == "posed" for s in steps])
    gap = _gap(rig, ids, [s.x for s in steps])
    truth = _gap(rig, ids, poses)
    offline = _gap(rig, ids, animate_video(video, rig).animation.x)
    # dlib reads a rendered face less surely than a person. Offline, the most closed mouth of the clip
    # (frame 7, as the jaw starts to open) is the mouth's rest for every frame (0.94 against the truth);
    # live, frames 4-6 are posed from the neutral's before frame 7 takes over (0.78).
    assert np.corrcoef(gap[posed], truth[posed])[0, 1] >= 0.75
    assert np.corrcoef(gap[posed], offline[posed])[0, 1] >= 0.85
    # While the neutral is collected the face rests; the finder ran on frames 0, 5, 10, ...
    assert all(np.array_equal(s.x, rig.rest) for s in steps[:4])
    assert [s.index for s in steps if s.detected][:3] == [0, 5, 10]
    assert all(s.targets.shape[0] == len(live.names) for s in steps[4:])


def test_set_neutral_collects_again_and_reset_starts_afresh(demo_clip):
    from sketchrig_nb.video.live import LivePipeline
    rig, _, _, video = demo_clip
    live = LivePipeline(rig, neutral_seconds=0.12)                 # 3 frames at 25 fps
    statuses = [live.push(f).status for f in video.frames[:5]]
    assert statuses == ["neutral"] * 2 + ["posed"] * 3
    live.set_neutral()
    assert [live.push(f).status for f in video.frames[5:9]] == ["neutral"] * 2 + ["posed"] * 2
    live.reset()
    step = live.push(video.frames[9])
    assert step.index == 0 and step.status == "neutral" and step.detected


def test_a_frame_without_a_face_holds_the_rest_pose_and_says_so(demo_clip):
    from sketchrig_nb.video.live import LivePipeline
    rig, _, _, video = demo_clip
    live = LivePipeline(rig, neutral_seconds=0.04)
    step = live.push(np.zeros((240, 320, 3), np.uint8))
    assert step.status == "no face" and "No face" in step.message and np.array_equal(step.x, rig.rest)
    assert live.push(video.frames[0]).status in ("neutral", "posed")


def test_bad_frames_are_refused_and_change_nothing(demo_clip):
    from sketchrig_nb.video.live import LivePipeline
    rig, _, _, video = demo_clip
    live = LivePipeline(rig, neutral_seconds=0.04)
    first = live.push(video.frames[0])
    for bad in (video.frames[0].astype(np.float32), video.frames[0][..., :2], np.zeros((8, 8, 3), np.uint8),
                "frame"):
        with pytest.raises(InputError, match="uint8 BGR"):
            live.push(bad)
    again = live.push(video.frames[1])
    assert again.index == first.index + 1
    with pytest.raises(InputError, match="gain"):
        LivePipeline(rig, gain=1.5)
    with pytest.raises(InputError, match="detect_every"):
        LivePipeline(rig, detect_every=0)
    with pytest.raises(InputError, match="reference_frame"):
        LivePipeline(rig, neutral_seconds=0.2, reference_frame=5)


@pytest.fixture(scope="module")
def grid_and_ict():
    needs_detector()
    from sketchrig_nb.datasets import grid_path, ict_facekit_path, load_ict_facekit
    from sketchrig_nb.video import ICT_VIDEO_FIFTEEN
    if ict_facekit_path() is None or grid_path() is None or not (grid_path() / "bbaf2n.mpg").exists():
        pytest.skip("SKETCHRIG_DATA holds no ICT-FaceKit or no grid/bbaf2n.mpg")
    return load_ict_facekit(ict_facekit_path(), ICT_VIDEO_FIFTEEN), read_video(grid_path() / "bbaf2n.mpg")


def test_fed_frame_by_frame_it_makes_the_offline_targets(grid_and_ict):
    """With the finder on every frame, the offline gain and reference frame, eq. 8's targets are the offline ones.

    The two run the same functions on the same numbers in the same order, so the
    targets agree to the bit on one machine; 1e-9 px leaves room for another
    CPU's vectorised sums. The poses differ only by their warm start: the live
    pipeline's first posed frame starts at rest, the offline one's at the
    frame before, so they meet within a few frames.
    """
    from sketchrig_nb.video import animate_video
    from sketchrig_nb.video.live import LivePipeline
    rig, video = grid_and_ict
    frames = read_video(video.frames[:40])
    offline = animate_video(frames, rig, detector_gain=0.9, reference_frame=6)
    live = LivePipeline(rig, detect_every=1, gain=0.9, reference_frame=6, neutral_seconds=0.4)
    steps = [live.push(f) for f in frames.frames]
    assert [s.status for s in steps[:7]] == ["neutral"] * 6 + ["posed"]
    for f in range(6, 40):
        np.testing.assert_allclose(steps[f].targets, offline.targets.strokes[f], rtol=0, atol=1e-9)
    late = np.stack([s.x for s in steps[12:]])
    assert np.abs(late - offline.animation.x[12:]).max() < 1e-3


def test_with_its_defaults_it_follows_the_offline_animation(grid_and_ict):
    """Finder every 5 frames, a fixed gain, the neutral from the first second: the lip gap as offline's."""
    from sketchrig_nb.video import animate_video
    from sketchrig_nb.video.live import LivePipeline
    rig, video = grid_and_ict
    offline = animate_video(video, rig)
    live = LivePipeline(rig, fps=video.fps)
    steps = [live.push(f) for f in video.frames]
    posed = np.array([s.status == "posed" for s in steps])
    assert posed[24:].all() and not posed[:24].any()
    gap, offline_gap = _gap(rig, rig.landmarks, [s.x for s in steps]), _gap(rig, rig.landmarks, offline.animation.x)
    correlation = np.corrcoef(gap[posed], offline_gap[posed])[0, 1]
    assert correlation >= 0.9, f"lip gap live against offline: {correlation:.3f}"
    assert sum(s.detected for s in steps) <= len(steps) // 5 + 2
