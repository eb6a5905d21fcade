"""Tests of retarget.py: eq. 8 exactly, orientation, mirroring, the reference frame, pairing errors."""
import numpy as np
import pytest

from sketchrig_nb.camera import Camera
from sketchrig_nb.curves import polyline_length, resample
from sketchrig_nb.video import TrackedCurves
from sketchrig_nb.video.retargeting import RetargetedCurves, reference_strokes, retarget


def tracks_with_changes(rng, frames=6, points=8):
    """Two tracked curves: a straight 40 px line and an arc, moved by random smooth changes."""
    line = np.c_[np.linspace(100, 140, points), np.full(points, 200.0)]
    arc = np.c_[np.linspace(100, 130, points), 150 - 10 * np.sin(np.linspace(0, np.pi, points))]
    start = np.stack([line, arc])
    changes = np.cumsum(rng.normal(0, 0.7, (frames, 2, points, 2)), axis=0)
    changes[0] = 0
    return TrackedCurves(start[None] + changes, np.ones((frames, 2, points), bool), ("line", "arc"), 30.0), changes


def test_eq8_scales_the_changes_by_the_length_ratio(rng):
    tracks, changes = tracks_with_changes(rng)
    drawn = {"line": np.array([[300.0, 50.0], [380.0, 50.0]]),           # twice as long, 3 points after resample
             "arc": np.array([[10.0, 10.0], [20.0, 5.0], [40.0, 10.0]])}
    result = retarget(tracks, drawn)
    assert isinstance(result, RetargetedCurves)
    assert result.strokes.shape == (6, 2, 8, 2) and result.names == ("line", "arc") and result.fps == 30.0
    for c, name in enumerate(("line", "arc")):
        d = resample(drawn[name], 8)
        ratio = polyline_length(d) / polyline_length(tracks.points[0, c])
        assert np.isclose(result.scale[c], ratio)
        # d'_i = d_i + c_i |C_u| / |C_v0|                      (eq. 8)
        assert np.allclose(result[name], d[None] + changes[:, c] * ratio)
    assert np.isclose(result.scale[0], 2.0)
    assert np.allclose(result["line"][0], resample(drawn["line"], 8))
    assert list(result) == ["line", "arc"] and len(result) == 2
    assert dict(result.items()).keys() == {"line", "arc"}


def test_a_curve_drawn_the_other_way_is_reversed(rng):
    tracks, changes = tracks_with_changes(rng)
    drawn = np.array([[380.0, 50.0], [300.0, 50.0]])                     # right to left
    result = retarget(tracks, {"line": drawn})
    assert result.reversed.tolist() == [True] and result.names == ("line",)
    d = resample(drawn[::-1], 8)
    assert np.allclose(result["line"], d[None] + 2.0 * changes[:, 0])


def test_mirror_negates_horizontal_changes(rng):
    tracks, changes = tracks_with_changes(rng)
    drawn = np.array([[380.0, 50.0], [300.0, 50.0]])
    mirrored = retarget(tracks, {"line": drawn}, mirror=True)
    # Mirrored, the tracked line runs right to left on the mesh view: no reversal needed.
    assert mirrored.reversed.tolist() == [False]
    expected = resample(drawn, 8)[None] + 2.0 * changes[:, 0] * [-1.0, 1.0]
    assert np.allclose(mirrored["line"], expected)


def test_gain_and_reference_frame(rng):
    tracks, changes = tracks_with_changes(rng)
    drawn = [np.array([[0.0, 0.0], [40.0, 0.0]]), np.array([[0.0, 0.0], [30.0, 0.0]])]
    r = 3
    result = retarget(tracks, drawn, reference_frame=r, gain=0.5)
    ratio = polyline_length(resample(drawn[0], 8)) / polyline_length(tracks.points[r, 0])
    assert np.allclose(result["line"][r], resample(drawn[0], 8))
    assert np.allclose(result["line"], resample(drawn[0], 8)[None] + 0.5 * ratio * (changes[:, 0] - changes[r, 0]))
    with pytest.raises(ValueError, match="reference_frame"):
        retarget(tracks, drawn, reference_frame=6)


