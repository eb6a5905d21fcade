"""A face mesh's 68 landmark vertices found by the detector on renders (video.mesh_landmarks)."""
import numpy as np
import pytest

from sketchrig_nb import datasets
from sketchrig_nb._validation import InputError


def needs_detector():
    from sketchrig_nb.video import detector_available
    if not detector_available():
        pytest.skip('the face-landmark detector is not installed (pip install -e ".[video]")')


@pytest.fixture(scope="module")
def demo_found(demo_rig):
    needs_detector()
    from sketchrig_nb.video import find_landmarks
    return find_landmarks(demo_rig.rest_vertices, demo_rig.faces)


def test_the_demo_faces_landmarks_are_found_in_the_faces_own_layout(demo_rig, demo_found):
    v = demo_rig.rest_vertices[demo_found.ids]
    assert demo_found.ids.shape == (68,) and demo_found.views >= 7
    # Image left is the face's right (+x is its left): dlib numbers the jaw from image left.
    assert v[0, 0] < v[8, 0] < v[16, 0]
    assert v[36, 0] < v[39, 0] < v[42, 0] < v[45, 0]
    # Top to bottom: brows, eyes, nose tip, mouth, chin.
    assert v[19, 1] > v[37, 1] > v[30, 1] > v[51, 1] > v[57, 1] > v[8, 1]
    # The nose tip stands out of the face.
    assert v[30, 2] > v[[36, 45, 48, 54], 2].max()


def test_a_closed_mouths_inner_lips_take_their_own_side_of_the_slit(demo_rig, demo_found):
    ids = demo_found.ids
    x = np.zeros(demo_rig.n_params)
    x[demo_rig.names.index("jawOpen")] = 1.0
    moved = np.linalg.norm(demo_rig.deform(x)[ids] - demo_rig.rest_vertices[ids], axis=1)
    # The jaw carries the lower lip and not the upper: the gap of the inner lips opens.
    assert moved[[65, 66, 67]].min() > 4 * moved[[61, 62, 63]].max()


@pytest.mark.data
def test_landmarks_found_on_ict_lie_near_icts_own(ict_landmarks):
    needs_detector()
    from sketchrig_nb.datasets import ict_facekit_path, load_ict_facekit
    from sketchrig_nb.video import find_landmarks
    rig = load_ict_facekit(ict_facekit_path(), ["jawOpen"])
    found = find_landmarks(rig.rest_vertices, rig.faces)
    mm = 10 * np.linalg.norm(rig.rest_vertices[found.ids] - rig.rest_vertices[ict_landmarks], axis=1)
    # ICT is in centimetres. The 51 inner-face points (brows, eyes, nose, mouth): 2.5 mm median here.
    assert np.median(mm[17:]) <= 3.0, np.round(mm, 1)
    # The lips alone (1.6 mm); the nose, eyes and lips at most (7.8 mm, a nostril). The brows lie
    # lower than ICT's (6 mm median): on a face with no brow hair the detector reads the brow ridge.
    assert np.median(mm[48:]) <= 2.5 and mm[27:].max() <= 9.0, np.round(mm, 1)


def test_a_mesh_that_is_not_a_face_is_refused_in_a_sentence():
    needs_detector()
    import trimesh

    from sketchrig_nb.video import find_landmarks
    ball = trimesh.creation.icosphere(subdivisions=3, radius=10.0)
    with pytest.raises(InputError, match="found no face on this mesh"):
        find_landmarks(ball.vertices, ball.faces)
    with pytest.raises(InputError, match=r"vertices must be \(V, 3\)"):
        find_landmarks(np.zeros((4, 2)), ball.faces)


def test_animate_video_finds_the_landmarks_of_a_rig_without_them(demo_rig, demo_found):
    from sketchrig_nb.video.auto import rig_landmarks
    rig = demo_rig.subset(datasets.DEMO_FIFTEEN)
    assert getattr(rig, "landmarks", None) is None
    assert np.array_equal(rig_landmarks(rig), demo_found.ids)


