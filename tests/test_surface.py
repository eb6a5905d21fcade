"""Picking the nearest visible face and anchors that follow the mesh (paper Figure 2)."""
import numpy as np
import pytest
import trimesh

from sketchrig_nb.camera import Camera
from sketchrig_nb.surface import Surface, SurfaceCurve, project_stroke


def two_planes():
    """A front square at z=1 and a larger back square at z=-1, both facing +z."""
    front = trimesh.creation.box(extents=[2, 2, 0.01])
    front.apply_translation([0, 0, 1])
    back = trimesh.creation.box(extents=[3, 3, 0.01])
    back.apply_translation([0, 0, -1])
    mesh = trimesh.util.concatenate([back, front])
    return mesh.vertices, mesh.faces, len(back.faces)


@pytest.fixture
def camera():
    return Camera.look_at([0, 0, 10], [0, 0, 0], width=400, height=400)


def test_nearest_visible_face_wins(camera):
    vertices, faces, n_back = two_planes()
    surface = Surface(vertices, faces)
    pixels = np.array([[200.0, 200.0], [201.0, 199.0]])  # through both squares
    result = surface.pick(camera, pixels)
    assert result.hit.all()
    assert np.all(result.face_ids >= n_back), "the occluded back square must never win"
    np.testing.assert_allclose(result.points[:, 2], 1.005, atol=1e-6)


def test_misses_are_reported_not_invented(camera):
    vertices, faces, _ = two_planes()
    result = Surface(vertices, faces).pick(camera, np.array([[2.0, 2.0], [200, 200]]))
    assert result.hit.tolist() == [False, True]
    assert result.face_ids[0] == -1 and np.isnan(result.points[0]).all()


def test_hits_lie_on_their_pixel_rays(camera):
    mesh = trimesh.creation.icosphere(4, radius=3)
    surface = Surface(mesh.vertices, mesh.faces)
    rng = np.random.default_rng(0)
    pixels = rng.uniform(150, 250, size=(40, 2))
    result = surface.pick(camera, pixels)
    assert result.hit.all()
    np.testing.assert_allclose(camera.project(result.points)[0], pixels, atol=1e-6)
    np.testing.assert_allclose(result.barycentric.sum(axis=1), 1.0)


def test_anchors_follow_any_deformation(camera):
    mesh = trimesh.creation.icosphere(3, radius=3)
    surface = Surface(mesh.vertices, mesh.faces)
    curve = project_stroke(surface, camera, np.array([[150.0, 200.0], [250.0, 180.0]]))
    rng = np.random.default_rng(1)
    matrix = rng.normal(size=(3, 3))
    shift = rng.normal(size=3)
    moved = mesh.vertices @ matrix.T + shift
    # Barycentric anchors are affine-invariant: the curve moves with the mesh.
    np.testing.assert_allclose(curve.points(moved), curve.points(mesh.vertices) @ matrix.T + shift, atol=1e-9)
    sub = moved[curve.vertex_ids]
    np.testing.assert_allclose(curve.points_from_subset(sub), curve.points(moved))
    np.testing.assert_allclose(curve.subset_matrix() @ sub, curve.points(moved))


def test_projected_stroke_keeps_order_and_lands_under_the_pen(camera):
    mesh = trimesh.creation.icosphere(4, radius=3)
    surface = Surface(mesh.vertices, mesh.faces)
    stroke = np.array([[140.0, 200.0], [200, 190], [260, 200]])
    curve = project_stroke(surface, camera, stroke)
    pixels = camera.project(curve.points(mesh.vertices))[0]
    assert np.all(np.diff(pixels[:, 0]) > 0)
    np.testing.assert_allclose(pixels[[0, -1]], stroke[[0, -1]], atol=1e-6)


def test_a_stroke_off_the_mesh_is_refused(camera):
    mesh = trimesh.creation.icosphere(2, radius=1)
    surface = Surface(mesh.vertices, mesh.faces)
    with pytest.raises(ValueError, match="missed the mesh"):
        project_stroke(surface, camera, np.array([[0.0, 0.0], [30.0, 5.0]]))
    with pytest.raises(ValueError, match="at least 2"):
        project_stroke(surface, camera, np.array([[200.0, 200.0]]))
    with pytest.raises(ValueError, match="finite"):
        project_stroke(surface, camera, np.array([[200.0, 200.0], [np.nan, 1]]))


def test_visibility_of_points(camera):
    mesh = trimesh.creation.icosphere(3, radius=3)
    surface = Surface(mesh.vertices, mesh.faces)
    front = mesh.vertices[:, 2] > 2.5
    back = mesh.vertices[:, 2] < -2.5
    visible = surface.visible(camera, mesh.vertices)
    assert visible[front].all() and not visible[back].any()


def test_bad_curves_are_refused():
    with pytest.raises(ValueError, match="corners"):
        SurfaceCurve(np.zeros((1, 3), int), np.ones((1, 3)) / 3)
    with pytest.raises(ValueError, match="sum to 1"):
        SurfaceCurve(np.zeros((2, 3), int), np.ones((2, 3)))


def test_a_shared_surface_is_one_object_per_mesh_content():
    from sketchrig_nb import surface as surface_module
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    first = Surface.shared(vertices, faces)
    assert Surface.shared(vertices.copy(), faces.copy()) is first            # equal content, same object
    moved = vertices.copy()
    moved[3, 2] = 0.5                                                        # a mesh edited: a new one
    assert Surface.shared(moved, faces) is not first
    for k in range(surface_module.SHARED_SURFACES + 1):                      # only the most recent are kept
        Surface.shared(vertices + k + 1, faces)
    assert Surface.shared(vertices, faces) is not first
    with pytest.raises(ValueError):
        Surface.shared(vertices[:, :2], faces)


def test_depth_behind_is_the_distance_behind_the_seen_surface(camera):
    vertices, faces, _ = two_planes()
    surface = Surface(vertices, faces)
    seen = np.array([[0.2, 0.3, 1.005], [1.4, 1.4, -0.995]])   # the front square; the back one beyond its edge
    hidden = np.array([[0.2, 0.3, -0.995]])                     # the back square behind the front one
    np.testing.assert_allclose(surface.depth_behind(camera, seen), 0.0, atol=1e-9)
    eye = np.asarray(camera.position)
    expected = np.linalg.norm(hidden[0] - eye) * (1 - (10 - 1.005) / (10 + 0.995))
    np.testing.assert_allclose(surface.depth_behind(camera, hidden), [expected], rtol=1e-6)
