"""Tests of animation.py: the video pipeline end to end, executors, failures, files, smoothing.

The headline test renders a video of the demo face animated with known
parameter curves, tracks curves drawn on its first frame, retargets them
onto the same face and animates: every animated parameter must come back
with a correlation above 0.9 to the truth.
"""
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

from sketchrig_nb.curves import resample, stroke_along
from sketchrig_nb.datasets import demo_camera, demo_face_features
from sketchrig_nb.surface import Surface, project_stroke
from sketchrig_nb.video import Animation, animate, marked_colors, render_video, smooth_poses, track_curves
from sketchrig_nb.video import sequence as animation_module
from sketchrig_nb.video.retargeting import RetargetedCurves, neutral_frame, reference_strokes, retarget

ANIMATED = ("jawOpen", "mouthSmile_L", "browInnerUp", "eyeBlink_L")
#: The animated shapes plus ones that could explain the same curves wrongly.
SHAPES = ANIMATED + ("mouthSmile_R", "browDown_L", "browDown_R", "eyeBlink_R", "mouthPucker", "jawLeft")
CURVES = ("upper_lip", "lower_lip", "brow_L", "brow_R", "upper_lid_L", "lower_lid_L", "upper_lid_R", "lower_lid_R")


def truth_curves(frames):
    """Smooth known parameter curves, all zero at frame 0 (the mesh's rest = the video's frame 0)."""
    t = np.arange(frames) / frames
    return {"jawOpen": 0.45 * np.sin(np.pi * t) ** 2,
            "mouthSmile_L": 0.7 * np.sin(2 * np.pi * t).clip(0) ** 1.5,
            "browInnerUp": 0.8 * np.sin(1.5 * np.pi * t) ** 2,
            "eyeBlink_L": 0.6 * np.exp(-((t - 0.6) / 0.08) ** 2)}


@pytest.fixture(scope="module")
def face(demo_rig):
    """The rig to animate, a close front camera and the feature strokes on the rest pose."""
    rig = demo_rig.subset(SHAPES)
    camera = demo_camera(360, 288).dolly(0.8)
    features = demo_face_features()
    strokes = {}
    for name in CURVES:
        strokes[name] = stroke_along(camera, rig.rest_vertices[features[name]], 24, 3)
    surface = Surface(rig.rest_vertices, rig.faces)
    references = {name: project_stroke(surface, camera, strokes[name]) for name in CURVES}
    return rig, camera, strokes, references


def poses_of(rig, curves):
    frames = len(next(iter(curves.values())))
    x = np.zeros((frames, rig.n_params))
    for name, values in curves.items():
        x[:, rig.names.index(name)] = values
    return x


def exact_targets(rig, camera, references, poses):
    """Target strokes (F, n, 2) per reference: where the reference curves project at known poses."""
    return {name: np.stack([camera.project(curve.points(rig.deform(x)))[0] for x in poses])
            for name, curve in references.items()}


# ------------------------------------------------------------- end to end
def test_video_of_the_demo_face_recovers_its_parameter_curves(face, demo_rig):
    from conftest import artifacts_dir

    rig, camera, strokes, references = face
    truth = truth_curves(48)
    poses = poses_of(demo_rig, truth)
    features = demo_face_features()
    marks = np.concatenate([features[n] for n in (*CURVES, "mouth_upper", "mouth_lower")])
    colours = marked_colors(demo_rig.rest_vertices, marks, radius=0.2)
    front = demo_rig.faces[demo_rig.rest_vertices[demo_rig.faces].mean(axis=1)[:, 2] > -1.0]  # the visible half
    video = render_video(demo_rig, camera, poses, colours, faces=front)
    tracks = track_curves(video, strokes)
    assert not tracks.lost.any()
    targets = retarget(tracks, reference_strokes(rig, camera, references))
    result = animate(rig, camera, references, targets, progress=False)
    assert result.x.shape == (48, len(SHAPES)) and not result.failed.any()
    report = {}
    for name, values in truth.items():
        report[name] = np.corrcoef(result.parameter(name), values)[0, 1]
    print("correlation with the known parameter curves:", {k: round(v, 3) for k, v in report.items()})
    for name, correlation in report.items():
        assert correlation > 0.9, (f"{name} recovered from the tracked video with correlation {correlation:.3f}; "
                                   "the test asks for well above 0.9")
    # The shapes that were not animated stay (nearly) still.
    others = {n: float(np.abs(result.parameter(n)).max()) for n in SHAPES if n not in ANIMATED}
    print("largest values of the shapes that were not animated:", {k: round(v, 3) for k, v in others.items()})
    assert max(others.values()) < 0.3, "shapes that were not animated stay small"
    import cv2

    from sketchrig_nb.video import draw_tracks
    cv2.imwrite(str(artifacts_dir() / "demo_video_tracks.png"),
                np.hstack([draw_tracks(video.frames[f], tracks, f) for f in (0, 12, 24, 29)]))


