"""Tests of video.py: reading, Lucas-Kanade curve tracking with lost-point marking, landmark layouts.

The real-clip test (GRID, when SKETCHRIG_DATA is set) tracks lips, brows and
eyelids from curves placed by hand on frame 0 and bounds their drift.
"""
import cv2
import numpy as np
import pytest

from sketchrig_nb import datasets
from sketchrig_nb.curves import resample
from sketchrig_nb.video import (
    FEATURE_NAMES,
    LANDMARK_LAYOUTS,
    TrackedCurves,
    Video,
    curves_from_landmarks,
    draw_tracks,
    marked_colors,
    read_video,
    track_curves,
)

W, H = 160, 120


def texture(rng, width=W + 60, height=H + 60):
    """A smooth random grey texture (uint8) with structure at several scales."""
    noise = rng.uniform(0, 255, (height, width)).astype(np.float32)
    image = sum(cv2.GaussianBlur(noise, (0, 0), s) * w for s, w in ((1.5, 0.5), (3, 1.0), (6, 1.5)))
    image = (image - image.min()) / np.ptp(image) * 255
    return image.astype(np.uint8)


def shifted_video(rng, shifts):
    """Frames of one texture translated by (dx, dy) per frame (sub-pixel, bicubic); RGB uint8."""
    base = texture(rng)
    frames = []
    for dx, dy in shifts:
        matrix = np.float32([[1, 0, dx - 30], [0, 1, dy - 30]])
        warped = cv2.warpAffine(base, matrix, (W, H), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)
        frames.append(np.repeat(warped[..., None], 3, axis=2))
    return np.stack(frames)


def two_curves():
    return {"arc": np.array([[40.0, 60.0], [60, 50], [80, 48], [100, 52]]),
            "line": np.array([[50.0, 90.0], [110.0, 85.0]])}


# ------------------------------------------------------------------ reading
def test_read_video_wraps_arrays_and_reports_size(rng):
    frames = rng.integers(0, 256, (5, H, W, 3), dtype=np.uint8)
    video = read_video(frames, fps=30, channel_order="rgb")
    assert isinstance(video, Video)
    assert (video.count, video.size, video.fps) == (5, (W, H), 30.0)
    # Stored BGR: the RGB input comes back through rgb().
    assert np.array_equal(video.rgb(2), frames[2])
    assert np.array_equal(video.frames[2], frames[2][..., ::-1])
    assert video.gray(0).shape == (H, W)
    grey = read_video(frames[..., 0])
    assert grey.frames.shape == (5, H, W, 3) and grey.fps == 25.0


def test_read_video_from_file(tmp_path, rng):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (W, H))
    assert writer.isOpened(), "OpenCV cannot write MJPG here"
    for k in range(6):
        writer.write(np.full((H, W, 3), 40 * k, dtype=np.uint8))
    writer.release()
    video = read_video(path)
    assert (video.count, video.size, video.fps) == (6, (W, H), 20.0)
    assert abs(int(video.frames[3].mean()) - 120) <= 3
    assert read_video(path, max_frames=4).count == 4


