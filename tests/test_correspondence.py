"""The re-established pairing of §3.1 and its closed-form derivative."""
import numpy as np
import pytest

from sketchrig_nb.camera import Camera
from sketchrig_nb.posing.correspondence import (
    CameraModel,
    TargetCurve,
    fixed_targets,
    reprojected_distances,
    reprojected_residual,
    reprojected_targets,
)


@pytest.fixture
def setup():
    rng = np.random.default_rng(5)
    camera = Camera.look_at([2.0, 1.0, 30.0], [0, 0, 0], fov=30, width=640, height=480)
    model = CameraModel(camera)
    t = np.linspace(-1, 1, 12)
    base = np.column_stack([4 * t, np.sin(2 * t), 0.3 * t ** 2])                   # (n, 3) curve points
    basis = rng.normal(size=(12, 3, 5)) * 0.2                                        # d(points)/dx
    target = TargetCurve(camera.project(base + [0.0, -1.0, 0.0])[0] + rng.normal(size=(12, 2)))
    return camera, model, base, basis, target


def test_model_projects_like_the_camera(setup):
    camera, model, base, _, _ = setup
    np.testing.assert_allclose(model.project(base)[0], camera.project(base)[0], atol=1e-9)
    directions, _ = model.ray_directions(camera.project(base)[0])
    np.testing.assert_allclose(directions, camera.rays(camera.project(base)[0])[1], atol=1e-12)


def test_jacobian_matches_finite_differences(setup):
    _, model, base, basis, target = setup
    x = np.full(5, 0.1)
    residual, jacobian = reprojected_residual(model, target, base + basis @ x, basis)
    step = 1e-6
    for k in range(5):
        e = np.zeros(5)
        e[k] = step
        up, _ = reprojected_residual(model, target, base + basis @ (x + e))
        down, _ = reprojected_residual(model, target, base + basis @ (x - e))
        np.testing.assert_allclose(jacobian[:, :, k], (up - down) / (2 * step), rtol=1e-4, atol=1e-6)


def test_compiled_pairing_matches_the_numpy_reference(setup):
    from sketchrig_nb.posing.correspondence import _reprojected
    _, model, base, basis, target = setup
    rng = np.random.default_rng(1)
    for x in rng.uniform(-1, 1, (4, 5)):
        points = base + basis @ x
        residual, jacobian = reprojected_residual(model, target, points, basis)
        targets, d_targets = _reprojected(model, target, points, basis)
        np.testing.assert_allclose(residual, points - targets, atol=1e-12)
        np.testing.assert_allclose(jacobian, basis - d_targets, atol=1e-10)
        batch = reprojected_distances(model, target, np.stack([points, points + 0.1]))
        np.testing.assert_allclose(batch[0], np.linalg.norm(points - targets, axis=1), atol=1e-12)
        np.testing.assert_allclose(batch[1], np.linalg.norm(
            points + 0.1 - _reprojected(model, target, points + 0.1, None)[0], axis=1), atol=1e-12)


def test_targets_keep_the_points_distance_and_lie_on_the_drawn_curve(setup):
    camera, model, base, _, target = setup
    targets = reprojected_targets(model, target, base)
    np.testing.assert_allclose(camera.distances(targets), camera.distances(base))
    pixels = camera.project(targets)[0]
    np.testing.assert_allclose(pixels[[0, -1]], target.pixels[[0, -1]], atol=1e-9)


def test_a_curve_on_its_target_has_zero_residual(setup):
    camera, model, base, _, _ = setup
    on_it = TargetCurve(camera.project(base)[0])
    residual, _ = reprojected_residual(model, on_it, base)
    np.testing.assert_allclose(residual, 0, atol=1e-9)
    np.testing.assert_allclose(reprojected_distances(model, on_it, base[None]), 0, atol=1e-9)


def test_fixed_targets_are_evenly_spaced_along_the_stroke(setup):
    camera, model, base, _, target = setup
    fixed = fixed_targets(model, target, base)
    pixels = camera.project(fixed)[0]
    steps = np.linalg.norm(np.diff(pixels, axis=0), axis=1)
    assert steps.std() < 0.5 * steps.mean()
    np.testing.assert_allclose(camera.distances(fixed), camera.distances(base))


def test_a_dot_is_refused():
    with pytest.raises(ValueError, match="zero length"):
        TargetCurve(np.array([[3.0, 4.0], [3.0, 4.0]]))


def test_strokes_parameterised_together_are_those_parameterised_one_by_one(rng):
    from sketchrig_nb.posing.correspondence import target_curves

    strokes = [np.cumsum(rng.normal(size=(9, 2)), axis=0) for _ in range(4)]
    for made, one in zip(target_curves(strokes), (TargetCurve(s) for s in strokes)):
        assert made.length == one.length
        for a, b in zip(made.kernel_args, one.kernel_args):
            assert np.array_equal(a, b)
    repeated = [strokes[0], np.vstack([strokes[1][:1], strokes[1][:-1]])]      # a repeated point: one by one
    assert len(target_curves(repeated)[1].pixels) == 8
