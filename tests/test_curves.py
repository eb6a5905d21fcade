"""Polyline maths: eq. 1 resampling, the reversal rule, eq. 5 smoothing."""
import numpy as np
import pytest

from sketchrig_nb import curves


def wiggly(n=40, seed=0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0, 1, n))
    t[0], t[-1] = 0, 1
    return np.column_stack([t * 100, 20 * np.sin(6 * t), 5 * t ** 2])


def test_length_of_a_known_polyline():
    assert curves.polyline_length([[0, 0], [3, 4], [3, 10]]) == pytest.approx(11.0)


@pytest.mark.parametrize("n", [2, 7, 50])
def test_resampling_keeps_endpoints_and_even_spacing(n):
    line = wiggly()
    out = curves.resample(line, n)
    assert out.shape == (n, 3)
    np.testing.assert_allclose(out[[0, -1]], line[[0, -1]])
    fractions = curves.arc_length_parameters(line)
    # Every output point lies on the input polyline at fraction i/(n-1).
    expected = curves.sample_at(line, np.linspace(0, 1, n))
    np.testing.assert_allclose(out, expected)
    assert fractions[0] == 0 and fractions[-1] == 1


def test_resampling_a_straight_line_spaces_points_equally():
    out = curves.resample([[0, 0], [1, 0], [10, 0]], 11)
    np.testing.assert_allclose(np.diff(out[:, 0]), 1.0)
    np.testing.assert_allclose(out[:, 1], 0.0)


def test_reversal_rule():
    reference = np.array([[0.0, 0], [10, 0]])
    forward = np.array([[1.0, 5], [9, 5]])
    backward = forward[::-1]
    assert not curves.should_reverse(forward, reference)
    assert curves.should_reverse(backward, reference)
    np.testing.assert_array_equal(curves.orient_like(backward, reference), forward)


def test_smoothing_leaves_a_straight_evenly_spaced_line_straight():
    line = np.column_stack([np.linspace(0, 9, 30), np.linspace(0, 3, 30), np.zeros(30)])
    np.testing.assert_allclose(curves.triangle_smooth(line, 10, iterations=3), line, atol=1e-12)


def test_smoothing_keeps_endpoints_and_reduces_noise():
    rng = np.random.default_rng(3)
    clean = np.column_stack([np.linspace(0, 10, 60), np.sin(np.linspace(0, 3, 60))])
    noisy = clean + rng.normal(0, 0.1, clean.shape)
    smooth = curves.triangle_smooth(noisy, 9)
    np.testing.assert_allclose(smooth[[0, -1]], noisy[[0, -1]])
    assert np.abs(smooth - clean).mean() < np.abs(noisy - clean).mean()


def test_triangle_kernel_is_symmetric_and_normalised():
    kernel = curves._triangle_kernel(7)
    assert kernel.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(kernel, kernel[::-1])
    assert np.argmax(kernel) == len(kernel) // 2


def test_closest_parameters_on_a_segment():
    s, distance = curves.closest_parameters(np.array([[5.0, 3.0], [-2.0, 0.0]]), np.array([[0.0, 0], [10, 0]]))
    np.testing.assert_allclose(s, [0.5, 0.0])
    np.testing.assert_allclose(distance, [3.0, 2.0])


@pytest.mark.parametrize("bad, message", [
    (np.zeros((1, 2)), "at least 2"), (np.zeros((3, 4)), r"\(n, 2\)"), ([[0, 0], [np.inf, 1]], "finite"),
])
def test_bad_polylines_are_refused(bad, message):
    with pytest.raises(ValueError, match=message):
        curves.resample(bad, 5)
    with pytest.raises(ValueError, match="n must"):
        curves.resample([[0, 0], [1, 1]], 1)