def test_curve_frames_give_named_curves_a_reference_frame_of_their_own(rng):
    tracks, changes = tracks_with_changes(rng)
    drawn = [np.array([[0.0, 0.0], [40.0, 0.0]]), np.array([[0.0, 0.0], [30.0, 0.0]])]
    result = retarget(tracks, drawn, reference_frame=1, curve_frames={"arc": 4}, head_motion=None)
    plain = retarget(tracks, drawn, reference_frame=1, head_motion=None)
    assert np.array_equal(result["line"], plain["line"])         # the others keep reference_frame
    arc = resample(drawn[1], 8)
    ratio = polyline_length(arc) / polyline_length(tracks.points[4, 1])
    # At its own frame the arc is C_u itself; elsewhere eq. 8 from that frame.
    assert np.allclose(result["arc"][4], arc)
    assert np.allclose(result["arc"], arc[None] + ratio * (changes[:, 1] - changes[4, 1]))
    with pytest.raises(ValueError, match="not tracked"):
        retarget(tracks, drawn, curve_frames={"nose": 2})
    with pytest.raises(ValueError, match=r"curve_frames\['arc'\]"):
        retarget(tracks, drawn, curve_frames={"arc": 6})


def test_closed_mouth_frame_is_the_most_closed_mouth_blink_or_not():
    from sketchrig_nb.video import closed_mouth_frame, neutral_frame
    frames, n = 12, 16
    x = np.linspace(100, 160, n)
    gap = np.array([6, 5, 4, 5, 6, 7, 6, 5, 1, 2, 4, 6], float)      # most closed on frame 8
    upper = np.stack([np.c_[x, np.full(n, 200.0)]] * frames)
    lower = np.stack([np.c_[x, np.full(n, 200.0 + g)] for g in gap])
    lid = np.stack([np.c_[x, np.full(n, 150.0 + (4.0 if f in (7, 8, 9) else 0.0))] for f in range(frames)])
    points = np.stack([upper, lower, lid, lid], axis=1)
    tracks = TrackedCurves(points, np.ones(points.shape[:3], bool),
                           ("outer_upper_lip", "outer_lower_lip", "upper_lid_L", "upper_lid_R"), 25.0)
    assert closed_mouth_frame(tracks) == 8
    assert neutral_frame(tracks) == 2            # the eyes blink on 7-9: the eyes' rest is elsewhere


def test_lost_frames_are_passed_on(rng):
    tracks, _ = tracks_with_changes(rng)
    tracks.valid[2, 1] = False
    result = retarget(tracks, {"arc": np.array([[0.0, 0.0], [30.0, 1.0]]), "line": np.array([[0.0, 9], [9, 9]])})
    assert result.names == ("arc", "line")
    assert result.lost.shape == (6, 2) and result.lost[2].tolist() == [True, False] and result.lost.sum() == 1


def test_pairing_errors(rng):
    tracks, _ = tracks_with_changes(rng)
    with pytest.raises(ValueError, match="no tracked curve"):
        retarget(tracks, {"brow": np.zeros((2, 2)) + [[0, 0], [1, 1]]})
    with pytest.raises(ValueError, match="one drawn curve per tracked"):
        retarget(tracks, [np.array([[0.0, 0.0], [1.0, 1.0]])])
    with pytest.raises(ValueError, match="at least 2"):
        retarget(tracks, {"line": np.array([[0.0, 0.0]])})
    with pytest.raises(TypeError):
        retarget(tracks.points, [np.zeros((2, 2))])
    flat = TrackedCurves(np.zeros((3, 1, 4, 2)), np.ones((3, 1, 4), bool), ("dot",))
    with pytest.raises(ValueError, match="zero length"):
        retarget(flat, [np.array([[0.0, 0.0], [1.0, 1.0]])])


def test_reference_strokes_project_surface_curves(demo_rig):
    from sketchrig_nb.datasets import demo_camera, demo_face_features
    from sketchrig_nb.surface import Surface, project_stroke

    camera = demo_camera(360, 288)
    ids = demo_face_features()["upper_lip"]
    stroke = camera.project(demo_rig.rest_vertices[ids])[0]
    curve = project_stroke(Surface(demo_rig.rest_vertices, demo_rig.faces), camera, stroke)
    projected = reference_strokes(demo_rig, camera, curve)
    assert projected.shape == (len(curve), 2)
    # The projected anchors lie on the drawn stroke (within a pixel).
    dense = resample(stroke, 2000)
    assert np.min(np.linalg.norm(projected[:, None] - dense[None], axis=2), axis=1).max() < 1.0
    as_dict = reference_strokes(demo_rig, camera, {"lip": curve})
    assert np.allclose(as_dict["lip"], projected)
    assert np.allclose(reference_strokes(demo_rig, camera, [curve])[0], projected)
    with pytest.raises(TypeError):
        reference_strokes(demo_rig, Camera.look_at((0, 0, 50), (0, 0, 0)), [stroke])