def test_exact_targets_give_back_the_poses(face):
    rig, camera, _, references = face
    poses = poses_of(rig, truth_curves(12))
    # Run to a tight tolerance: cleanup may still return a motion within its budget
    # (eyeBlink_L at 0.018 in one frame), hence 0.03 rather than 0.
    result = animate(rig, camera, references, exact_targets(rig, camera, references, poses), progress=False,
                     tol=1e-8)
    assert isinstance(result, Animation) and result.names == rig.names and result.fps == 25.0
    assert np.abs(result.x - poses).max() < 0.03
    assert result.pixel_error.max() < 0.3 and np.all(result.energy >= 0) and np.all(result.time > 0)
    assert result.messages[0] == "converged" and result.chunk_starts == (0,)
    assert np.allclose(result.frame_vertices(rig, 5), rig.deform(result.x[5]))


def test_one_reference_list_targets_sequential_and_simplex(face):
    rig, camera, _, references = face
    poses = poses_of(rig, {"jawOpen": np.linspace(0, 0.4, 5)})
    targets = exact_targets(rig, camera, references, poses)
    single = animate(rig, camera, references["lower_lip"], targets["lower_lip"], progress=False)
    assert np.abs(single.parameter("jawOpen") - poses[:, 0]).max() < 0.03
    names = ["lower_lip", "upper_lip"]
    listed = animate(rig, camera, [references[n] for n in names], [targets[n] for n in names], progress=False,
                     multi="sequential")
    assert np.abs(listed.parameter("jawOpen") - poses[:, 0]).max() < 0.05
    simplex = animate(rig, camera, references["lower_lip"], targets["lower_lip"], solver="simplex", progress=False)
    assert np.abs(simplex.parameter("jawOpen") - poses[:, 0]).max() < 0.05


def test_cleanup_does_not_make_a_staircase(face):
    """Small per-frame changes must not be returned to the previous frame's value."""
    rig, camera, _, references = face
    poses = poses_of(rig, {"browInnerUp": np.linspace(0, 0.5, 26)})
    result = animate(rig, camera, {"brow_L": references["brow_L"], "brow_R": references["brow_R"]},
                     exact_targets(rig, camera, {k: references[k] for k in ("brow_L", "brow_R")}, poses),
                     progress=False)
    steps = np.diff(result.parameter("browInnerUp"))
    assert np.all(steps[3:] > 0.01), "every frame moves; none is held back by the cleanup stage"


# ----------------------------------------------------------------- chunks
@pytest.fixture(scope="module")
def small_job(face):
    rig, camera, _, references = face
    names = ("upper_lip", "lower_lip", "brow_L")
    refs = {n: references[n] for n in names}
    rng = np.random.default_rng(7)
    truth = poses_of(rig, {"jawOpen": np.linspace(0, 0.3, 10), "browInnerUp": rng.uniform(0, 0.5, 10)})
    return rig, camera, refs, exact_targets(rig, camera, refs, truth)


