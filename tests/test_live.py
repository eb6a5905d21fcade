"""Live posing's core parts, without widgets: the partial reference and the undo stack."""
import subprocess
import sys

import numpy as np
import pytest

from sketchrig_nb.posing.live import MIN_PARTIAL_FRACTION, PoseHistory, partial_reference
from sketchrig_nb.surface import SurfaceCurve


def line_curve(n=10):
    corners = np.column_stack([np.arange(n), np.arange(n), np.arange(n)])
    return SurfaceCurve(corners, np.full((n, 3), 1 / 3)), np.column_stack([np.linspace(0, 90, n), np.zeros(n)])


def test_half_a_stroke_takes_half_the_reference_from_its_start():
    curve, pixels = line_curve()
    part = partial_reference(curve, pixels, [[0, 30], [45, 30]])
    assert len(part) == 5 and np.array_equal(part.corners, curve.corners[:5])


def test_a_stroke_from_the_far_end_takes_the_reversed_reference():
    curve, pixels = line_curve()
    part = partial_reference(curve, pixels, [[90, 30], [60, 30]])
    assert np.array_equal(part.corners, curve.corners[::-1][: len(part)])
    assert len(part) == int(np.ceil(30 / 90 * 10))


def test_short_and_long_strokes_are_clamped():
    curve, pixels = line_curve()
    assert len(partial_reference(curve, pixels, [[0, 0], [1, 0]])) == int(np.ceil(MIN_PARTIAL_FRACTION * 10))
    assert partial_reference(curve, pixels, [[0, 0], [200, 0]]) is curve


def test_partial_reference_refuses_mismatched_pixels():
    curve, pixels = line_curve()
    with pytest.raises(ValueError, match="one per anchor"):
        partial_reference(curve, pixels[:-1], [[0, 0], [1, 0]])
    with pytest.raises(ValueError, match="empty"):
        partial_reference(curve, pixels, np.empty((0, 2)))


def test_history_undo_redo_and_the_redo_branch():
    history = PoseHistory(np.zeros(2))
    assert not history.can_undo and history.record([1.0, 0.0], "pose")
    assert not history.record([1.0, 0.0], "pose")          # no change, no step
    history.record([2.0, 0.0], "pose")
    np.testing.assert_array_equal(history.undo(), [1.0, 0.0])
    assert history.can_redo
    history.record([5.0, 5.0], "reset")                    # drops the redo branch
    assert not history.can_redo and len(history) == 3
    np.testing.assert_array_equal(history.undo(), [1.0, 0.0])
    np.testing.assert_array_equal(history.redo(), [5.0, 5.0])
    with pytest.raises(ValueError, match="nothing to redo"):
        history.redo()


def test_moves_of_one_slider_merge_into_one_step():
    history = PoseHistory(np.zeros(2))
    for value in (0.1, 0.2, 0.3):
        history.record([value, 0.0], ("slider", 0))
    history.record([0.3, 0.4], ("slider", 1))
    assert len(history) == 3
    np.testing.assert_array_equal(history.undo(), [0.3, 0.0])
    np.testing.assert_array_equal(history.undo(), [0.0, 0.0])
    with pytest.raises(ValueError, match="nothing to undo"):
        history.undo()


def test_history_checks_pose_size_and_restores():
    history = PoseHistory(np.zeros(3))
    with pytest.raises(ValueError, match=r"\(3,\)"):
        history.record([1.0, 2.0], "pose")
    restored = PoseHistory.restore([np.zeros(2), np.ones(2)], 1)
    np.testing.assert_array_equal(restored.current, [1.0, 1.0]) and restored.can_undo
    with pytest.raises(ValueError, match="position"):
        PoseHistory.restore([np.zeros(2)], 3)


def test_the_live_core_imports_no_widget_library():
    code = ("import sys, sketchrig_nb.posing.live;"
            "print([m for m in sys.modules if m.split('.')[0] in ('ipywidgets', 'ipycanvas', 'pythreejs')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
