"""Curve interpolation of §3.2.3: rotations, scales (eq. 6), linear vs rotation (Figure 5)."""
import numpy as np
import pytest

from sketchrig_nb.interpolation import (
    CurveInterpolation,
    _prefix_products,
    axis_angle_matrices,
    choose_method,
    rotate,
    rotation_between,
    segment_rotations,
    segment_scales,
)

RNG = np.random.default_rng(7)


def unit(v):
    return v / np.linalg.norm(v)


def straight(n=11, length=2.0):
    return np.column_stack([np.linspace(0, length, n), np.zeros(n), np.zeros(n)])


def arc(n=11, radius=1.0, turn=np.pi / 2):
    """A planar arc in z = 0 starting at the origin heading +x, turning left by ``turn``."""
    theta = np.linspace(0, turn, n)
    return np.column_stack([radius * np.sin(theta), radius * (1 - np.cos(theta)), np.zeros(n)])


def heading(points):
    """Direction angle in the xy plane of each segment (n-1,)."""
    d = np.diff(points, axis=0)
    return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))


# ---------------------------------------------------------------- rotations
def test_rotation_between_takes_a_onto_b():
    for _ in range(50):
        a, b = RNG.normal(size=3), RNG.normal(size=3)
        axis, angle = rotation_between(a, b)
        rotated = axis_angle_matrices(axis, angle)[0] @ unit(a)
        np.testing.assert_allclose(rotated, unit(b), atol=1e-12)
        assert 0 <= angle <= np.pi
        np.testing.assert_allclose(np.linalg.norm(axis), 1.0)


def test_rotation_between_degenerate_cases():
    a = np.array([1.0, 2.0, 3.0])
    assert rotation_between(a, 2 * a)[1] == 0.0
    assert rotation_between(a, np.zeros(3))[1] == 0.0
    axis, angle = rotation_between(a, -a)
    assert angle == pytest.approx(np.pi)
    np.testing.assert_allclose(axis_angle_matrices(axis, angle)[0] @ unit(a), -unit(a), atol=1e-12)


def test_matrices_are_rotations_and_rotate_agrees():
    axes = np.array([unit(v) for v in RNG.normal(size=(20, 3))])
    angles = RNG.uniform(-np.pi, np.pi, 20)
    matrices = axis_angle_matrices(axes, angles)
    for m in matrices:
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(m) == pytest.approx(1.0)
    vectors = RNG.normal(size=(20, 3))
    np.testing.assert_allclose(rotate(vectors, axes, angles), np.einsum("kij,kj->ki", matrices, vectors),
                               atol=1e-12)


@pytest.mark.parametrize("m", [1, 2, 5, 16, 37])
def test_prefix_products_match_sequential_products(m):
    axes = np.array([unit(v) for v in RNG.normal(size=(m, 3))])
    matrices = axis_angle_matrices(axes, RNG.uniform(-1, 1, m))
    expected, running = [], np.eye(3)
    for mat in matrices:
        running = mat @ running
        expected.append(running)
    np.testing.assert_allclose(_prefix_products(matrices), expected, atol=1e-12)


def test_relative_rotations_of_a_uniform_bend_are_equal_steps():
    # Reference straight, target an arc: φ_1 turns the first segment, then
    # every relative φ_j is the same step, about the same axis (+z).
    n, turn = 11, np.pi / 2
    axes, angles = segment_rotations(straight(n), arc(n, turn=turn))
    step = turn / (n - 1)
    np.testing.assert_allclose(angles[1:], step, atol=1e-12)
    np.testing.assert_allclose(angles[0], step / 2, atol=1e-12)      # chord of the first step
    np.testing.assert_allclose(axes, np.tile([0, 0, 1.0], (n - 1, 1)), atol=1e-12)


def test_segment_scales_are_eq_6():
    reference = RNG.normal(size=(9, 3))
    target = RNG.normal(size=(9, 3))
    expected = np.linalg.norm(np.diff(target, axis=0), axis=1) / np.linalg.norm(np.diff(reference, axis=0), axis=1)
    np.testing.assert_allclose(segment_scales(reference, target), expected)