def test_process_pool_equals_the_serial_run_with_the_same_chunks(small_job):
    rig, camera, refs, targets = small_job
    serial = animate(rig, camera, refs, targets, chunk_size=4, progress=False)
    assert serial.chunk_starts == (0, 4, 8)
    with ProcessPoolExecutor(max_workers=2) as pool:
        pooled = animate(rig, camera, refs, targets, chunk_size=4, executor=pool, progress=False)
    assert np.array_equal(pooled.x, serial.x), "chunked runs agree exactly, in order"
    assert np.array_equal(pooled.energy, serial.energy) and pooled.messages == serial.messages
    with ThreadPoolExecutor(max_workers=3) as pool:
        threaded = animate(rig, camera, refs, targets, chunk_size=4, executor=pool, progress=True)
    assert np.array_equal(threaded.x, serial.x)
    # Chunk boundaries restart the warm start, so the unchunked run may differ, but only slightly.
    whole = animate(rig, camera, refs, targets, progress=False)
    assert np.abs(whole.x - serial.x).max() < 0.02


def test_workers_pose_with_the_kernels_the_caller_poses_with(small_job):
    """A pool's workers forked while the numpy stand-ins were in use still pose as the caller does now.

    The compiled kernels replace the numpy ones once loaded, in each process on its own, and the two
    agree to rounding, not to the bit: without the job naming the backend, workers forked before the
    switch posed with the numpy kernels and a pooled run missed the serial one in the last bits.
    """
    from sketchrig_nb.posing import backend
    rig, camera, refs, targets = small_job
    try:
        with ProcessPoolExecutor(max_workers=2) as pool:
            backend.use("reference")
            list(pool.map(abs, range(4)))                       # the workers fork now, with the numpy kernels
            backend.use("compiled")
            serial = animate(rig, camera, refs, targets, chunk_size=4, progress=False)
            pooled = animate(rig, camera, refs, targets, chunk_size=4, executor=pool, progress=False)
            assert np.array_equal(pooled.x, serial.x) and np.array_equal(pooled.energy, serial.energy)
            backend.use("reference")
            serial = animate(rig, camera, refs, targets, chunk_size=4, progress=False)
            pooled = animate(rig, camera, refs, targets, chunk_size=4, executor=pool, progress=False)
            assert np.array_equal(pooled.x, serial.x) and np.array_equal(pooled.energy, serial.energy)
    finally:
        backend.use("compiled")


def test_shared_layouts_give_the_poses_of_posing_frame_by_frame(small_job, monkeypatch):
    """animate builds each chunk's problem layout once (its own PoseCache); the poses are those of the plain path."""
    from sketchrig_nb.posing import PoseCache, pose
    from sketchrig_nb.posing.problem import PoseProblem
    rig, camera, refs, targets = small_job
    fast = animate(rig, camera, refs, targets, progress=False)
    monkeypatch.setattr(animation_module, "PoseCache", lambda: None)
    plain = animate(rig, camera, refs, targets, progress=False)
    assert np.array_equal(fast.x, plain.x) and np.array_equal(fast.energy, plain.energy)
    assert fast.messages == plain.messages
    # ... and those of calling pose frame by frame, warm-started, anchored at rest, as animate documents
    # (on the rig over the curves' vertices, which animate poses).
    names = list(refs)
    compact, curves, _ = animation_module._compact(rig, [refs[n] for n in names], ())
    x = rig.rest.copy()
    for f in range(len(fast.x)):
        x = pose(compact, camera, curves, [targets[n][f] for n in names], x0=x, anchor=rig.rest,
                 prior=animation_module.VIDEO_PRIOR).x
        assert np.abs(x - fast.x[f]).max() <= 1e-9, f"frame {f}"
    # One cache's layout serves every problem of the same objects and start; targets stay per problem.
    curves = [refs[n] for n in names]
    cache = PoseCache()
    first = PoseProblem(rig, camera, curves, [targets[n][0] for n in names], (), rig.rest, cache=cache)
    second = PoseProblem(rig, camera, curves, [targets[n][5] for n in names], (), rig.rest, cache=cache)
    moved = PoseProblem(rig, camera, curves, [targets[n][5] for n in names], (), rig.rest + 0.1, cache=cache)
    outside = PoseProblem(rig, camera, curves, [targets[n][5] for n in names], (), rig.rest)
    assert first._layout is second._layout and moved._layout is not first._layout
    assert outside._layout is not second._layout
    assert not np.array_equal(first.target_curves[0].pixels, second.target_curves[0].pixels)
    probe = rig.rest + 0.05
    assert np.array_equal(second.residuals(probe)[0], outside.residuals(probe)[0])