# -------------------------------------------------------------- head motion (before eq. 8)
def similarity(angle, scale, shift):
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    return np.array([[c, -s, shift[0]], [s, c, shift[1]], [0.0, 0.0, 1.0]])


def moved_by(matrix, points):
    return points @ matrix[:2, :2].T + matrix[:2, 2]


def head_moving_tracks(rng, frames=8, expression=None):
    """A lip curve and stable points on a head that rolls, scales and drifts; the lip also opens by ``expression``."""
    lip = np.c_[np.linspace(150, 190, 9), np.full(9, 215.0)]
    stable = np.array([[157, 158], [158, 189], [123, 161], [142, 163], [169, 162], [188, 158.0]])
    matrices = [similarity(0.04 * np.sin(f), 1 + 0.02 * f, (3.0 * f, -1.5 * f)) for f in range(frames)]
    offsets = np.zeros((frames, 9, 2)) if expression is None else expression
    points = np.stack([moved_by(m, lip + offsets[f]) for f, m in enumerate(matrices)])[:, None]
    stable_points = np.stack([moved_by(m, stable) for m in matrices])
    tracks = TrackedCurves(points, np.ones(points.shape[:3], bool), ("lip",), 25.0, stable=stable_points)
    return tracks, np.stack(matrices)


def test_fit_head_motion_recovers_a_similarity_and_ignores_one_bad_point(rng):
    from sketchrig_nb.video import fit_head_motion, remove_head_motion
    tracks, matrices = head_moving_tracks(rng)
    fitted = fit_head_motion(tracks.stable)
    assert np.allclose(fitted, matrices, atol=1e-9)
    stable = tracks.stable.copy()
    stable[3, 2] += 8.0                                   # one point slides 8 px in frame 3
    robust = fit_head_motion(stable, model="similarity")
    assert np.allclose(robust[3], matrices[3], atol=1e-6)
    back = remove_head_motion(tracks.points, fitted)
    assert np.allclose(back, tracks.points[0][None], atol=1e-9)
    # Affine and homography contain the similarity, so they recover it too.
    for model in ("affine", "homography"):
        again = remove_head_motion(tracks.points, fit_head_motion(tracks.stable, model=model))
        assert np.abs(again - tracks.points[0][None]).max() < 1e-3          # OpenCV's homography is float32-ish


def test_retarget_removes_head_motion_by_default_and_keeps_expression(rng):
    opening = np.zeros((8, 9, 2))
    opening[:, :, 1] = np.linspace(0, 4, 8)[:, None] * np.sin(np.linspace(0, np.pi, 9))[None]
    tracks, _ = head_moving_tracks(rng, expression=opening)
    drawn = {"lip": np.c_[np.linspace(0, 40, 9), np.zeros(9)]}   # same length: eq. 8's ratio is 1
    clean = retarget(tracks, drawn)
    assert np.allclose(clean["lip"] - clean["lip"][0], opening, atol=1e-9)
    raw = retarget(tracks, drawn, head_motion=None)
    assert np.abs(raw["lip"] - raw["lip"][0] - opening).max() > 10       # the head's drift became "lip motion"
    # Without stable points "auto" is the raw eq. 8; asking for a model then is an error.
    bare = TrackedCurves(tracks.points, tracks.valid, tracks.names)
    assert np.allclose(retarget(bare, drawn).strokes, raw.strokes)
    with pytest.raises(ValueError, match="stable points"):
        retarget(bare, drawn, head_motion="similarity")
    with pytest.raises(ValueError, match="head_motion"):
        retarget(tracks, drawn, head_motion="projective")


def test_fit_head_motion_bad_input():
    from sketchrig_nb.video import fit_head_motion
    with pytest.raises(ValueError, match="model"):
        fit_head_motion(np.zeros((3, 4, 2)), model="rigid3d")
    with pytest.raises(ValueError, match=r"\(F, k, 2\)"):
        fit_head_motion(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="needs 4 stable points"):
        fit_head_motion(np.zeros((3, 3, 2)), model="homography")