def test_read_video_errors(tmp_path, rng):
    with pytest.raises(FileNotFoundError):
        read_video(tmp_path / "missing.mp4")
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video at all" * 10)
    with pytest.raises(ValueError):
        read_video(junk)
    with pytest.raises(ValueError, match="at least 2"):
        read_video(rng.integers(0, 256, (1, H, W, 3), dtype=np.uint8))
    with pytest.raises(ValueError):
        read_video(np.zeros((0, H, W, 3), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        read_video(np.zeros((3, H, W, 3), np.float32))
    with pytest.raises(ValueError):
        read_video(np.zeros((3, H, W, 4), np.uint8))


# ----------------------------------------------------------------- tracking
def test_tracking_follows_a_known_translation(rng):
    shifts = np.cumsum(np.r_[[[0.0, 0.0]], rng.uniform(-1.5, 1.5, (11, 2))], axis=0)
    video = read_video(shifted_video(rng, shifts), channel_order="rgb")
    tracks = track_curves(video, two_curves(), n_points=12)
    assert tracks.points.shape == (12, 2, 12, 2) and tracks.valid.shape == (12, 2, 12)
    assert tracks.names == ("arc", "line") and tracks.fps == 25.0 and tracks.image_size == (W, H)
    assert np.allclose(tracks.points[0, 0], resample(two_curves()["arc"], 12))
    error = tracks.points - tracks.points[0] - shifts[:, None, None, :]
    assert np.abs(error).max() < 0.15, f"tracking error {np.abs(error).max():.3f} px on a pure translation"
    assert tracks.valid.all() and not tracks.lost.any()


def test_occluded_points_are_marked_and_re_formed(rng):
    shifts = np.c_[np.linspace(0, 6, 10), np.linspace(0, -3, 10)]
    frames = shifted_video(rng, shifts)
    # Frames 4-6: a flat grey patch hides the right end of "arc" (x > 80).
    frames[4:7, 35:65, 82:115] = 128
    # Frame 8: the whole of "line" is hidden.
    frames[8, 70:110, 40:130] = 128
    tracks = track_curves(read_video(frames, channel_order="rgb"), two_curves(), n_points=12, anchor=True)
    arc_x = tracks.points[0, 0, :, 0]
    # Points whose whole 21 px window lies on the flat patch cannot be tracked.
    hidden = (arc_x + shifts[6, 0] > 93) & (arc_x + shifts[4, 0] < 104)
    assert hidden.sum() >= 2
    assert not tracks.valid[4:7, 0][:, hidden].any(), "points under the patch must be marked lost"
    assert tracks.valid[4:7, 0][:, arc_x < 70].all()
    # Re-formed from the survivors' motion (a translation): near the truth. Not
    # exact: points at the patch's edge still track, half pulled by the still edge.
    truth = tracks.points[0, 0] + shifts[5]
    assert np.abs(tracks.points[5, 0] - truth).max() < 1.5
    # Frame 8: "line" is lost entirely, flagged, and carries its last positions.
    assert tracks.lost[8, 1] and not tracks.lost[8, 0]
    assert np.allclose(tracks.points[8, 1], tracks.points[7, 1])
    # After the occlusions the frame-0 anchor re-detects the points.
    assert tracks.valid[9].all()
    assert np.abs(tracks.points[9] - tracks.points[0] - shifts[9]).max() < 0.3


def test_anchor_removes_drift_on_a_back_and_forth_motion(rng):
    steps = np.r_[np.linspace(0, 8, 15), np.linspace(8, 0, 15)]
    shifts = np.c_[steps, 0.5 * steps]
    video = read_video(shifted_video(rng, shifts), channel_order="rgb")
    with_anchor = track_curves(video, two_curves(), anchor=True)
    assert np.abs(with_anchor.points[-1] - with_anchor.points[0]).max() < 0.1


def test_tracking_bad_input(rng):
    video = read_video(shifted_video(rng, [(0, 0), (1, 0)]), channel_order="rgb")
    with pytest.raises(ValueError, match="at least 2 points"):
        track_curves(video, [np.array([[50.0, 50.0]])])
    with pytest.raises(ValueError, match="off the"):
        track_curves(video, {"out": np.array([[10.0, 10.0], [W + 5.0, 20.0]])})
    with pytest.raises(ValueError, match="at least 2"):
        track_curves(video.frames[:1], two_curves())
    with pytest.raises(ValueError):
        track_curves(video, [])
    with pytest.raises(ValueError):
        track_curves(video, two_curves(), n_points=1)
    with pytest.raises(ValueError):
        track_curves(video, [np.array([[1.0, np.nan], [3.0, 4.0]])])


def test_tracking_caps_points_and_fits_curves_in_groups_that_change_no_number(rng, monkeypatch):
    """Issue 26: P x P matrices are bounded: P is capped, and curves are re-formed a few at a time."""
    import time

    from sketchrig_nb.video import tracking

    shifts = np.c_[np.linspace(0, 4, 6), np.linspace(0, -2, 6)]
    frames = shifted_video(rng, shifts)
    frames[3, 35:65, 82:115] = 128                           # some points lost: the fit re-forms them
    video = read_video(frames, channel_order="rgb")
    together = track_curves(video, two_curves(), n_points=40)
    monkeypatch.setattr(tracking, "TRACKING_MEMORY", 5 * 8 * 40 * 40)      # one curve at a time
    apart = track_curves(video, two_curves(), n_points=40)
    assert np.array_equal(together.points, apart.points) and np.array_equal(together.valid, apart.valid)
    start = time.perf_counter()
    with pytest.raises(ValueError, match=f"2..{tracking.MAX_TRACKED_POINTS}"):
        track_curves(video, two_curves(), n_points=100_000)
    assert time.perf_counter() - start < 2


def test_tracked_curves_save_and_load_exactly(tmp_path, rng):
    points = rng.normal(50, 10, (4, 2, 6, 2))
    valid = rng.random((4, 2, 6)) > 0.3
    tracks = TrackedCurves(points, valid, ("a", "b"), 30.0, (W, H), {"method": "test"})
    tracks.save(tmp_path / "tracks")
    again = TrackedCurves.load(tmp_path / "tracks")
    assert np.array_equal(again.points, points) and np.array_equal(again.valid, valid)
    assert (again.names, again.fps, again.image_size, again.info) == (("a", "b"), 30.0, (W, H), {"method": "test"})
    assert np.array_equal(again["b"], points[:, 1])
    with pytest.raises(ValueError):
        TrackedCurves(points, valid[:, :1], ("a", "b"))


def test_draw_tracks_and_marked_colors(rng):
    tracks = TrackedCurves(np.full((1, 1, 4, 2), 20.0) + np.arange(4)[None, None, :, None] * 5,
                           np.array([[[True, True, False, True]]]), ("c",))
    image = draw_tracks(np.zeros((40, 60, 3), np.uint8), tracks, 0)
    assert image.shape == (40, 60, 3) and image.any()
    assert draw_tracks(np.zeros((40, 60, 3), np.uint8), tracks, 0, scale=2).shape == (80, 120, 3)
    vertices = rng.normal(size=(200, 3))
    colours = marked_colors(vertices, [0, 1], radius=1e-6)
    assert colours.dtype == np.uint8 and colours.shape == (200, 3)
    assert (colours[:2] == (60, 30, 30)).all() and (colours[2:].mean(axis=0) > 100).all()


# ---------------------------------------------------------------- landmarks
def fake_68(frames=3):
    """68 landmarks laid out roughly like a face (pixels), one frame per row."""
    rng = np.random.default_rng(3)
    base = rng.uniform(50, 150, (68, 2))
    return np.stack([base + [2.0 * f, -1.0 * f] for f in range(frames)])


def test_landmark_layouts_are_well_formed():
    for layout, spec in LANDMARK_LAYOUTS.items():
        assert tuple(spec["curves"]) == FEATURE_NAMES
        for name, ids in spec["curves"].items():
            assert len(ids) == len(set(ids)) >= 4, (layout, name)
            assert max(ids) < min(spec["count"])
        curves = spec["curves"]
        # Upper and lower lid, outer and inner lips share their corners.
        for upper, lower in (("upper_lid_L", "lower_lid_L"), ("upper_lid_R", "lower_lid_R"),
                             ("outer_upper_lip", "outer_lower_lip"), ("inner_upper_lip", "inner_lower_lip")):
            assert (curves[upper][0], curves[upper][-1]) == (curves[lower][0], curves[lower][-1])
    spec = LANDMARK_LAYOUTS["68"]["curves"]
    assert spec["brow_R"] == list(range(17, 22)) and spec["brow_L"] == list(range(22, 27))
    assert sorted(spec["outer_upper_lip"] + spec["outer_lower_lip"][1:-1]) == list(range(48, 60))
    assert sorted(spec["inner_upper_lip"] + spec["inner_lower_lip"][1:-1]) == list(range(60, 68))
    # The chin: the jaw line's lower part around its tip (8), image left (the subject's right) to right.
    assert spec["chin"] == list(range(5, 12))
    mesh = LANDMARK_LAYOUTS["mediapipe"]["curves"]["chin"]
    assert mesh[0] == 136 and mesh[len(mesh) // 2] == 152 and mesh[-1] == 365


def test_curves_from_68_landmarks_follow_the_landmarks():
    landmarks = fake_68()
    tracks = curves_from_landmarks(landmarks, "68", n_points=9, fps=30)
    assert tracks.names == FEATURE_NAMES and tracks.points.shape == (3, 11, 9, 2)
    assert tracks.valid.all() and tracks.fps == 30
    brow = tracks["brow_R"]
    # End points are the end landmarks; a translation of the landmarks translates every point.
    assert np.allclose(brow[:, 0], landmarks[:, 17]) and np.allclose(brow[:, -1], landmarks[:, 21])
    assert np.allclose(brow[2] - brow[0], [4.0, -2.0])
    # Every point lies on the landmark polyline of its frame.
    chain = landmarks[1, LANDMARK_LAYOUTS["68"]["curves"]["brow_R"]]
    dense = resample(chain, 2000)
    assert np.min(np.linalg.norm(brow[1][:, None] - dense[None], axis=2), axis=1).max() < 0.2


def test_curves_from_mediapipe_landmarks_scaled_and_with_gaps():
    rng = np.random.default_rng(5)
    landmarks = rng.uniform(0.2, 0.8, (4, 478, 3))
    landmarks[2, 61] = np.nan                                 # a missed lip corner in frame 2
    tracks = curves_from_landmarks(landmarks, "mediapipe", image_size=(640, 480), names=["outer_upper_lip",
                                                                                            "brow_L"])
    assert tracks.names == ("outer_upper_lip", "brow_L") and tracks.image_size == (640, 480)
    assert np.allclose(tracks["brow_L"][0, 0], landmarks[0, 336, :2] * [640, 480])
    assert tracks.lost[2, 0] and not tracks.lost[2, 1]
    assert np.array_equal(tracks["outer_upper_lip"][2], tracks["outer_upper_lip"][1])
    assert curves_from_landmarks(landmarks[:, :468], "mediapipe").points.shape[1] == len(FEATURE_NAMES) == 11


def test_landmarks_of_the_wrong_shape():
    with pytest.raises(ValueError, match="layout '68'"):
        curves_from_landmarks(np.zeros((3, 67, 2)), "68")
    with pytest.raises(ValueError):
        curves_from_landmarks(np.zeros((3, 68, 4)), "68")
    with pytest.raises(ValueError):
        curves_from_landmarks(np.zeros((3, 470, 2)), "mediapipe")
    with pytest.raises(ValueError, match="layout"):
        curves_from_landmarks(fake_68(), "dlib5")
    with pytest.raises(ValueError, match="unknown curve"):
        curves_from_landmarks(fake_68(), "68", names=["nose"])
    with pytest.raises(ValueError, match="no frame"):
        curves_from_landmarks(np.full((2, 68, 2), np.nan), "68")


# -------------------------------------------------------------- a real clip
GRID_CURVES = datasets.GRID_FRAME0_CURVES


def grid_clip():
    from sketchrig_nb.datasets import grid_path
    folder = grid_path()
    if folder is None or not (folder / "id2_vcd_swwp2s.mpg").exists():
        pytest.skip("SKETCHRIG_DATA does not point at a folder holding grid/id2_vcd_swwp2s.mpg")
    return read_video(folder / "id2_vcd_swwp2s.mpg")


def mouth_opening(video, tracks):
    """An image measure of the mouth's opening, independent of the lip tracks' shape.

    Rows of non-lip pixels (teeth or the dark mouth; lips are red: R - G is
    high) in the middle third of the mouth, between the tracked outer lips.
    """
    upper, lower = tracks["outer_upper_lip"], tracks["outer_lower_lip"]
    middle = slice(upper.shape[1] // 3, -(upper.shape[1] // 3))
    rows = []
    for f, frame in enumerate(video.frames.astype(np.float64)):
        x0, x1 = int(upper[f, middle, 0].min()), int(upper[f, middle, 0].max()) + 1
        y0, y1 = int(round(upper[f, middle, 1].mean())), int(round(lower[f, middle, 1].mean())) + 1
        band = frame[y0:y1, x0:x1].mean(axis=1)
        redness = band[:, 2] - band[:, 1]
        rows.append(np.count_nonzero(redness < np.percentile(redness, 90) - 18))
    return np.array(rows, dtype=np.float64)


@pytest.fixture(scope="module")
def grid_tracks():
    video = grid_clip()
    return video, track_curves(video, {name: np.array(c) for name, c in GRID_CURVES.items()})


@pytest.mark.data
def test_grid_curves_stay_on_their_features(grid_tracks):
    from conftest import artifacts_dir

    video, tracks = grid_tracks
    assert tracks.points.shape == (75, 10, 16, 2)
    # Drift: track forwards, then backwards from where the curves ended up; the
    # mean distance by which they come back to where they started on frame 0.
    # Over frames 0-67: the clip ends in a blink, and a track that starts on
    # closed eyes measures the blink, not drift.
    end = 67
    back = track_curves(video.frames[end::-1], {n: tracks.points[end, i] for i, n in enumerate(tracks.names)})
    returned = np.linalg.norm(back.points[-1] - tracks.points[0], axis=-1).mean(axis=1)      # (C,)
    print("forward-backward return error per curve (px):", dict(zip(tracks.names, returned.round(2))))
    assert returned.mean() < 1.5, f"mean drift over the clip {returned.mean():.2f} px (bound 1.5)"
    assert returned.max() < 3.0, f"worst curve drifts {returned.max():.2f} px (bound 3)"
    assert tracks.valid.mean() > 0.9 and not tracks.lost.any()
    # The lips stay in the mouth: their gap follows an image measure of the opening.
    gap = np.linalg.norm(tracks["outer_lower_lip"][:, 5:11] - tracks["outer_upper_lip"][:, 5:11], axis=-1).mean(1)
    opening = mouth_opening(video, tracks)
    correlation = np.corrcoef(gap, opening)[0, 1]
    print(f"outer-lip gap vs image mouth opening: correlation {correlation:.3f}")
    assert correlation > 0.75, f"tracked lips follow the mouth: correlation {correlation:.3f} (bound 0.75)"
    # Brows and lower lids barely move on this still-headed speaker: their mean
    # height stays near frame 0's, except in blinks. The speaker blinks three
    # times (about frames 26-30, 42-48, 70-74; found from the upper lids'
    # drop). In a blink the closing upper lid drags the lower lid curves down
    # by up to ~6 px -- optical flow's known weak spot on lids, which the
    # forward-backward check cannot see, as the drag is the same both ways --
    # and they return once the eye opens.
    def drop(name):
        return tracks[name][:, :, 1].mean(axis=1) - tracks[name][0, :, 1].mean()
    blink = (drop("upper_lid_L") > 1.0) | (drop("upper_lid_R") > 1.0)
    blink = np.convolve(blink, np.ones(7), mode="same") > 0          # and 3 frames either side
    print("blink frames:", np.flatnonzero(blink).tolist())
    assert 5 < blink.sum() < 40
    for name in ("brow_L", "brow_R"):
        assert np.abs(drop(name)).max() < 2.0, f"{name} moves {np.abs(drop(name)).max():.2f} px off frame 0"
    for name in ("lower_lid_L", "lower_lid_R"):
        still, closing = np.abs(drop(name))[~blink].max(), np.abs(drop(name))[blink].max()
        print(f"{name}: worst {still:.2f} px off frame 0 with the eyes open, {closing:.2f} px in blinks")
        assert still < 1.5, f"{name} is {still:.2f} px off frame 0 with the eyes open"
        assert closing < 7.0, f"{name} is dragged {closing:.2f} px in a blink"
    picture = np.hstack([draw_tracks(video.frames[f], tracks, f, scale=3)[130 * 3:235 * 3, 125 * 3:235 * 3]
                         for f in (0, 20, 35, 50, 74)])
    cv2.imwrite(str(artifacts_dir() / "grid_tracks.png"), picture)
    zoom = draw_tracks(video.frames[0], tracks, 0, scale=6)[135 * 6:230 * 6, 130 * 6:230 * 6]
    cv2.imwrite(str(artifacts_dir() / "grid_frame0_curves.png"), zoom)


# -------------------------------------------------------------- stable points, detector, no-coordinates pipeline
def test_stable_points_are_tracked_with_the_curves(rng):
    shifts = np.cumsum(np.r_[[[0.0, 0.0]], rng.uniform(-1.5, 1.5, (9, 2))], axis=0)
    video = read_video(shifted_video(rng, shifts), channel_order="rgb")
    stable = np.array([[30.0, 30.0], [130.0, 30.0], [80.0, 100.0], [60.0, 70.0]])
    tracks = track_curves(video, two_curves(), n_points=8, stable=stable)
    assert tracks.stable.shape == (10, 4, 2) and tracks.stable_valid.shape == (10, 4)
    assert np.allclose(tracks.stable[0], stable)
    error = tracks.stable - stable[None] - shifts[:, None, :]
    assert np.abs(error).max() < 0.15, f"stable points off by {np.abs(error).max():.3f} px on a translation"
    # The fitted head motion is that translation, so retargeting removes it all.
    from sketchrig_nb.video import fit_head_motion
    assert np.allclose(fit_head_motion(tracks.stable)[:, :2, 2], shifts, atol=0.15)
    for bad in (np.zeros((1, 2)), np.full((3, 2), np.nan), np.zeros((3, 3))):
        with pytest.raises(ValueError, match="stable"):
            track_curves(video, two_curves(), stable=bad)


def test_curves_are_tracked_alike_with_or_without_stable_points(rng):
    """Stable points share the curves' LK calls (one per frame and direction): the curves' tracks do not change."""
    shifts = np.cumsum(np.r_[[[0.0, 0.0]], rng.uniform(-1.5, 1.5, (7, 2))], axis=0)
    video = read_video(shifted_video(rng, shifts), channel_order="rgb")
    stable = np.array([[30.0, 30.0], [130.0, 30.0], [80.0, 100.0]])
    for anchor in (False, True):
        alone = track_curves(video, two_curves(), n_points=8, anchor=anchor)
        shared = track_curves(video, two_curves(), n_points=8, stable=stable, anchor=anchor)
        assert np.array_equal(alone.points, shared.points) and np.array_equal(alone.valid, shared.valid)


def test_stable_points_save_load_and_come_from_landmarks(tmp_path):
    tracks = curves_from_landmarks(fake_68(4))
    assert tracks.stable.shape == (4, 13, 2) and tracks.stable_valid.all()
    assert np.allclose(tracks.stable, fake_68(4)[:, [27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45]])
    tracks.save(tmp_path / "t")
    again = TrackedCurves.load(tmp_path / "t")
    assert np.array_equal(again.stable, tracks.stable) and np.array_equal(again.stable_valid, tracks.stable_valid)
    with pytest.raises(ValueError, match="stable must be"):
        TrackedCurves(tracks.points, tracks.valid, tracks.names, stable=np.zeros((2, 13, 2)))


def test_without_the_video_extra_the_detector_says_how_to_get_it(monkeypatch):
    import sys

    from sketchrig_nb.video import detect
    monkeypatch.setattr(detect, "_MODELS", {})
    monkeypatch.setitem(sys.modules, "dlib", None)                # import dlib now raises ImportError
    assert not detect.detector_available()
    with pytest.raises(ImportError, match=r'pip install -e "\.\[video\]"'):
        detect.detect_landmarks(np.zeros((2, 40, 40, 3), np.uint8))
    # Landmarks given: no detector needed.
    curves, stable = detect.automatic_curves(None, landmarks=fake_68(1)[0])
    assert set(curves) == set(FEATURE_NAMES) and stable.shape == (13, 2)
    assert np.array_equal(curves["outer_upper_lip"], fake_68(1)[0][48:55])


def needs_detector():
    from sketchrig_nb.video import detector_available
    if not detector_available():
        pytest.skip('the face-landmark detector is not installed (pip install -e ".[video]")')


@pytest.mark.data
def test_detector_places_the_curves_where_the_hand_placed_ones_are():
    needs_detector()
    from sketchrig_nb.video import automatic_curves, detect_landmarks
    video = grid_clip()
    curves, stable = automatic_curves(video, 0)
    for name in ("outer_upper_lip", "outer_lower_lip", "upper_lid_L", "upper_lid_R"):
        hand = resample(np.array(GRID_CURVES[name]), 16)
        auto = resample(curves[name], 16)
        # Mean distance between the detector's and the hand-placed curves, point for point.
        error = np.linalg.norm(hand - auto, axis=1).mean()
        assert error < 4.0, f"{name}: detector curve {error:.2f} px from the hand-placed one"
    landmarks = detect_landmarks(video)
    assert landmarks.shape == (video.count, 68, 2) and np.isfinite(landmarks).all()
    assert np.allclose(landmarks[0, [27, 30, 36, 45]], stable[[0, 3, 9, 12]])


@pytest.mark.data
def test_animate_video_with_no_coordinates_follows_the_speakers_lips():
    needs_detector()
    from sketchrig_nb.datasets import ict_facekit_path, load_ict_facekit
    from sketchrig_nb.video import animate_video, detect_landmarks
    from sketchrig_nb.video.auto import ICT_VIDEO_FIFTEEN, TRACKED_CURVES
    if ict_facekit_path() is None:
        pytest.skip("SKETCHRIG_DATA holds no ICT-FaceKit")
    rig = load_ict_facekit(ict_facekit_path(), ICT_VIDEO_FIFTEEN)
    video = read_video(grid_clip().frames[:50])
    from sketchrig_nb.video import inner_lip_gap as gap

    speaker = gap(detect_landmarks(video))
    results = {}
    for head in ("auto", None):
        result = animate_video(video, rig, curves="lips", head_motion=head)
        posed = np.stack([rig.deform(x)[rig.landmarks] for x in result.animation.x])
        results[head] = (np.corrcoef(gap(posed), speaker)[0, 1], result)
    correlation, result = results["auto"]
    print(f"lip-gap correlation {correlation:.3f} (raw eq. 8: {results[None][0]:.3f})")
    assert correlation > 0.7
    untracked = [i for i, n in enumerate(rig.names) if n.startswith(("brow", "eye"))]
    assert np.abs(result.animation.x[:, untracked]).max() < 0.1, "shapes of untracked features moved"
    assert result.tracks.stable is not None and result.animation.failed.sum() == 0
    assert result.tracks.names == TRACKED_CURVES, "the chin is tracked only when posed"
    assert result.tracks.info["max_level"] == 2, "a GRID face (about 100 px wide) needs two pyramid levels"
    # The defaults: the detector blended in (a gain per curve), a free offset for the mouth, poses of the rig only.
    gains = result.tracks.info["fused"]["detector_gain"]
    assert len(gains) == len(result.tracks.names) and all(0 <= g <= 1 for g in gains)
    assert result.offsets.shape == (video.count, 1, 2) and result.animation.x.shape == (video.count, rig.n_params)
    plain = animate_video(video, rig, curves="lips", drift=None, offsets=False)
    assert plain.offsets is None and "fused" not in plain.tracks.info
    # Every stage's time on both clocks; posing is single-threaded, so its CPU time is about its wall time.
    assert set(result.cpu_seconds) == set(result.seconds) >= {"detect", "track", "head_motion", "animate"}
    assert all(v >= 0 for v in result.cpu_seconds.values())
    assert result.cpu_seconds["animate"] <= 1.5 * result.seconds["animate"] + 0.05
    # Landmarks from elsewhere take the detector's place: the same ones give the same animation (to
    # round-off: numba's kernels may replace numpy's between the runs), a shifted set moves the tracked
    # curves, and a wrong shape is refused.
    landmarks = detect_landmarks(video)
    given = animate_video(video, rig, curves="lips", head_motion="auto", landmarks=landmarks)
    np.testing.assert_allclose(given.animation.x, result.animation.x, atol=1e-6)
    shifted = animate_video(video, rig, curves="lips", head_motion="auto", landmarks=landmarks + (3.0, 0.0))
    assert np.allclose(shifted.tracks.points[0], given.tracks.points[0] + (3.0, 0.0), atol=1e-6)
    with pytest.raises(ValueError, match=r"\(F, 68, 2\)"):
        animate_video(video, rig, curves="lips", landmarks=landmarks[:-1])
    with pytest.raises(ValueError, match="inf"):
        animate_video(video, rig, curves="lips", landmarks=np.where(landmarks > 100, np.inf, landmarks))


@pytest.mark.data
def test_cli_animate_a_clip_with_no_coordinates(tmp_path, capsys):
    needs_detector()
    from sketchrig_nb.cli import main
    from sketchrig_nb.datasets import grid_path, ict_facekit_path
    if ict_facekit_path() is None or grid_path() is None or not (grid_path() / "lbax4n.mpg").exists():
        pytest.skip("SKETCHRIG_DATA holds no ICT-FaceKit or no grid/lbax4n.mpg")
    clip = str(grid_path() / "lbax4n.mpg")
    out = tmp_path / "lbax4n"
    assert main(["animate", clip, "--rig", "ict", "--max-frames", "30", "--out", str(out)]) == 0
    for suffix in (".json", ".npz", ".csv", ".glb"):
        assert out.with_suffix(suffix).is_file(), suffix
    from sketchrig_nb.video import Animation
    animation = Animation.load(out)
    # --rig ict is the whole face; --shapes asks for a subset.
    assert animation.n_frames == 30 and animation.x.shape[1] == 53 and not animation.failed.any()
    assert main(["animate", clip, "--rig", "ict", "--shapes", "ict15", "--max-frames", "8", "--out", str(out)]) == 0
    assert Animation.load(out).x.shape[1] == 15
    assert main(["animate", clip, "--rig", "ict", "--shapes", "jawOpen,nosuchShape", "--out", str(out)]) == 2
    assert "nosuchShape" in capsys.readouterr().err
    # A rig file and a glTF face with no landmark ids of their own: found on renders of the rest face.
    from sketchrig_nb import datasets
    from sketchrig_nb.gltf import export_glb
    from sketchrig_nb.io import save_rig
    demo = datasets.demo_face().subset(datasets.DEMO_FIFTEEN)
    save_rig(tmp_path / "demo", demo)
    export_glb(tmp_path / "demo.glb", demo)
    for rig in (str(tmp_path / "demo"), str(tmp_path / "demo.glb")):
        assert main(["animate", clip, "--rig", rig, "--max-frames", "8", "--out", str(out)]) == 0, rig
        assert Animation.load(out).x.shape[1] == 15


def test_one_euro_removes_jitter_on_a_still_point_and_does_not_lag_a_fast_one(rng):
    from sketchrig_nb.video import filter_tracks, one_euro
    frames = 100
    still = 50 + rng.normal(0, 0.3, frames)                       # tracking jitter, 0.3 px
    filtered = one_euro(still, fps=25)
    assert np.std(np.diff(filtered)) < 0.35 * np.std(np.diff(still))
    # A mouth opening 8 px in 4 frames: the filtered path reaches 90 % of it within a frame of the input.
    ramp = np.clip((np.arange(frames) - 40) / 4, 0, 1) * 8.0
    out = one_euro(ramp, fps=25)
    first = lambda signal: int(np.argmax(signal >= 0.9 * 8.0))  # noqa: E731
    assert first(out) - first(ramp) <= 1
    # A constant low-pass as smooth on the still point lags the same ramp by several frames.
    slow = one_euro(ramp, fps=25, beta=0.0)
    assert first(slow) - first(ramp) >= 5
    tracks = curves_from_landmarks(fake_68(6))
    smoothed = filter_tracks(tracks)
    assert smoothed.points.shape == tracks.points.shape and np.array_equal(smoothed.points[0], tracks.points[0])
    assert "one_euro" in smoothed.info["filter"] and smoothed.stable.shape == tracks.stable.shape
    with pytest.raises(ValueError, match="fps"):
        one_euro(ramp, fps=0)


def test_fuse_landmarks_removes_slow_drift_and_keeps_fast_motion(rng):
    from sketchrig_nb.video import filters
    truth = curves_from_landmarks(fake_68(60))
    motion = 4 * np.sin(np.arange(60) / 2.0)[:, None, None, None] * [0.0, 1.0]       # a fast lip-like motion
    drift = np.linspace(0, 3, 60)[:, None, None, None] * [1.0, 0.5]                    # 3 px over the clip
    flow = TrackedCurves(truth.points + motion + drift, truth.valid, truth.names)
    detector = TrackedCurves(truth.points + motion + rng.normal(0, 0.8, truth.points.shape), truth.valid,
                             truth.names)
    fused = filters.fuse_landmarks(flow, detector)
    # Eq. 8 uses changes from a reference frame, so compare changes (frame 10 as reference, away from the ends).
    change = truth.points + motion - (truth.points + motion)[10]
    error = lambda t: np.abs(t.points - t.points[10] - change)[10:-10].mean()  # noqa: E731
    assert error(fused) < 0.3 * error(flow) and error(fused) < 0.5 * error(detector)
    assert np.allclose(fused.points[0], flow.points[0], atol=1e-9)
    with pytest.raises(ValueError, match="lack the curves"):
        filters.fuse_landmarks(flow, TrackedCurves(truth.points[:, :2], truth.valid[:, :2], ("a", "b")))


def test_blend_landmarks_bounds_the_flows_drift_and_keeps_its_steps(rng):
    from sketchrig_nb.video import filters
    frames = 80
    # The ten curves this test was written with: its low-gain estimate (q = 0.25 px^2 a step under
    # r = 9) is within the pooled estimate's noise, so another set of random draws can land at 0.
    truth = curves_from_landmarks(fake_68(frames), names=FEATURE_NAMES[:10])
    motion = 4 * np.sin(np.arange(frames) / 2.0)[:, None, None, None] * [0.0, 1.0]
    drift = np.linspace(0, 6, frames)[:, None, None, None] * [1.0, 0.5]                # 6 px over the clip
    moving = truth.points + motion
    flow = TrackedCurves(moving + drift, truth.valid, truth.names, stable=truth.stable + drift[:, 0],
                         stable_valid=truth.stable_valid)
    detector = TrackedCurves(moving + rng.normal(0, 0.8, moving.shape), truth.valid, truth.names,
                             stable=truth.stable, stable_valid=truth.stable_valid)
    blended = filters.blend_landmarks(flow, detector, gain=0.5)
    error = lambda t: np.abs(t.points - moving)[10:].mean()  # noqa: E731
    # The drift, 3 px on average, is held to its per-frame step / gain; the detector's jitter is averaged down.
    assert error(blended) < 0.15 * error(flow) and error(blended) < 0.7 * error(detector)
    assert np.abs(blended.stable - truth.stable)[10:].mean() < 0.15 * np.abs(drift).mean()
    assert np.allclose(filters.blend_landmarks(flow, detector, 0.0).points, flow.points)
    assert np.allclose(filters.blend_landmarks(flow, detector, 1.0).points[1:], detector.points[1:])
    # Where the detector found nothing, the flow's step carries the estimate.
    seen = truth.valid.copy()
    seen[40:50] = False
    gappy = filters.blend_landmarks(flow, TrackedCurves(np.where(seen[..., None], detector.points, np.nan), seen,
                                                         truth.names), 1.0)
    assert np.allclose(gappy.points[40:50] - gappy.points[39], flow.points[40:50] - flow.points[39])
    assert gappy.info["fused"]["detector_gain"] == 1.0
    with pytest.raises(ValueError, match="gain"):
        filters.blend_landmarks(flow, detector, 1.5)
    # The gain estimated from the clip: high when the flow's steps err more than the detector, low when less.
    steps = rng.normal(0, 1.0, moving.shape).cumsum(axis=0)                             # flow error: a random walk
    noisy_flow = TrackedCurves(moving + 0.5 * steps, truth.valid, truth.names)
    sharp = TrackedCurves(moving + rng.normal(0, 0.1, moving.shape), truth.valid, truth.names)
    blurred = TrackedCurves(moving + rng.normal(0, 3.0, moving.shape), truth.valid, truth.names)
    high = filters.detector_gain(noisy_flow.points, sharp.points)
    low = filters.detector_gain(noisy_flow.points, blurred.points)
    assert high > 0.9 and 0.1 < low < 0.4, (high, low)
    per_curve = filters.blend_landmarks(noisy_flow, sharp).info["fused"]["detector_gain"]
    assert len(per_curve) == len(truth.names) and min(per_curve) > 0.9


@pytest.mark.data
def test_offsets_take_a_shift_of_both_lips_and_leave_the_jaw_shut():
    """Both lips moved down (residual head motion): with offsets the jaw stays shut; without, it opens."""
    from sketchrig_nb.video import animate, front_camera, landmark_references, reference_strokes
    from sketchrig_nb.video.auto import CURVE_SETS, ICT_VIDEO_FIFTEEN
    from sketchrig_nb.video.offsets import animate_with_offsets, feature_groups, with_offsets
    if datasets.ict_facekit_path() is None:
        pytest.skip("SKETCHRIG_DATA holds no ICT-FaceKit")
    face = datasets.load_ict_facekit(datasets.ict_facekit_path(), ICT_VIDEO_FIFTEEN)
    references = landmark_references(face, front_camera(face, face.landmarks), face.landmarks, CURVE_SETS["lips"])
    camera = front_camera(face, face.landmarks)
    drawn = reference_strokes(face, camera, references)
    frames = 6
    shift = np.linspace(0, 8, frames)[:, None, None] * [0.0, 1.0]                   # 8 px down, both lips
    targets = {n: drawn[n][None] + shift for n in drawn}
    groups = feature_groups(references)
    assert groups == {"mouth": ("outer_upper_lip", "outer_lower_lip")}
    posed, moved = with_offsets(face, references, groups, camera)
    assert posed.names[-4:] == ("offset_mouth+x", "offset_mouth-x", "offset_mouth+y", "offset_mouth-y")
    assert posed.n_params == face.n_params + 4 and np.all(posed.bounds[-4:, 0] == 0)
    free = animate(posed, camera, moved, targets, progress=False)
    plain = animate(face, camera, references, targets, progress=False)
    assert free.x[:, :face.n_params].max() < 0.1 < plain.x.max()
    assert free.pixel_error[-1] < 0.3 * plain.pixel_error[-1]
    animation, shifts = animate_with_offsets(face, camera, references, targets)
    assert animation.x.shape == (frames, face.n_params) and animation.names == face.names
    assert shifts.shape == (frames, 1, 2) and shifts[-1, 0, 1] < 0                    # down the view: -y
    assert abs(shifts[-1, 0, 0]) < 0.2 * abs(shifts[-1, 0, 1])
    # A jaw opening (the lower lip alone moves) is still the jaw, not a shift.
    jaw = np.zeros(face.n_params)
    jaw[list(face.names).index("jawOpen")] = 0.4
    opened = reference_strokes(face, camera, references, jaw)
    ramp = np.linspace(0, 1, frames)[:, None, None]
    animation, shifts = animate_with_offsets(face, camera, references,
                                             {n: drawn[n][None] + ramp * (opened[n] - drawn[n])[None] for n in drawn})
    assert animation.x[-1, list(face.names).index("jawOpen")] == pytest.approx(0.4, abs=0.05)
    assert np.abs(shifts).max() < 0.05
    with pytest.raises(ValueError, match="not among the references"):
        with_offsets(face, references, {"eye_R": ("brow_R",)})
    with pytest.raises(TypeError, match="BlendShapeRig"):
        with_offsets(object(), references, groups)


@pytest.mark.data
def test_the_chin_tells_the_jaw_from_the_lower_lip():
    """ICT-53 opens its jaw while smiling: with the chin it is jawOpen, frame by frame; from the lips alone
    (where mouthLowerDown fits as well) the anchored prior reads it as jawOpen too."""
    from sketchrig_nb.video import front_camera, landmark_references, reference_strokes
    from sketchrig_nb.video.auto import CURVE_SETS, REFERENCE_ANCHORS, measurable_shapes
    from sketchrig_nb.video.offsets import animate_with_offsets
    if datasets.ict_facekit_path() is None:
        pytest.skip("SKETCHRIG_DATA holds no ICT-FaceKit")
    face = datasets.load_ict_facekit(datasets.ict_facekit_path())
    camera = front_camera(face, face.landmarks)
    names = list(face.names)
    jaw, lowered = names.index("jawOpen"), [names.index("mouthLowerDown_L"), names.index("mouthLowerDown_R")]
    truth = np.zeros((8, face.n_params))
    truth[:, jaw] = np.linspace(0, 0.35, 8)
    truth[:, [names.index("mouthSmile_L"), names.index("mouthSmile_R")]] = np.linspace(0, 0.5, 8)[:, None]
    posed = {}
    for label, curves in (("lips", CURVE_SETS["lips"]), ("chin", CURVE_SETS["lips"] + ("chin",))):
        references = landmark_references(face, camera, face.landmarks, curves)
        targets = {n: np.stack([reference_strokes(face, camera, references, x)[n] for x in truth]) for n in curves}
        posed[label] = animate_with_offsets(face, camera, references, targets,
                                            active=measurable_shapes(face, references.values()))[0]
    assert "chin" in CURVE_SETS["face"] and "chin" not in CURVE_SETS["lips"]
    assert len(landmark_references(face, camera, face.landmarks, ["chin"])["chin"].corners) == REFERENCE_ANCHORS["chin"]
    lips, chin = posed["lips"], posed["chin"]
    # Both fit the strokes (they are the rig's own); only the chin's pose is the one drawn.
    assert lips.pixel_error.max() < 0.2 and chin.pixel_error.max() < 0.2
    assert np.abs(chin.x[:, jaw] - truth[:, jaw]).max() < 0.03
    assert np.abs(chin.x[:, lowered]).max() < 0.05
    # Before issue 23 (the staged prior centred at the previous frame) the lips alone read mouthLowerDown
    # > 0.3 here and jawOpen under half the truth.
    assert abs(lips.x[3, jaw] - truth[3, jaw]) < 0.03 and lips.x[3, lowered].max() < 0.1


def test_feature_groups_pair_each_brow_with_its_lids():
    from sketchrig_nb.video import FEATURE_NAMES
    from sketchrig_nb.video.offsets import feature_groups
    groups = feature_groups(FEATURE_NAMES)
    assert groups["eye_R"] == ("brow_R", "upper_lid_R", "lower_lid_R")
    assert groups["eye_L"] == ("brow_L", "upper_lid_L", "lower_lid_L")
    assert len(groups["mouth"]) == 4 and feature_groups(["nose"]) == {"nose": ("nose",)}
    # The chin shifts on its own: in the mouth's group a shift with the upper lip raised passes for a jaw.
    assert groups["chin"] == ("chin",)


def test_reforming_a_curve_does_not_depend_on_the_curves_reformed_with_it(rng):
    """The batched local-linear fit gives each curve the arithmetic it would have alone."""
    from sketchrig_nb.video.tracking import _smooth_displacement
    start = rng.uniform(0, 200, (4, 16, 2))
    measured = start + rng.normal(0, 1.0, start.shape) + rng.normal(0, 3.0, (4, 1, 2))
    measured[1, 5] += 15.0                                      # an outlier
    ok = rng.random((4, 16)) > 0.3
    ok[2] = False                                               # a curve with no survivor
    together = _smooth_displacement(start, measured, ok, 3.0, 2.0)
    for c in range(4):
        alone = _smooth_displacement(start[c:c + 1], measured[c:c + 1], ok[c:c + 1], 3.0, 2.0)
        for batched, single in zip(together, alone):
            np.testing.assert_array_equal(batched[c:c + 1], single)
    assert not together[2][2] and together[2][1] and not together[1][1, 5]


def test_a_narrow_fit_moves_a_point_with_its_nearest_survivor(rng):
    """A kernel too narrow to reach any survivor underflows to no weight: the point takes the nearest one's motion."""
    from sketchrig_nb.video.tracking import _smooth_displacement
    start = rng.uniform(0, 100, (1, 16, 2))
    measured = start.copy()
    measured[0, :8] += (2.0, 0.0)
    measured[0, 8:] += (0.0, -3.0)
    ok = np.zeros((1, 16), dtype=bool)
    ok[0, [0, 15]] = True
    fitted, _, done = _smooth_displacement(start, measured, ok, 1e-3, 2.0)
    assert done[0] and np.isfinite(fitted).all()
    np.testing.assert_allclose(fitted[0, :8] - start[0, :8], np.tile([2.0, 0.0], (8, 1)), atol=1e-12)
    np.testing.assert_allclose(fitted[0, 8:] - start[0, 8:], np.tile([0.0, -3.0], (8, 1)), atol=1e-12)


def test_the_flows_pyramid_follows_a_fifth_of_the_face_a_frame():
    """pyramid_levels: the fewest levels (at least 2) whose top level, in half a 15 px window, follows 0.18 of the
    face's width; a face twice as wide needs one level more."""
    from sketchrig_nb.video.auto import FLOW_REACH, pyramid_levels

    def face(width):
        return {"brow_R": np.array([[10.0, 50.0], [10.0 + width / 2, 40.0]]),
                "brow_L": np.array([[10.0 + width / 2, 40.0], [10.0 + width, 50.0]])}

    assert [pyramid_levels(face(w)) for w in (20, 90, 155, 300, 320, 600, 650)] == [2, 2, 2, 3, 4, 4, 5]
    for width in (90.0, 300.0, 650.0):
        levels = pyramid_levels(face(width))
        assert 7 * 2 ** levels >= FLOW_REACH * width and (levels == 2 or 7 * 2 ** (levels - 1) < FLOW_REACH * width)


def test_pyramid_levels_checks_its_curves():
    from sketchrig_nb.video.auto import pyramid_levels
    assert pyramid_levels([np.array([[0.0, 0.0], [300.0, 5.0]])]) == 3      # a list of curves, as track_curves takes
    for bad in ({}, [], {"brow_R": np.array([[0.0, np.nan], [10.0, 0.0]])}):
        with pytest.raises(ValueError, match="finite"):
            pyramid_levels(bad)
    with pytest.raises(ValueError, match="win_size"):
        pyramid_levels({"a": np.array([[0.0, 0.0], [90.0, 0.0]])}, win_size=1)


@pytest.mark.data
def test_every_shape_of_a_rig_follows_the_speakers_lips():
    """ICT's 53 shapes and the demo face (landmarks found on renders) open the mouth when the speaker does.

    lwbsza's lips close fully only mid-blink, and lbax4n's speaker presses them: the clips where a face
    searched over every shape pushed its lips through each other (mouthClose alone), or was mapped from
    a half-open mouth, before the mouth took its own rest frame.
    """
    needs_detector()
    from sketchrig_nb.datasets import grid_path, ict_facekit_path, load_ict_facekit
    from sketchrig_nb.video import animate_video, detect_landmarks, rig_landmarks
    if ict_facekit_path() is None or grid_path() is None or not (grid_path() / "lwbsza.mpg").exists():
        pytest.skip("SKETCHRIG_DATA holds no ICT-FaceKit or no grid/lwbsza.mpg")
    from sketchrig_nb.video import inner_lip_gap as gap

    for clip, rig, least in (("lwbsza", load_ict_facekit(ict_facekit_path()), 0.85),
                             ("lbax4n", datasets.demo_face(), 0.8)):
        video = read_video(grid_path() / f"{clip}.mpg")
        landmarks = detect_landmarks(video)
        result = animate_video(video, rig, landmarks=landmarks)
        ids = rig_landmarks(rig)                   # ICT's own ids; the demo face's found ones
        posed = np.stack([rig.deform(x)[ids] for x in result.animation.x])
        correlation = np.corrcoef(gap(posed), gap(landmarks))[0, 1]
        assert correlation >= least, f"{clip}: lip-gap correlation {correlation:.3f} on {rig}"
        if clip == "lwbsza":                       # its most closed mouth is mid-blink
            assert result.mouth_frame != result.reference_frame