def test_a_failing_frame_is_marked_and_carries_the_previous_pose(small_job, monkeypatch):
    rig, camera, refs, targets = small_job
    original = animation_module.pose

    def sometimes_broken(rig_, camera_, references, strokes, *args, **kwargs):
        if np.isclose(strokes[0][0, 0], -999.0):
            raise RuntimeError("solver blew up")
        return original(rig_, camera_, references, strokes, *args, **kwargs)

    monkeypatch.setattr(animation_module, "pose", sometimes_broken)
    broken = {k: v.copy() for k, v in targets.items()}
    broken["upper_lip"][6, 0] = -999.0
    result = animate(rig, camera, refs, broken, progress=False)
    assert result.failed.tolist() == [f == 6 for f in range(10)]
    assert "solver blew up" in result.messages[6] and np.isnan(result.energy[6])
    assert np.array_equal(result.x[6], result.x[5])
    assert not np.isnan(result.energy[7])


def test_interrupt_keeps_the_posed_frames(small_job, monkeypatch):
    rig, camera, refs, targets = small_job
    original = animation_module.pose_frame
    calls = {"n": 0}

    def interrupted(*args):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return original(*args)

    monkeypatch.setattr(animation_module, "pose_frame", interrupted)
    with pytest.warns(UserWarning, match="interrupted"):
        result = animate(rig, camera, refs, targets, progress=False)
    assert result.n_frames == 10 and result.failed.tolist() == [False] * 3 + [True] * 7
    assert result.messages[5] == "not posed: interrupted"


def test_lost_curves_are_left_out_and_frames_marked(small_job):
    rig, camera, refs, targets = small_job
    names = tuple(refs)
    strokes = np.stack([[resample(t, 16) for t in targets[n]] for n in names], axis=1)     # (F, C, 16, 2)
    lost = np.zeros((10, 3), bool)
    lost[3, 0] = True                       # one curve lost: posed from the others
    lost[5] = True                          # all lost: pose carried
    result = animate(rig, camera, refs, RetargetedCurves(strokes, names, lost, 30.0), progress=False)
    assert result.fps == 30.0
    assert result.lost.tolist() == [f in (3, 5) for f in range(10)]
    assert not result.failed.any() and "every curve lost" in result.messages[5]
    assert np.array_equal(result.x[5], result.x[4])


def test_bad_input(small_job, face):
    rig, camera, refs, targets = small_job
    with pytest.raises(TypeError, match="unknown options"):
        animate(rig, camera, refs, targets, progress=False, bogus=1)
    with pytest.raises(ValueError, match="same number of frames"):
        animate(rig, camera, refs, {**targets, "brow_L": targets["brow_L"][:5]}, progress=False)
    with pytest.raises(ValueError, match="no targets"):
        animate(rig, camera, refs, {"upper_lip": targets["upper_lip"]}, progress=False)
    with pytest.raises(ValueError, match="one target sequence per reference"):
        animate(rig, camera, list(refs.values()), [targets["upper_lip"]], progress=False)
    with pytest.raises(ValueError, match="bounds"):
        animate(rig, camera, refs, targets, x0=np.full(rig.n_params, 2.0), progress=False)
    with pytest.raises(ValueError, match="chunk_size"):
        animate(rig, camera, refs, targets, chunk_size=0, progress=False)
    with pytest.raises(ValueError):
        animate(rig, camera, refs, {k: v[..., :1] for k, v in targets.items()}, progress=False)
    with pytest.raises(TypeError):
        animate(rig, "camera", refs, targets, progress=False)
    with pytest.raises(ValueError, match="multi"):
        animate(rig, camera, refs, targets, multi="both", progress=False)


