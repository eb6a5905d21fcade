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
