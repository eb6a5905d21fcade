"""posing.reach: shapes at their limits, stroke samples not followed, and the sentence that says so."""
import numpy as np
import pytest

from sketchrig_nb.posing import pose
from sketchrig_nb.posing.reach import MISS_PIXELS, assess_reach, at_limits, missed_runs

NAMES = ("jawOpen", "mouthFunnel", "browUp", "tilt")
BOUNDS = np.array([[0, 1], [0, 1], [0, 1], [-1, 1]], float)
REST = np.zeros(4)


def test_only_far_bounds_are_limits_largest_departure_first():
    # A blend shape at 0 rests on its lower bound: not a limit. At 1 it is; so is a two-sided one at -1.
    assert at_limits([0, 0, 0, 0], BOUNDS, REST, NAMES) == ()
    assert at_limits([1, 0.5, 0, -1], BOUNDS, REST, NAMES) == ("jawOpen", "tilt")
    assert at_limits([0.9995, 1, 0, 0], BOUNDS, REST, NAMES) == ("mouthFunnel", "jawOpen")
    assert at_limits([0.99, 0, 0, 0.9], BOUNDS, REST, NAMES) == ()


def test_missed_runs_join_the_followed_part():
    stroke = np.column_stack([np.arange(8.0), np.zeros(8)])
    missed = np.array([1, 1, 0, 0, 0, 1, 0, 1], bool)
    runs = missed_runs(stroke, missed)
    assert [run[:, 0].tolist() for run in runs] == [[0, 1, 2], [4, 5, 6], [6, 7]]
    assert missed_runs(stroke, np.zeros(8, bool)) == ()


def test_a_followed_stroke_is_reached_and_a_stroke_off_the_curve_is_not():
    rng = np.random.default_rng(3)
    curve = np.column_stack([np.linspace(0, 100, 30), 50 + rng.normal(0, 0.3, 30)])
    followed = assess_reach(curve + [0, 2], curve, [1, 0, 0, 0], BOUNDS, REST, NAMES)
    assert not followed.beyond and followed.sentence() == "" and followed.segments == ()
    # The middle third pulled 30 px away, shapes at their limits: beyond reach, that third shown.
    stroke = curve.copy()
    stroke[10:20, 1] += 30
    judged = assess_reach(stroke, curve, [1, 1, 0, 0], BOUNDS, REST, NAMES)
    assert judged.beyond and np.flatnonzero(judged.missed).tolist() == list(range(10, 20))
    assert len(judged.segments) == 1 and len(judged.segments[0]) == 12
    assert judged.distance.max() == pytest.approx(30, abs=1)
    sentence = judged.sentence()
    assert "beyond what this rig can do" in sentence and "jawOpen and mouthFunnel are at their limits" in sentence
    # Far off but no shape at a limit: the rig could do more, so it is not "beyond reach".
    assert not assess_reach(stroke, curve, [0.5, 0.2, 0, 0], BOUNDS, REST, NAMES).beyond


@pytest.fixture(scope="module")
def demo():
    from sketchrig_nb import datasets
    from sketchrig_nb.surface import Surface, project_stroke

    rig = datasets.demo_face()
    camera = datasets.demo_camera(640, 480)
    lip = camera.project(rig.rest_vertices[datasets.demo_face_features()["lower_lip"]])[0]
    reference = project_stroke(Surface(rig.rest_vertices, rig.faces), camera, lip)
    return rig, camera, reference, lip


@pytest.mark.parametrize("drop, beyond", [(12, False), (120, True)])
def test_the_demo_lip_pulled_far_down_is_beyond_reach(demo, drop, beyond):
    rig, camera, reference, lip = demo
    target = lip + [0, drop]
    result = pose(rig, camera, reference, target)
    curve = camera.project(reference.points(rig.deform(result.x)))[0]
    judged = assess_reach(target, curve, result.x, rig.bounds, rig.rest, rig.names)
    assert judged.beyond == beyond, (judged.at_limits, judged.distance.max())
    if beyond:
        assert "jawOpen" in judged.at_limits and judged.missed.all()
        assert judged.distance.max() > 5 * MISS_PIXELS
    else:
        assert judged.distance.max() < MISS_PIXELS