# ------------------------------------------------------ files, smoothing
def test_save_load_and_csv(small_job, tmp_path):
    rig, camera, refs, targets = small_job
    result = animate(rig, camera, refs, targets, progress=False, smoothing=1.0, chunk_size=5)
    result.save(tmp_path / "take")
    again = Animation.load(tmp_path / "take")
    for key in ("x", "energy", "pixel_error", "time", "failed", "lost", "x_raw"):
        assert np.array_equal(getattr(again, key), getattr(result, key)), key
    assert (again.names, again.fps, again.messages, again.chunk_starts, again.smoothing) == \
        (result.names, result.fps, result.messages, result.chunk_starts, result.smoothing)
    result.to_csv(tmp_path / "take.csv")
    lines = (tmp_path / "take.csv").read_text().splitlines()
    assert lines[0] == ",".join(["frame", "time_s", *rig.names]) and len(lines) == 11
    row = lines[4].split(",")
    assert row[0] == "3" and np.isclose(float(row[1]), 3 / 25)
    assert np.allclose([float(v) for v in row[2:]], result.x[3], atol=1e-8)


def test_smoothing_is_off_by_default_and_stays_in_bounds(small_job):
    rig, camera, refs, targets = small_job
    raw = animate(rig, camera, refs, targets, progress=False)
    assert raw.x_raw is None and raw.smoothing is None
    smooth = raw.smoothed(bounds=rig.bounds, method="savgol", window=5, order=2)
    assert np.array_equal(smooth.x_raw, raw.x) and smooth.smoothing["method"] == "savgol"
    assert np.all(smooth.x >= rig.bounds[:, 0]) and np.all(smooth.x <= rig.bounds[:, 1])
    rng = np.random.default_rng(1)
    noisy = np.linspace(0, 1, 50)[:, None] + rng.normal(0, 0.05, (50, 2))
    for options in ({"method": "gaussian", "sigma": 2.0}, {"method": "savgol", "window": 9, "order": 2}):
        filtered = smooth_poses(noisy, **options)
        assert np.std(np.diff(filtered, axis=0)) < 0.5 * np.std(np.diff(noisy, axis=0))
    assert smooth_poses(noisy, bounds=np.tile([0.2, 0.8], (2, 1))).min() >= 0.2
    with pytest.raises(ValueError):
        smooth_poses(noisy, method="median")
    with pytest.raises(ValueError):
        smooth_poses(noisy, sigma=0)


# -------------------------------------------------------- real data


