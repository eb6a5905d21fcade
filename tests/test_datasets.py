"""datasets: the generated demo face, the OBJ reader, the ICT-FaceKit loader, data paths."""
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sketchrig_nb import datasets
from sketchrig_nb.datasets import facegen
from sketchrig_nb.rigs.blendshape import BlendShapeRig

REQUIRED = ("jawOpen", "eyeBlink_L", "eyeBlink_R", "browInnerUp", "browOuterUp_L", "browOuterUp_R",
            "browDown_L", "browDown_R", "mouthSmile_L", "mouthSmile_R", "mouthFrown_L", "mouthFrown_R",
            "mouthPucker", "mouthFunnel", "cheekPuff")


# ----------------------------------------------------------------- helpers
@pytest.fixture(scope="module")
def rig():
    return datasets.demo_face()


@pytest.fixture(scope="module")
def features():
    return datasets.demo_face_features()


@pytest.fixture(scope="module")
def anatomy():
    return datasets.demo_face_anatomy()


def shape(rig, name, weight=1.0):
    """The posed mesh in float64 (rig.deform's full-mesh path rounds to float32)."""
    return rig.rest_vertices + weight * rig.deltas[rig.names.index(name)]


def delta(rig, name):
    return rig.deltas[rig.names.index(name)]


def part(anatomy, name):
    return np.arange(*anatomy["parts"][name])


def part_faces(rig, anatomy, name):
    start, stop = anatomy["parts"][name]
    inside = np.all((rig.faces >= start) & (rig.faces < stop), axis=1)
    return rig.faces[inside]


