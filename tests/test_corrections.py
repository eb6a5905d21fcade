"""Live corrections (video/corrections.py): the gain and the holds, checked by their properties."""
from __future__ import annotations

import numpy as np
import pytest

from sketchrig_nb.video.corrections import FEATURE_LANDMARKS, Correction, correct_pose, feature_parameters

RNG_SEED = 29


def random_case(rng, d=12):
    bounds = np.sort(rng.uniform(-1, 1.5, (d, 2)), axis=1)
    anchor = rng.uniform(bounds[:, 0], bounds[:, 1])
    x = rng.uniform(bounds[:, 0], bounds[:, 1])
    return x, anchor, bounds


def test_gain_one_without_holds_is_the_live_pose_and_gain_zero_is_the_anchor():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(50):
        x, anchor, bounds = random_case(rng)
        assert np.allclose(correct_pose(x, anchor, 1.0, bounds=bounds), x, atol=1e-12)
        assert np.allclose(correct_pose(x, anchor, 0.0, bounds=bounds), anchor, atol=1e-12)


def test_the_gain_scales_the_motion_about_the_anchor_and_the_result_stays_in_bounds():
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(50):
        x, anchor, bounds = random_case(rng)
        gain = rng.uniform(0, 2)
        free = correct_pose(x, anchor, gain)
        assert np.allclose(free - anchor, gain * (x - anchor))
        clipped = correct_pose(x, anchor, gain, bounds=bounds)
        assert np.all(clipped >= bounds[:, 0]) and np.all(clipped <= bounds[:, 1])
        inside = (free >= bounds[:, 0]) & (free <= bounds[:, 1])
        assert np.array_equal(clipped[inside], free[inside])


def test_held_parameters_ignore_the_camera_and_the_others_ignore_the_held_values():
    rng = np.random.default_rng(RNG_SEED + 2)
    for _ in range(50):
        x, anchor, bounds = random_case(rng)
        hold = rng.random(len(x)) < 0.4
        held = rng.uniform(bounds[:, 0], bounds[:, 1])
        gain = rng.uniform(0, 2)
        a = correct_pose(x, anchor, gain, hold, held, bounds)
        other_live = rng.uniform(bounds[:, 0], bounds[:, 1])
        b = correct_pose(other_live, anchor, gain, hold, held, bounds)
        assert np.array_equal(a[hold], held[hold]) and np.array_equal(b[hold], held[hold])
        other_held = rng.uniform(bounds[:, 0], bounds[:, 1])
        c = correct_pose(x, anchor, gain, hold, other_held, bounds)
        assert np.array_equal(a[~hold], c[~hold])
        assert np.array_equal(a[~hold], correct_pose(x, anchor, gain, bounds=bounds)[~hold])


def test_a_per_parameter_gain():
    x, anchor = np.array([1.0, 1.0]), np.zeros(2)
    assert np.allclose(correct_pose(x, anchor, [0.5, 2.0]), [0.5, 2.0])


def test_correction_values_hold_release_and_change_gain_without_touching_the_original(demo_rig):
    correction = Correction.for_rig(demo_rig, gain=1.0)
    d = len(demo_rig.rest)
    x = np.clip(demo_rig.rest + 0.3, demo_rig.bounds[:, 0], demo_rig.bounds[:, 1])
    assert np.allclose(correction.apply(x), x)
    pose = demo_rig.bounds[:, 1].copy()
    held = correction.holding([0, 2], pose)                 # from a whole pose (a PosingTool's x)
    assert held.hold.sum() == 2 and not correction.hold.any()
    assert held.apply(x)[0] == pose[0] and held.apply(x)[1] == x[1]
    assert held.holding([1], [0.25]).apply(x)[1] == 0.25
    assert not held.released().hold.any()
    assert held.released([0]).hold.tolist() == [False, False, True] + [False] * (d - 3)
    half = held.with_gain(0.5)
    assert half.gain == 0.5 and np.allclose(half.apply(x)[3], demo_rig.rest[3] + 0.5 * (x[3] - demo_rig.rest[3]))


@pytest.mark.parametrize("call, expected", [
    (lambda: correct_pose([0, 1], [0, 0, 0]), "anchor must have length 2, got 3"),
    (lambda: correct_pose([0, 1], [0, 0], hold=[True]), r"hold must be \(2,\) booleans"),
    (lambda: correct_pose([0, 1], [0, 0], hold=[True, False]), "hold needs held"),
    (lambda: correct_pose([0, 1], [0, 0], gain=float("nan")), "gain must be a number, got NaN"),
    (lambda: correct_pose([0, 1], [0, 0], bounds=[[0, 1]]), r"bounds must be \(2, 2\)"),
    (lambda: Correction(np.zeros(3)).holding([5], [1.0]), r"indices must lie in 0..2, got \[5\]"),
    (lambda: Correction(np.zeros(3)).holding([0, 1], [1.0]), "one value per index"),
])
def test_bad_input_is_refused_in_a_sentence(call, expected):
    with pytest.raises(ValueError, match=expected):
        call()


def test_feature_parameters_put_ict_shapes_where_their_names_say(ict15):
    groups = feature_parameters(ict15, ict15.landmarks)
    assert set(groups) == set(FEATURE_LANDMARKS)
    named = {name: [ict15.names[k] for k in ks] for name, ks in groups.items()}
    assert "jawOpen" in named["mouth"]
    assert all(not n.startswith(("brow", "eye")) for n in named["mouth"]), named
    every = np.concatenate(list(groups.values()))
    assert len(every) == len(set(every.tolist()))           # a parameter belongs to one feature at most