def test_saved_rigs_and_subsets_keep_their_landmarks(tmp_path, demo_rig, demo_found):
    from sketchrig_nb.io import FileFormatError, load_rig, save_rig
    rig = demo_rig.subset(datasets.DEMO_FIFTEEN)
    rig.landmarks = demo_found.ids
    assert np.array_equal(rig.subset(["jawOpen"]).landmarks, demo_found.ids)
    save_rig(tmp_path / "rig", rig)
    assert np.array_equal(load_rig(tmp_path / "rig").landmarks, demo_found.ids)
    rig.landmarks = np.full(68, rig.n_vertices)         # one past the last vertex
    save_rig(tmp_path / "bad", rig)
    with pytest.raises(FileFormatError, match="landmarks must be 68 vertex ids"):
        load_rig(tmp_path / "bad")


def test_correctives_that_push_the_lips_through_each_other_are_found(demo_rig, demo_found):
    from sketchrig_nb.video import lip_crossing_shapes
    crossing = [demo_rig.names[k] for k in lip_crossing_shapes(demo_rig, demo_found.ids)]
    # ARKit's mouthClose closes the lips over an open jaw: alone it pushes them through each other.
    assert "mouthClose" in crossing and "jawOpen" not in crossing and "mouthFunnel" not in crossing
    with pytest.raises(InputError, match="68 vertex ids"):
        lip_crossing_shapes(demo_rig, demo_found.ids[:10])
    # At its upper bound alone, mouthClose takes the inner upper lip below the lower.
    ids = demo_found.ids
    x = np.zeros(demo_rig.n_params)
    x[demo_rig.names.index("mouthClose")] = 1.0
    posed = demo_rig.deform(x)
    across = demo_rig.rest_vertices[ids[51]] - demo_rig.rest_vertices[ids[57]]
    gaps = (posed[ids[[61, 62, 63]]] - posed[ids[[67, 66, 65]]]) @ (across / np.linalg.norm(across))
    assert gaps.min() < -0.1 * np.linalg.norm(across)


@pytest.mark.data
def test_the_command_line_refuses_a_rig_that_is_not_a_face_in_a_sentence(tmp_path, capsys):
    needs_detector()
    import trimesh

    from sketchrig_nb.cli import main
    from sketchrig_nb.datasets import grid_path
    from sketchrig_nb.gltf import export_glb
    from sketchrig_nb.rigs import BlendShapeRig
    if grid_path() is None or not (grid_path() / "bbaf2n.mpg").exists():
        pytest.skip("SKETCHRIG_DATA holds no grid/bbaf2n.mpg")
    ball = trimesh.creation.icosphere(subdivisions=3, radius=10.0)
    export_glb(tmp_path / "ball.glb", BlendShapeRig(ball.vertices, 0.5 * ball.vertices[None], ball.faces, ["grow"]))
    code = main(["animate", str(grid_path() / "bbaf2n.mpg"), "--rig", str(tmp_path / "ball.glb"),
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "found no face on this mesh" in err, err
    assert err.strip().count("\n") == 0 and "Traceback" not in err


def test_the_skin_is_the_pieces_that_hold_most_picks():
    """An eyeball-like piece that a few picks fall on is not skin; a skin cut in two large pieces stays whole."""
    from sketchrig_nb.video.mesh_landmarks import _skin
    vertices = np.random.default_rng(0).normal(size=(12, 3))
    faces = np.array([[0, 1, 2], [1, 2, 3], [4, 5, 6], [5, 6, 7], [8, 9, 10], [9, 10, 11]])   # three pieces
    picks = [np.array([0, 1, 2, 3] * 8 + [4, 5, 6, 7] * 7 + [8, 9]), np.array([0, 4, 8] * 2)]
    skin = _skin(vertices, faces, picks)
    assert skin.tolist() == [True] * 8 + [False] * 4