def first_hit(vertices, faces, origin, direction):
    """Index of the first triangle hit by a ray (Moller-Trumbore), or -1."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - a
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    eps = 1e-9  # rays aimed at a vertex must not slip between its triangles
    hit = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps) & (t > 1e-9)
    if not hit.any():
        return -1
    return int(np.flatnonzero(hit)[np.argmin(t[hit])])


def mirror_map(points, features):
    """For each vertex, the index of its mirror image in x (asserting one exists).

    The two lips' copies of the mouth line coincide, so those are paired by
    sheet: the mirror of the i-th upper-lip vertex is the upper lip's
    (n-1-i)-th.
    """
    mirrored = points * np.array([-1.0, 1.0, 1.0])
    distance, index = cKDTree(points).query(mirrored)
    assert distance.max() < 1e-9
    for key in ("mouth_upper", "mouth_lower"):
        ids = features[key]
        index[ids] = ids[::-1]
    return index


# ------------------------------------------------------------- demo face
def test_demo_face_is_deterministic_cached_and_read_only(rig):
    again = facegen.build_demo_face()
    np.testing.assert_array_equal(again.vertices, rig.rest_vertices)
    np.testing.assert_array_equal(again.faces, rig.faces)
    np.testing.assert_array_equal(again.deltas, rig.deltas)
    assert datasets.demo_face() is rig
    for array in (rig.rest_vertices, rig.deltas, rig.faces):
        with pytest.raises(ValueError):
            array[0] = 0
    # Callers get copies of the features, so editing them cannot corrupt the cache.
    x = np.zeros(rig.n_params)
    x[rig.names.index("jawOpen")] = 1.0
    np.testing.assert_allclose(rig.deform(x), shape(rig, "jawOpen"), atol=1e-5)
    datasets.demo_face_features()["mouth_upper"][:] = 0
    assert datasets.demo_face_features()["mouth_upper"][0] != datasets.demo_face_features()["mouth_upper"][1]


def test_demo_face_size_shapes_and_bounds(rig):
    assert isinstance(rig, BlendShapeRig)
    assert 10_000 <= rig.n_vertices <= 30_000
    assert set(REQUIRED) <= set(rig.names)
    np.testing.assert_array_equal(rig.bounds, np.tile([0.0, 1.0], (rig.n_params, 1)))
    reach = np.linalg.norm(rig.deltas, axis=2).max(axis=1)
    for name, cm in zip(rig.names, reach):
        assert 0.15 < cm < 2.0, f"{name} moves at most {cm:.3f} cm"


def test_demo_face_units_and_orientation(rig, features, anatomy):
    v = rig.rest_vertices
    skin = v[part(anatomy, "skin")]
    width = skin[:, 0].max() - skin[:, 0].min()
    assert 14.0 < width < 19.0                       # about ICT's centimetres
    tip = v[features["nose_tip"][0]]
    assert tip[2] == pytest.approx(skin[:, 2].max())  # the face looks down +z
    assert abs(tip[0]) < 1e-12 and abs(tip[1]) < 3.0  # face centre near the origin
    assert anatomy["eye_center_L"][0] > 0 > anatomy["eye_center_R"][0]  # character's left = +x
    assert v[features["brow_L"]][:, 1].min() > v[features["eye_front_L"][0], 1] > v[features["mouth_upper"], 1].max()


def test_faces_are_valid_and_well_shaped(rig):
    tri = rig.rest_vertices[rig.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    assert area.min() > 1e-6
    assert len(np.unique(np.sort(rig.faces, axis=1), axis=0)) == len(rig.faces)
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    aspect = edges.max(axis=1) / edges.min(axis=1)
    assert np.percentile(aspect, 99) < 6.0
    assert np.all(np.isin(np.arange(rig.n_vertices), rig.faces))  # no stray vertices


@pytest.mark.parametrize("name", ["skin", "eyeball_L", "eyeball_R"])
def test_closed_parts_are_watertight_and_wound_outward(rig, anatomy, name):
    faces = part_faces(rig, anatomy, name)
    start, stop = anatomy["parts"][name]
    assert np.isin(rig.faces, np.arange(start, stop)).sum(axis=1).max() == 3  # no face straddles parts
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    # Each directed edge once, and its reverse once: closed, manifold, consistently wound.
    keys = directed[:, 0] * rig.n_vertices + directed[:, 1]
    reverse = directed[:, 1] * rig.n_vertices + directed[:, 0]
    assert len(np.unique(keys)) == len(keys)
    assert np.all(np.isin(reverse, keys))
    tri = rig.rest_vertices[faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    assert volume > 0  # counter-clockwise from outside
    if name == "skin":
        assert 2500 < volume < 6000  # cm^3: a head and neck


@pytest.mark.parametrize("name", ["upper_lid_L", "lower_lid_L", "upper_lid_R", "lower_lid_R"])
def test_eyelids_face_away_from_the_eye(rig, anatomy, name):
    faces = part_faces(rig, anatomy, name)
    center = anatomy["eye_center_" + name[-1]]
    tri = rig.rest_vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    outward = tri.mean(axis=1) - center
    radius = np.linalg.norm(outward, axis=1)
    outer = radius > anatomy["lid_radius"] + 0.09  # the outer sheet
    assert outer.sum() > 100
    assert np.mean(np.einsum("ij,ij->i", normal[outer], outward[outer]) > 0) > 0.99


def test_lips_are_separate_sheets_that_part_when_the_jaw_opens(rig, features, anatomy):
    upper, lower = features["mouth_upper"], features["mouth_lower"]
    assert len(upper) == len(lower) >= 15
    assert upper[0] == lower[0] and upper[-1] == lower[-1]  # shared corners
    assert not set(upper[1:-1]) & set(lower[1:-1])
    v = rig.rest_vertices
    np.testing.assert_allclose(v[upper], v[lower], atol=1e-12)  # closed at rest
    # No triangle uses both an upper-lip and a lower-lip vertex of the mouth line.
    in_upper = np.isin(rig.faces, upper[1:-1]).any(axis=1)
    in_lower = np.isin(rig.faces, lower[1:-1]).any(axis=1)
    assert not np.any(in_upper & in_lower & ~np.isin(rig.faces, np.arange(*anatomy["mouth_cavity"])).any(axis=1))
    opened = shape(rig, "jawOpen")
    gap = np.linalg.norm(opened[upper] - opened[lower], axis=1)
    assert gap[len(gap) // 2] > 1.0
    assert gap[0] == gap[-1] == 0.0


def test_jaw_open_rotates_about_the_hinge(rig, features, anatomy):
    point, axis = anatomy["jaw_hinge_point"], anatomy["jaw_hinge_axis"]
    rest = rig.rest_vertices
    opened = shape(rig, "jawOpen")
    moved = np.linalg.norm(opened - rest, axis=1) > 1e-9
    assert moved.sum() > 1000

    def axis_distance(p):
        rel = p - point
        return np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)

    np.testing.assert_allclose(axis_distance(opened[moved]), axis_distance(rest[moved]), rtol=1e-9)
    np.testing.assert_allclose((opened - rest)[moved] @ axis, 0.0, atol=1e-12)  # no sliding along it
    chin = features["chin"][0]
    assert 1.2 < np.linalg.norm(opened[chin] - rest[chin]) < 1.8
    assert opened[chin, 1] < rest[chin, 1] and opened[chin, 2] < rest[chin, 2]  # down and back
    # A smooth falloff: the upper face stays, the cheeks follow part of the way.
    for key in ("brow_L", "nose_bridge", "upper_lid_L", "eye_front_L"):
        np.testing.assert_array_equal(opened[features[key]], rest[features[key]])
    corner_x = rest[features["mouth_corner_L"][0], 0]
    for key in ("upper_lip", "mouth_upper"):
        middle = features[key][np.abs(rest[features[key], 0]) < 0.6 * corner_x]
        np.testing.assert_array_equal(opened[middle], rest[middle])
    assert np.all(moved[features["lower_lip"][1:-1]])
    # Near the corners both lips follow part of the way: the mouth opens as a lens.
    corner = features["mouth_corner_L"][0]
    assert 0.2 < np.linalg.norm(opened[corner] - rest[corner]) < 1.0


@pytest.mark.parametrize("side", ["L", "R"])
def test_blink_rotates_the_lids_about_the_eye_and_closes_it(rig, features, anatomy, side):
    center = anatomy["eye_center_" + side]
    rest = rig.rest_vertices
    closed = shape(rig, "eyeBlink_" + side)
    for lid in ("upper_lid_", "lower_lid_"):
        ids = part(anatomy, lid + side)
        np.testing.assert_allclose(np.linalg.norm(closed[ids] - center, axis=1),
                                   np.linalg.norm(rest[ids] - center, axis=1), rtol=1e-12)
    moved = np.flatnonzero(np.linalg.norm(closed - rest, axis=1) > 1e-12)
    lids = np.concatenate([part(anatomy, "upper_lid_" + side), part(anatomy, "lower_lid_" + side)])
    assert np.all(np.isin(moved, lids))
    # The margins meet: the upper lid line comes down to the lower one.
    upper, lower = closed[features["upper_lid_" + side]], closed[features["lower_lid_" + side]]
    middle = len(upper) // 2
    assert abs(upper[middle, 1] - lower[middle, 1]) < 0.15
    assert rest[features["upper_lid_" + side]][middle, 1] - upper[middle, 1] > 0.6


@pytest.mark.parametrize("side", ["L", "R"])
def test_closed_lids_hide_the_eyeball_from_the_front(rig, features, anatomy, side):
    camera = datasets.demo_camera()
    pole = features["eye_front_" + side][0]
    lids = np.concatenate([part(anatomy, "upper_lid_" + side), part(anatomy, "lower_lid_" + side)])
    for weight, covered in ((0.0, False), (1.0, True)):
        vertices = shape(rig, "eyeBlink_" + side, weight)
        direction = vertices[pole] - camera.position
        direction /= np.linalg.norm(direction)
        face = first_hit(vertices, rig.faces, camera.position, direction)
        assert face >= 0
        assert np.all(np.isin(rig.faces[face], lids)) == covered
        if not covered:
            assert pole in rig.faces[face]  # at rest the camera sees the front pole


def test_lids_never_enter_the_eyeball(rig, anatomy):
    """Not at any weight: linear blending turns rotations into chords, which the lid radius allows for.

    (Contradictory pairs such as eyeBlink with eyeWide, both pulling the same
    lid opposite ways, may dip in; they are not tested.)
    """
    eye_max = max(np.linalg.norm(rig.rest_vertices[part(anatomy, "eyeball_" + s)] - anatomy["eye_center_" + s],
                                 axis=1).max() for s in "LR")
    assert eye_max < anatomy["lid_radius"]
    combos = [{"eyeBlink_L": 1}, {"eyeBlink_L": 1, "eyeSquint_L": 1}, {"eyeWide_L": 1},
              {"eyeSquint_L": 1}, {"eyeWide_L": 1, "eyeSquint_L": 1}]
    ids = np.concatenate([part(anatomy, "upper_lid_L"), part(anatomy, "lower_lid_L")])
    for combo in combos:
        for t in np.linspace(0.0, 1.0, 11):
            x = np.zeros(rig.n_params)
            for name, value in combo.items():
                x[rig.names.index(name)] = value * t
            radius = np.linalg.norm(rig.deform(x, ids) - anatomy["eye_center_L"], axis=1)  # float64 subset
            assert radius.min() > eye_max, (combo, t)


@pytest.mark.parametrize("name, feature", [("browInnerUp", "brow_L"), ("browInnerUp", "brow_R"),
                                           ("browOuterUp_L", "brow_L"), ("browOuterUp_R", "brow_R"),
                                           ("browDown_L", "brow_L"), ("browDown_R", "brow_R")])
def test_brow_shapes_move_the_brow_and_leave_the_mouth_and_eyes(rig, features, anatomy, name, feature):
    d = delta(rig, name)
    brow = d[features[feature]]
    assert np.linalg.norm(brow, axis=1).max() > 0.35
    sign = -1.0 if "Down" in name else 1.0
    assert (sign * brow[:, 1]).max() > 0.3
    for key in ("mouth_upper", "mouth_lower", "upper_lip", "lower_lip", "chin", "eye_front_L", "upper_lid_L"):
        np.testing.assert_array_equal(d[features[key]], 0.0)
    if name.endswith(("_L", "_R")):
        other = "brow_R" if name.endswith("_L") else "brow_L"
        assert np.linalg.norm(d[features[other]], axis=1).max() < 0.05


@pytest.mark.parametrize("name", ["mouthSmile", "mouthFrown"])
def test_corner_shapes_move_their_own_corner(rig, features, name):
    for side, other in (("L", "R"), ("R", "L")):
        d = delta(rig, f"{name}_{side}")
        own = np.linalg.norm(d[features["mouth_corner_" + side][0]])
        far = np.linalg.norm(d[features["mouth_corner_" + other][0]])
        assert 0.4 < own < 0.8 and far < 0.1 * own
        up = d[features["mouth_corner_" + side][0], 1]
        assert (up > 0.3) if name == "mouthSmile" else (up < -0.3)
        for key in ("brow_L", "brow_R", "upper_lid_L", "eye_front_R"):
            np.testing.assert_array_equal(d[features[key]], 0.0)


def test_left_and_right_shapes_are_mirror_images(rig, features):
    rest = rig.rest_vertices
    mirror = mirror_map(rest, features)
    flip = np.array([-1.0, 1.0, 1.0])
    for name in rig.names:
        if name.endswith("_L"):
            left, right = delta(rig, name), delta(rig, name[:-2] + "_R")
            np.testing.assert_allclose(right, left[mirror] * flip, atol=1e-9, err_msg=name)
        elif name in ("jawOpen", "browInnerUp", "mouthPucker", "mouthFunnel", "cheekPuff", "mouthClose"):
            d = delta(rig, name)
            np.testing.assert_allclose(d, d[mirror] * flip, atol=1e-9, err_msg=name)


def test_mouth_shapes_stay_on_the_lower_face(rig, features, anatomy):
    eyes = np.concatenate([part(anatomy, p) for p in anatomy["parts"] if p != "skin"])
    for name in ("jawOpen", "mouthSmile_L", "mouthFrown_R", "mouthPucker", "mouthFunnel", "cheekPuff",
                 "mouthLeft", "mouthClose", "jawLeft"):
        d = delta(rig, name)
        np.testing.assert_array_equal(d[eyes], 0.0, err_msg=name)
        np.testing.assert_array_equal(d[features["brow_L"]], 0.0, err_msg=name)
    pucker = delta(rig, "mouthPucker")
    corner = features["mouth_corner_L"][0]
    assert pucker[corner, 0] < -0.2 and pucker[features["upper_lip"], 2].max() > 0.4  # narrower, forward
    funnel = shape(rig, "mouthFunnel")
    middle = len(features["mouth_upper"]) // 2
    assert funnel[features["mouth_upper"][middle], 1] - funnel[features["mouth_lower"][middle], 1] > 0.3
    puff = delta(rig, "cheekPuff")
    assert np.linalg.norm(puff, axis=1).max() > 0.4
    np.testing.assert_array_equal(puff[features["nose_tip"]], 0.0)


def test_features_are_valid_polylines(rig, features):
    expected = {"mouth_upper", "mouth_lower", "upper_lip", "lower_lip", "mouth_corner_L", "mouth_corner_R",
                "brow_L", "brow_R", "upper_lid_L", "upper_lid_R", "lower_lid_L", "lower_lid_R",
                "eye_front_L", "eye_front_R", "cheek_L", "cheek_R", "nose_bridge", "nose_tip", "chin"}
    assert expected <= set(features)
    v = rig.rest_vertices
    for key, ids in features.items():
        assert ids.dtype == np.int64 and ids.ndim == 1 and len(ids) >= 1
        assert ids.min() >= 0 and ids.max() < rig.n_vertices
        if len(ids) > 1:
            assert len(np.unique(ids)) == len(ids), key
            steps = np.linalg.norm(np.diff(v[ids], axis=0), axis=1)
            assert steps.max() < 0.8, key  # consecutive points are neighbours, not jumps
            if key != "nose_bridge":
                assert np.all(np.diff(v[ids, 0]) > -0.05), key  # ordered by x (grid columns lean a little)
                assert v[ids[-1], 0] - v[ids[0], 0] > 1.0, key
    assert np.all(np.diff(v[features["nose_bridge"], 1]) < 0)  # top to bottom
    for side in "LR":
        assert v[features["brow_" + side]].shape[0] >= 10
    line = v[features["mouth_upper"]]
    for key, sign in (("upper_lip", 1.0), ("lower_lip", -1.0)):
        border = v[features[key][1:-1]]
        height = sign * (border[:, 1] - np.interp(border[:, 0], line[:, 0], line[:, 1]))
        assert height.min() > 0 and height.max() > 0.5, key


def test_demo_camera_frames_the_face(rig, features):
    camera = datasets.demo_camera(640, 480)
    assert (camera.width, camera.height) == (640, 480)
    v = rig.rest_vertices
    for key in ("brow_L", "brow_R", "mouth_upper", "chin", "upper_lid_L", "cheek_R"):
        pixels, depth = camera.project(v[features[key]])
        assert np.all(depth > 0)
        assert np.all((pixels > 20) & (pixels < [620, 460])), key
    span = camera.project(v[np.concatenate([features["brow_L"], features["chin"]])])[0][:, 1]
    assert span.max() - span.min() > 200  # the face is large in the view
    small = datasets.demo_camera(320, 240)
    assert (small.width, small.height) == (320, 240)


def test_sketching_along_a_feature_stays_on_the_feature(rig, features):
    """The features are meant for scripting strokes: project, then pick back onto the mesh."""
    camera = datasets.demo_camera()
    ids = features["upper_lid_L"]
    pixels, _ = camera.project(rig.rest_vertices[ids])
    origins, directions = camera.rays(pixels[len(ids) // 2][None])
    face = first_hit(rig.rest_vertices, rig.faces, origins[0], directions[0])
    hit_ids = rig.faces[face]
    assert np.isin(hit_ids, np.arange(*datasets.demo_face_anatomy()["parts"]["upper_lid_L"])).all()


# ------------------------------------------------------------- OBJ reading
def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_read_obj_keeps_order_and_triangulates(tmp_path):
    path = write(tmp_path / "m.obj", "\n".join([
        "# a comment", "mtllib x.mtl", "o thing",
        "v 0 0 0", "v 1 0 0", "v 1 1 0", "v 0 1 0", "v 2 0 0 1.0",
        "vt 0 0", "vn 0 0 1", "usemtl a", "s off",
        "f 1/1/1 2/1/1 3/1/1 4/1/1",      # quad
        "f 2//1 5//1 3//1",               # i//n
        "v 3 0 0", "v 3 1 0",
        "f -2 -1 -4 -6",                  # negative: counts back from the 7 vertices so far
        "f 1 2 3 4 5",                    # pentagon
    ]) + "\n")
    vertices, faces = datasets.read_obj(path)
    np.testing.assert_array_equal(vertices[:, 0], [0, 1, 1, 0, 2, 3, 3])
    np.testing.assert_array_equal(faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2], [5, 6, 3], [5, 3, 1],
                                          [0, 1, 2], [0, 2, 3], [0, 3, 4]])
    only, none = datasets.read_obj(path, faces=False)
    np.testing.assert_array_equal(only, vertices)
    assert none is None
    # Windows line endings read the same.
    crlf = write(tmp_path / "crlf.obj", path.read_text().replace("\n", "\r\n"))
    again, again_faces = datasets.read_obj(crlf)
    np.testing.assert_array_equal(again, vertices)
    np.testing.assert_array_equal(again_faces, faces)


@pytest.mark.parametrize("text, message", [
    ("v 0 0 0\nv 1 0 0\nf 1 2\n", "at least 3 corners"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "integer vertex indices"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "file has 3 vertices"),
    ("v 0 0\nv 1 0 0\nv 0 1 0\n", "3 numbers"),
])
def test_read_obj_rejects_bad_records(tmp_path, text, message):
    with pytest.raises(ValueError, match=message):
        datasets.read_obj(write(tmp_path / "bad.obj", text))


def test_read_obj_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="expected an OBJ file"):
        datasets.read_obj(tmp_path / "nope.obj")


# ------------------------------------------------- ICT loader, synthetic
def fake_facekit(root: Path, names=("jawOpen", "eyeBlink_L"), counts=None) -> Path:
    """A tiny folder laid out like ICT-FaceKit: quads + triangles, shapes as offsets."""
    model = root / "FaceXModel"
    model.mkdir(parents=True)
    rng = np.random.default_rng(7)
    neutral = rng.normal(size=(6, 3))
    faces = "f 1/1 2/2 3/3 4/4\nf 3//1 4//1 5//1\nf 5 6 1\n"

    def obj(points):
        return "# ICT-like\n" + "".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in points) + "vt 0 0\n" + faces

    (model / "generic_neutral_mesh.obj").write_text(obj(neutral))
    for k, name in enumerate(names):
        count = len(neutral) if counts is None else counts[k]
        offset = np.zeros((count, 3))
        offset[:, 1] = k + 1
        (model / f"{name}.obj").write_text(obj(np.resize(neutral, (count, 3)) + offset))
    (model / "vertex_indices.json").write_text(json.dumps(
        {"expressions": list(names), "idx_to_landmark_verts": [0, 2, 4]}))
    return model


def test_load_synthetic_facekit(tmp_path):
    model = fake_facekit(tmp_path)
    for path in (tmp_path, model, str(model)):
        rig = datasets.load_ict_facekit(path)
        assert rig.names == ("jawOpen", "eyeBlink_L")
        assert rig.n_vertices == 6 and len(rig.faces) == 4
        np.testing.assert_allclose(rig.deltas[0], [[0, 1, 0]] * 6, atol=1e-5)
        np.testing.assert_allclose(rig.deltas[1], [[0, 2, 0]] * 6, atol=1e-5)
        np.testing.assert_array_equal(rig.landmarks, [0, 2, 4])
    subset = datasets.load_ict_facekit(model, expressions=["eyeBlink_L"])
    assert subset.names == ("eyeBlink_L",)
    np.testing.assert_allclose(subset.deltas[0], [[0, 2, 0]] * 6, atol=1e-5)
    np.testing.assert_array_equal(datasets.ict_landmarks(tmp_path), [0, 2, 4])


def test_facekit_errors_say_what_was_expected(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        datasets.load_ict_facekit(tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match="generic_neutral_mesh.obj"):
        datasets.load_ict_facekit(tmp_path)
    with pytest.raises(TypeError, match="path"):
        datasets.load_ict_facekit(42)
    model = fake_facekit(tmp_path / "a")
    with pytest.raises(ValueError, match="unknown ICT-FaceKit expressions \\['smile'\\]"):
        datasets.load_ict_facekit(model, expressions=["smile"])
    with pytest.raises(TypeError, match="sequence of names"):
        datasets.load_ict_facekit(model, expressions="jawOpen")
    (model / "eyeBlink_L.obj").unlink()
    with pytest.raises(FileNotFoundError, match="eyeBlink_L.obj"):
        datasets.load_ict_facekit(model)
    short = fake_facekit(tmp_path / "b", counts=(6, 5))
    with pytest.raises(ValueError, match="eyeBlink_L.obj must have the neutral mesh's 6 vertices, got 5"):
        datasets.load_ict_facekit(short)


# ------------------------------------------------------------- data paths
def test_data_paths_follow_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv("SKETCHRIG_DATA", raising=False)
    assert datasets.data_path() is None and datasets.ict_facekit_path() is None and datasets.grid_path() is None
    monkeypatch.setenv("SKETCHRIG_DATA", str(tmp_path / "absent"))
    assert datasets.data_path() is None
    monkeypatch.setenv("SKETCHRIG_DATA", "")
    assert datasets.data_path() is None
    (tmp_path / "grid").mkdir()
    monkeypatch.setenv("SKETCHRIG_DATA", str(tmp_path))
    assert datasets.data_path() == tmp_path
    assert datasets.grid_path() == tmp_path / "grid"
    assert datasets.ict_facekit_path() is None
    assert datasets.data_path("grid") == tmp_path / "grid"


# ------------------------------------------------------------- real ICT data
@pytest.fixture(scope="module")
def ict_dir():
    path = datasets.ict_facekit_path()
    if path is None:
        pytest.skip("set SKETCHRIG_DATA to a folder holding ict-facekit/ to test the real ICT-FaceKit loader")
    return path


@pytest.fixture(scope="module")
def ict_rig(ict_dir):
    return datasets.load_ict_facekit(ict_dir)


def read_vertex(path: Path, index: int) -> np.ndarray:
    """The index-th ``v`` record of an OBJ file, read line by line (independent of read_obj)."""
    seen = 0
    with open(path) as handle:
        for line in handle:
            if line.startswith("v "):
                if seen == index:
                    return np.array([float(t) for t in line.split()[1:4]])
                seen += 1
    raise IndexError(index)


def test_ict_full_rig(ict_dir, ict_rig):
    model = ict_dir / "FaceXModel"
    names = json.loads((model / "vertex_indices.json").read_text())["expressions"]
    assert ict_rig.names == tuple(names) and len(names) == 53
    assert ict_rig.n_vertices == 26719
    assert len(ict_rig.faces) == 52220  # 26,384 quads and triangles, split
    for index in (0, 1234, 26718):
        neutral = read_vertex(model / "generic_neutral_mesh.obj", index)
        first = read_vertex(model / f"{names[0]}.obj", index)
        np.testing.assert_allclose(ict_rig.rest_vertices[index], neutral)
        np.testing.assert_allclose(ict_rig.deltas[0, index], first - neutral)
    assert len(ict_rig.landmarks) == 68
    np.testing.assert_array_equal(ict_rig.landmarks, datasets.ict_landmarks(ict_dir))


def test_ict_subset_and_skin(ict_dir, ict_rig):
    subset = datasets.load_ict_facekit(ict_dir / "FaceXModel", expressions=["mouthSmile_L", "jawOpen"])
    assert subset.names == ("mouthSmile_L", "jawOpen")
    np.testing.assert_array_equal(subset.deltas[1], ict_rig.deltas[ict_rig.names.index("jawOpen")])
    skin = datasets.load_ict_facekit(ict_dir, expressions=["eyeBlink_L"], skin_only=True)
    assert skin.n_vertices == datasets.ICT_SKIN_VERTEX_COUNT
    assert skin.faces.max() < skin.n_vertices and len(skin.faces) > 20000
    assert np.all(skin.landmarks < skin.n_vertices)
    # Same conventions as the demo face: a _L shape moves x > 0.
    blink = np.linalg.norm(skin.deltas[0], axis=1)
    assert skin.rest_vertices[blink > 0.5 * blink.max(), 0].mean() > 0