# ----------------------------------------------------------- interpolation
@pytest.mark.parametrize("method", ["linear", "rotation"])
def test_ends_of_the_interpolation_are_reference_and_target(method):
    for _ in range(20):
        reference = np.cumsum(RNG.normal(size=(12, 3)), axis=0)
        target = np.cumsum(RNG.normal(size=(12, 3)), axis=0)
        interpolation = CurveInterpolation(reference, target, method)
        np.testing.assert_allclose(interpolation.curve(0.0), reference, atol=1e-12)
        np.testing.assert_allclose(interpolation.curve(1.0), target, atol=1e-9)


def test_linear_in_between_points_are_straight_line_interpolations():
    """Figure 5(c): points move straight to their targets."""
    reference, target = arc(15, turn=1.0), arc(15, turn=-1.0)
    interpolation = CurveInterpolation(reference, target, "linear")
    for alpha in (0.1, 0.35, 0.5, 0.9):
        np.testing.assert_allclose(interpolation.curve(alpha), reference + alpha * (target - reference),
                                   atol=1e-15)


def test_rotation_scales_segments_and_bends_by_alpha_of_the_angle():
    """Figure 5(b): lengths scale by 1 + α(s − 1) and the curve turns by α of each angle."""
    n = 13
    reference = straight(n, length=1.0)
    target = arc(n, radius=2.0, turn=np.pi / 2)       # longer than the reference and bent
    interpolation = CurveInterpolation(reference, target, "rotation")
    scales = segment_scales(reference, target)
    for alpha in (0.0, 0.25, 0.5, 0.75, 1.0):
        curve = interpolation.curve(alpha)
        lengths = np.linalg.norm(np.diff(curve, axis=0), axis=1)
        np.testing.assert_allclose(lengths, np.linalg.norm(np.diff(reference, axis=0), axis=1)
                                   * (1 + alpha * (scales - 1)), rtol=1e-12)
        np.testing.assert_allclose(heading(curve), alpha * heading(target), atol=1e-12)
        np.testing.assert_allclose(curve[0], reference[0] + alpha * (target[0] - reference[0]), atol=1e-15)


def test_rotation_extends_a_blink_that_linear_keeps_in_place():
    """Figure 5(a): a lid arc flipped over with fixed ends swings out under rotation."""
    x = np.linspace(-1, 1, 21)
    reference = np.column_stack([x, 0.5 * (1 - x ** 2), np.zeros_like(x)])       # open lid
    target = np.column_stack([x, -0.25 * (1 - x ** 2), np.zeros_like(x)])        # closed, same ends
    rotation = CurveInterpolation(reference, target, "rotation").curve(0.5)
    linear = CurveInterpolation(reference, target, "linear").curve(0.5)
    span = np.linalg.norm(reference[-1] - reference[0])
    assert np.linalg.norm(linear[-1] - reference[-1]) < 1e-12
    assert np.linalg.norm(rotation[-1] - reference[-1]) > 0.05 * span


def test_frames_are_cached_for_the_last_alpha():
    interpolation = CurveInterpolation(straight(), arc(), "rotation")
    first = interpolation.frames(0.3)
    assert interpolation.frames(0.3) is first
    assert interpolation.frames(0.4) is not first
    before = interpolation.frames(0.4)[1]
    np.testing.assert_allclose(before[0], np.eye(3))


# ---------------------------------------------------------------- auto rule
def test_choose_method_uses_the_ten_pixel_rule():
    reference = np.column_stack([np.linspace(0, 100, 8), np.full(8, 50.0)])
    bent = reference + np.column_stack([np.zeros(8), 30 * np.sin(np.linspace(0, np.pi, 8))])
    assert choose_method(reference, bent) == "linear"                       # ends fixed, middle moved
    assert choose_method(reference, bent + [0, 9.9]) == "linear"
    assert choose_method(reference, bent + [0, 10.5]) == "rotation"
    shifted = bent.copy()
    shifted[-1] += [0, 40]
    assert choose_method(reference, shifted) == "rotation"                 # one end moved
    assert choose_method(reference, shifted, threshold=50) == "linear"


# -------------------------------------------------------------- bad input
def test_bad_input_is_refused_with_a_sentence():
    with pytest.raises(ValueError, match="same number of points"):
        CurveInterpolation(straight(5), straight(6))
    repeated = straight(5)
    repeated[2] = repeated[1]
    with pytest.raises(ValueError, match="repeated points"):
        CurveInterpolation(repeated, straight(5))
    with pytest.raises(ValueError, match="method"):
        CurveInterpolation(straight(), straight(), "auto")
