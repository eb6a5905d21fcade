"""Camera: three.js conventions, projection and rays (design.md)."""
import numpy as np
import pytest

from sketchrig_nb.camera import Camera


@pytest.fixture
def camera():
    return Camera.look_at([3.0, 2.0, 30.0], [0.0, 1.0, 0.0], fov=35, width=640, height=480)


def test_target_projects_to_the_centre(camera):
    pixels, depth = camera.project(np.array([[0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(pixels[0], [320, 240], atol=1e-9)
    assert depth[0] == pytest.approx(np.linalg.norm([3, 1, 30]))


def test_project_then_unproject_returns_the_points(camera):
    rng = np.random.default_rng(0)
    points = rng.uniform(-5, 5, size=(200, 3))
    pixels, _ = camera.project(points)
    back = camera.unproject(pixels, camera.distances(points))
    np.testing.assert_allclose(back, points, atol=1e-9)


def test_rays_pass_through_their_pixels(camera):
    rng = np.random.default_rng(1)
    pixels = rng.uniform([0, 0], [640, 480], size=(50, 2))
    origins, directions = camera.rays(pixels)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    reprojected, depth = camera.project(origins + 7.5 * directions)
    np.testing.assert_allclose(reprojected, pixels, atol=1e-9)
    assert np.all(depth > 0)


def test_matches_threejs_matrices(camera):
    rng = np.random.default_rng(2)
    points = rng.uniform(-3, 3, size=(20, 3))
    homogeneous = np.column_stack([points, np.ones(20)])
    clip = (camera.projection_matrix @ camera.view_matrix @ homogeneous.T).T
    ndc = clip[:, :3] / clip[:, 3:]
    expected = np.column_stack([(ndc[:, 0] + 1) / 2 * 640, (1 - ndc[:, 1]) / 2 * 480])
    np.testing.assert_allclose(camera.project(points)[0], expected, atol=1e-7)
    np.testing.assert_allclose(camera.view_matrix @ camera.matrix_world, np.eye(4), atol=1e-12)


def test_image_axes_point_right_and_down():
    camera = Camera.look_at([0, 0, 10], [0, 0, 0], width=200, height=100)
    pixels, _ = camera.project(np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    assert pixels[0, 0] > 100  # +x is to the right
    assert pixels[1, 1] < 50   # +y is up, so towards the top of the image


def test_zoom_divides_the_frustum():
    base = Camera.look_at([0, 0, 10], [0, 0, 0])
    zoomed = Camera.look_at([0, 0, 10], [0, 0, 0], zoom=2.0)
    point = np.array([[1.0, 0.5, 0.0]])
    offset = base.project(point)[0] - [320, 240]
    np.testing.assert_allclose(zoomed.project(point)[0] - [320, 240], 2 * offset)


def test_orbit_keeps_distance_and_target(camera):
    moved = camera.orbit(azimuth=40, elevation=15)
    assert np.linalg.norm(moved.position - moved.target) == pytest.approx(
        np.linalg.norm(camera.position - camera.target))
    np.testing.assert_allclose(moved.project(camera.target[None])[0][0], [320, 240], atol=1e-9)
    assert not np.allclose(moved.position, camera.position)


def test_round_trip_through_dict(camera):
    assert Camera.from_dict(camera.to_dict()) == camera


@pytest.mark.parametrize("kwargs, message", [
    (dict(width=0), "width"), (dict(fov=200), "fov"), (dict(near=5, far=1), "near"),
])
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Camera.look_at([0, 0, 10], [0, 0, 0], **kwargs)


def test_bad_points_are_refused(camera):
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        camera.project(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="finite"):
        camera.project(np.array([[0, np.nan, 0]]))
    with pytest.raises(ValueError, match="same point"):
        Camera.look_at([1, 1, 1], [1, 1, 1])


def test_translated_camera_projects_the_moved_world_where_the_camera_projects_the_world():
    rng = np.random.default_rng(28)
    camera = Camera.look_at([0.4, -1.0, 40.0], [0.0, -1.0, 3.0], width=640, height=480)
    points = rng.normal(size=(20, 3)) * 3 + [0.0, -1.0, 3.0]
    offset = rng.normal(size=3) * 5
    moved = camera.translated(offset)
    assert np.allclose(moved.project(points + offset)[0], camera.project(points)[0])
    assert np.allclose(moved.target, camera.target + offset) and np.array_equal(moved.quaternion, camera.quaternion)
    assert camera.translated(-camera.target).translated(camera.target) == camera
