"""BlendShapeRig: neutral + sum_k x_k delta_k, fast subsets."""
import numpy as np

from sketchrig_nb.rigs import BlendShapeRig


def test_rest_pose_leaves_the_mesh_unchanged(demo_rig):
    np.testing.assert_array_equal(demo_rig.deform(demo_rig.rest), demo_rig.rest_vertices)


def test_full_and_subset_evaluation_agree(demo_rig, rng):
    x = rng.uniform(0, 1, demo_rig.n_params)
    ids = rng.choice(demo_rig.n_vertices, 300, replace=False)
    exact = demo_rig.rest_vertices[ids] + np.einsum("dvc,d->vc", demo_rig.deltas[:, ids], x)
    np.testing.assert_allclose(demo_rig.deform(x, ids), exact, rtol=0, atol=1e-12)
    # The full mesh sums in float32: within 1e-6 of the largest displacement.
    scale = np.abs(demo_rig.deltas).max()
    np.testing.assert_allclose(demo_rig.deform(x)[ids], exact, rtol=0, atol=1e-6 * scale * demo_rig.n_params)


def test_sparse_weights_use_only_their_shapes(demo_rig):
    x = np.zeros(demo_rig.n_params)
    x[demo_rig.names.index("jawOpen")] = 0.5
    expected = demo_rig.rest_vertices + 0.5 * demo_rig.deltas[demo_rig.names.index("jawOpen")]
    np.testing.assert_allclose(demo_rig.deform(x), expected, atol=1e-6)


def test_deform_is_linear(demo_rig, rng):
    a, b = rng.uniform(0, 0.5, (2, demo_rig.n_params))
    ids = np.arange(0, demo_rig.n_vertices, 7)
    rest = demo_rig.rest_vertices[ids]
    combined = demo_rig.deform(a + b, ids) - rest
    np.testing.assert_allclose(combined, (demo_rig.deform(a, ids) - rest) + (demo_rig.deform(b, ids) - rest),
                               atol=1e-12)


def test_subset_rig_and_influence(demo_rig):
    sub = demo_rig.subset(["jawOpen", "eyeBlink_L"])
    assert sub.names == ("jawOpen", "eyeBlink_L")
    reach = sub.influence(np.arange(sub.n_vertices))
    assert np.all(reach > 0)


def test_arrays_are_read_only(demo_rig):
    for array in (demo_rig.rest_vertices, demo_rig.deltas, demo_rig.faces):
        assert not array.flags.writeable
    assert isinstance(demo_rig, BlendShapeRig)


def test_a_rig_of_no_shapes_is_just_the_mesh():
    rig = BlendShapeRig(np.eye(3), np.zeros((0, 3, 3)), [[0, 1, 2]], [])
    np.testing.assert_array_equal(rig.deform(np.zeros(0)), np.eye(3))