@pytest.mark.data
def test_ict_face_opens_its_jaw_with_the_grid_speaker():
    """GRID clip -> tracked curves -> the ICT face: jawOpen follows the speaker's mouth."""
    from test_video import GRID_CURVES, mouth_opening

    from sketchrig_nb.camera import Camera
    from sketchrig_nb.datasets import grid_path, ict_facekit_path, load_ict_facekit
    from sketchrig_nb.video import LANDMARK_LAYOUTS, read_video

    if ict_facekit_path() is None or grid_path() is None:
        pytest.skip("SKETCHRIG_DATA does not point at a folder holding ict-facekit/ and grid/")
    shapes = ["jawOpen", "mouthSmile_L", "mouthSmile_R", "mouthFunnel", "mouthPucker", "mouthStretch_L",
              "mouthStretch_R", "browInnerUp_L", "browInnerUp_R", "browDown_L", "browDown_R", "browOuterUp_L",
              "browOuterUp_R", "eyeBlink_L", "eyeBlink_R"]
    rig = load_ict_facekit(ict_facekit_path(), shapes)
    landmarks = rig.landmarks
    centre = rig.rest_vertices[landmarks].mean(axis=0)
    camera = Camera.look_at(centre + [0, 0, 60.0], centre, fov=20, width=640, height=480)
    surface = Surface(rig.rest_vertices, rig.faces)
    # References: the ICT face's own 68 landmarks chained by the same layout as the video curves.
    names = [n for n in GRID_CURVES if not n.startswith("inner")]
    references = {n: project_stroke(surface, camera, camera.project(
        rig.rest_vertices[landmarks[LANDMARK_LAYOUTS["68"]["curves"][n]]])[0]) for n in names}
    video = read_video(grid_path() / "id2_vcd_swwp2s.mpg")
    tracks = track_curves(video, {n: np.array(GRID_CURVES[n]) for n in names})
    gap = np.linalg.norm(tracks["outer_lower_lip"][:, 5:11] - tracks["outer_upper_lip"][:, 5:11], axis=-1).mean(1)
    # The speaker's mouth is open on frame 0; the mesh's rest is closed. Retarget
    # from the frame that looks most like the mesh at rest (eq. 8's frame 0).
    neutral = neutral_frame(tracks)
    targets = retarget(tracks, reference_strokes(rig, camera, references), reference_frame=neutral)
    result = animate(rig, camera, references, targets, progress=False)
    jaw = result.parameter("jawOpen")
    with_gap = np.corrcoef(jaw, gap)[0, 1]
    with_image = np.corrcoef(jaw, mouth_opening(video, tracks))[0, 1]
    print(f"jawOpen vs tracked lip gap: {with_gap:.3f}; vs image mouth opening: {with_image:.3f}; "
          f"jawOpen range {jaw.min():.2f}..{jaw.max():.2f}")
    assert not result.failed.any()
    assert with_gap > 0.8, f"jawOpen follows the tracked mouth opening: correlation {with_gap:.3f} (bound 0.8)"
    assert with_image > 0.7, f"jawOpen follows the image's mouth opening: correlation {with_image:.3f} (bound 0.7)"
    assert jaw.max() - jaw.min() > 0.1, "the jaw opens and closes visibly"
    from conftest import artifacts_dir
    from PIL import Image

    from sketchrig_nb.render import snapshot
    frames = (0, 24, 33, 45, 61)
    faces = np.hstack([snapshot(result.frame_vertices(rig, f), rig.faces, camera)[80:400, 140:500] for f in frames])
    clips = np.hstack([np.array(Image.fromarray(video.rgb(f)[100:260, 90:270]).resize((360, 320))) for f in frames])
    Image.fromarray(np.vstack([faces, clips])).save(artifacts_dir() / "ict_from_grid.png")


@pytest.mark.data
@pytest.mark.parametrize("pair", [("browOuterUp_L", 0.7, "browDown_L", 0.4),    # brow raised and knitted
                                  ("browInnerUp_L", 0.5, "browDown_L", 0.5),    # AU1 + AU4
                                  ("mouthPucker", 0.45, "mouthStretch_R", 0.5)])
def test_the_video_prior_keeps_an_opposing_pair_the_drawing_asks_for(pair):
    """Two shapes the rig says oppose, both in the frame: the video prior's pose keeps both (a known pose)."""
    from conftest import _ict_rig

    from sketchrig_nb.posing import pose
    from sketchrig_nb.video import front_camera, landmark_references
    from sketchrig_nb.video.auto import CURVE_SETS, ICT_VIDEO_FIFTEEN

    rig = _ict_rig(tuple(ICT_VIDEO_FIFTEEN))
    if rig is None:
        pytest.skip("SKETCHRIG_DATA does not point at a folder holding ict-facekit/ (see README: Data)")
    camera = front_camera(rig, rig.landmarks)
    references = list(landmark_references(rig, camera, rig.landmarks, CURVE_SETS["face"]).values())
    truth = rig.rest.copy()
    first, second = rig.names.index(pair[0]), rig.names.index(pair[2])
    truth[[first, second]] = pair[1], pair[3]
    targets = [camera.project(curve.points(rig.deform(truth)))[0] for curve in references]
    found = pose(rig, camera, references, targets, prior=animation_module.VIDEO_PRIOR)
    # Each curve is judged on its own (artist.prior_weight): the brow the prior would flatten asks for both.
    assert found.pixel_error < 0.05 and np.abs(found.x - truth).max() < 0.05