def test_perspective_head_motion_removes_a_turning_nodding_head_exactly():
    """Points fixed on a rigid 3-D head that turns and nods, seen in perspective: a similarity leaves
    pixels of motion, the PnP head pose removes it to within numerical precision."""
    from sketchrig_nb.video import STABLE_LANDMARKS_68
    from sketchrig_nb.video.head_motion import fit_head_pose, remove_head_motion_perspective

    rng = np.random.default_rng(5)
    model = np.c_[rng.uniform(-6, 6, 68), rng.uniform(-8, 6, 68), rng.uniform(-2, 3, 68)]   # a face-sized body, cm
    lip = [48, 49, 50, 51, 52, 53, 54]
    model[lip, 2] = 2.5                                # the lip curve at one depth: lifting it is then exact
    focal, size = 900.0, (640, 480)
    matrix = np.array([[focal, 0, 320], [0, focal, 240], [0, 0, 1.0]])
    import cv2
    frames = 6
    pixels = np.empty((frames, 68, 2))
    for f in range(frames):
        rvec = np.radians([6 * np.sin(f), 8 * np.cos(f) - 8, 2 * f])          # nod, turn, roll (degrees)
        tvec = np.array([0.5 * f, -0.3 * f, 60.0 + f])
        opencv_model = model * [1.0, -1.0, -1.0]
        projected, _ = cv2.projectPoints(opencv_model, rvec, tvec, matrix, None)
        pixels[f] = projected.reshape(-1, 2) + 0.5
    stable = pixels[:, list(STABLE_LANDMARKS_68)]
    rotations, translations, fitted = fit_head_pose(stable, model[list(STABLE_LANDMARKS_68)], size, focal)
    true_rotation = cv2.Rodrigues(np.radians([6 * np.sin(3), 8 * np.cos(3) - 8, 6]))[0]
    assert np.allclose(rotations[3], true_rotation, atol=1e-6)
    points = pixels[:, None, lip]                                              # one curve, fixed on the head
    still = remove_head_motion_perspective(points, [model[lip]], rotations, translations, fitted)
    motion = np.abs(points - points[0]).max()
    residual = np.abs(still - points[0]).max()
    assert motion > 20 and residual < 1e-4, (motion, residual)
    similarity = retarget(TrackedCurves(points, np.ones(points.shape[:3], bool), ("lip",), stable=stable),
                          {"lip": points[0, 0]})
    assert np.abs(similarity["lip"] - similarity["lip"][0]).max() > residual


def test_perspective_head_motion_lifts_each_point_at_its_own_depth():
    """A lip curve whose corners lie 1.5 cm behind its middle, on a turning head: lifted point by point
    (depths along the curve's 3-D points) it stays still; at the curve's mean depth it would move."""
    import cv2

    from sketchrig_nb.video import STABLE_LANDMARKS_68
    from sketchrig_nb.video.head_motion import fit_head_pose, remove_head_motion_perspective

    rng = np.random.default_rng(6)
    model = np.c_[rng.uniform(-6, 6, 68), rng.uniform(-8, 6, 68), rng.uniform(-2, 3, 68)]
    lip = [48, 49, 50, 51, 52, 53, 54]
    model[lip] = np.c_[np.linspace(-2.5, 2.5, 7), np.full(7, -4.0), 3.0 - 1.5 * np.linspace(-1, 1, 7) ** 2]
    focal, matrix = 900.0, np.array([[900.0, 0, 320], [0, 900.0, 240], [0, 0, 1.0]])
    frames = 5
    pixels = np.empty((frames, 68, 2))
    for f in range(frames):
        projected, _ = cv2.projectPoints(model * [1.0, -1.0, -1.0], np.radians([3.0 * f, 6.0 * f, 0.0]),
                                         np.array([0.0, 0.0, 60.0]), matrix, None)
        pixels[f] = projected.reshape(-1, 2) + 0.5
    stable = pixels[:, list(STABLE_LANDMARKS_68)]
    rotations, translations, fitted = fit_head_pose(stable, model[list(STABLE_LANDMARKS_68)], (640, 480), focal)
    points = pixels[:, None, lip]                            # the tracked points are the lip's own landmarks
    still = remove_head_motion_perspective(points, [model[lip]], rotations, translations, fitted)
    flat = model[lip].copy()
    flat[:, 2] = flat[:, 2].mean()                           # one depth for the whole curve, as before
    rough = remove_head_motion_perspective(points, [flat], rotations, translations, fitted)
    assert np.abs(still - points[0]).max() < 1e-3 < 0.5 < np.abs(rough - points[0]).max()
