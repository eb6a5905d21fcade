"""The numpy reference kernels pose exactly as the compiled ones, and stand in until those are loaded."""
import subprocess
import sys

import numpy as np
import pytest
from test_solvers import assert_optimal, posing_step

from sketchrig_nb.camera import Camera
from sketchrig_nb.posing import _jit_qp, _kernels, _reference
from sketchrig_nb.posing.correspondence import CameraModel, TargetCurve, _reprojected

EPS = np.finfo(float).eps


def assert_within_ulps(found, expected, scale, ulps):
    """|found - expected| <= ulps * eps * scale, element by element.

    For values from code paths the compiler may vectorise differently (_dot's
    and _dot4's fastmath sums are reassociated to the CPU's vector width, so
    their last bits differ between, say, AVX2 and AVX-512). ``scale`` is the
    magnitude the rounding follows: for a sum, the sum of its terms'
    magnitudes, since terms cancel and an entry near zero has ulps far below
    its rounding error (numpy's per-element assert_array_max_ulp would not do).
    """
    found, expected = np.asarray(found, dtype=float), np.asarray(expected, dtype=float)
    bound = ulps * EPS * np.broadcast_to(scale, found.shape)
    gap = np.abs(found - expected)
    assert found.shape == expected.shape and np.all(gap <= bound), \
        f"off by up to {np.max(gap / (EPS * np.broadcast_to(scale, found.shape))):.3g} eps x scale (allowed {ulps})"


@pytest.fixture(scope="module")
def compiled():
    _kernels.warm_up_in_background().join(timeout=600)
    assert _kernels.COMPILED["pairing"].signatures
    _kernels.use("compiled")                  # an earlier test may have pinned the numpy backend
    assert _kernels.ready()
    return _kernels.COMPILED


@pytest.fixture
def two_curves():
    """Two reference curves and a constraint, as PoseProblem packs them."""
    rng = np.random.default_rng(4)
    camera = Camera.look_at([2.0, 1.0, 30.0], [0, 0, 0], fov=30, width=640, height=480)
    model = CameraModel(camera)
    t = np.linspace(-1, 1, 9)
    first = np.column_stack([4 * t, np.sin(2 * t), 0.3 * t ** 2])
    second = first[::-1] + [0.0, 3.0, 0.5]
    constraint = rng.normal(size=(4, 3))
    points = np.vstack([first, second, constraint])
    basis = rng.normal(size=(len(points), 3, 6)) * 0.2
    targets = [TargetCurve(camera.project(c + [0.0, -1.0, 0.0])[0] + rng.normal(size=(9, 2))) for c in (first, second)]
    knots = np.concatenate([c.s for c in targets])
    pixels = np.concatenate([c.pixels for c in targets])
    tangents = np.concatenate([c.padded_tangents for c in targets])
    bounds = np.array([0, 9, 18], dtype=np.int64), np.array([0, len(targets[0].s), len(knots)], dtype=np.int64)
    args = (model.kernel_args, (*bounds, knots, pixels, tangents), constraint + 0.1)
    return model, targets, points, basis, args


def test_reference_residuals_match_the_compiled_kernel_and_the_readable_pairing(compiled, two_curves):
    model, targets, points, basis, args = two_curves
    out = {}
    for name, kernel in (("compiled", compiled["curve_residuals"]), ("reference", _reference.curve_residuals)):
        residual, d_residual = np.empty((len(points), 3)), np.empty_like(basis)
        kernel(points, basis, *args, (residual, d_residual, np.empty((len(points), _kernels.WORK_COLUMNS))))
        out[name] = residual, d_residual
    np.testing.assert_allclose(out["reference"][0], out["compiled"][0], atol=1e-12)
    np.testing.assert_allclose(out["reference"][1], out["compiled"][1], atol=1e-10)
    # The first curve's rows are correspondence._reprojected's (an independent transcription).
    found, d_found = _reprojected(model, targets[0], points[:9], basis[:9])
    np.testing.assert_allclose(out["reference"][0][:9], points[:9] - found, atol=1e-12)
    np.testing.assert_allclose(out["reference"][1][:9], basis[:9] - d_found, atol=1e-10)
    np.testing.assert_allclose(out["reference"][0][18:], points[18:] - args[-1], atol=0)
    batch = np.stack([points, points + 0.05])
    np.testing.assert_allclose(_reference.curve_distances(batch, *args), compiled["curve_distances"](batch, *args),
                               atol=1e-12)


def test_the_jacobian_from_a_pass_without_it_is_the_jacobian_of_a_pass_with_it(compiled, two_curves):
    """curve_jacobian differentiates later, from the workspace, what curve_residuals paired: the same bits."""
    _, _, points, basis, args = two_curves
    for residuals, jacobian in ((compiled["curve_residuals"], compiled["curve_jacobian"]),
                                (_reference.curve_residuals, _reference.curve_jacobian)):
        residual, d_residual = np.empty((len(points), 3)), np.empty_like(basis)
        residuals(points, basis, *args, (residual, d_residual, np.empty((len(points), _kernels.WORK_COLUMNS))))
        alone, none = np.empty((len(points), 3)), np.empty((len(points), 3, 0))
        work = np.full((len(points), _kernels.WORK_COLUMNS), np.nan)
        residuals(points, none, *args, (alone, none, work))
        later = np.full_like(basis, np.nan)
        jacobian(points, basis, *args, (work, later))
        assert np.array_equal(alone, residual) and np.array_equal(later, d_residual)


def test_reference_normal_equations_match(compiled):
    rng = np.random.default_rng(2)
    residual, jacobian, weights = rng.normal(size=(20, 3)), rng.normal(size=(20, 3, 7)), rng.uniform(0.1, 2, 20)
    for a, b in zip(_reference.normal_equations(residual, jacobian, weights, 1e-6),
                    compiled["normal_equations"](residual, jacobian, weights, 1e-6, np.arange(7), np.ones(7))):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_linear_points_are_the_basis_product_and_skip_nothing_but_zeros(compiled):
    """P0 + A x for a batch: the reference's BLAS product, and a pose of zeros gives P0 exactly."""
    rng = np.random.default_rng(8)
    base, by_parameter = rng.normal(size=579), rng.normal(size=(27, 579))
    poses = rng.uniform(-1, 1, size=(5, 27))
    poses[1, ::3] = 0.0                                  # skipped parameters must not change the rest
    poses[2] = 0.0
    found = compiled["linear_points"](base, by_parameter, poses)
    assert found.shape == (5, 579)
    np.testing.assert_allclose(found, _reference.linear_points(base, by_parameter, poses), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(found[1], base + poses[1] @ by_parameter, rtol=1e-12, atol=1e-12)
    assert np.array_equal(found[2], base)


def test_a_linear_problems_points_are_its_rigs_deformed_curve_points(compiled, demo15):
    """PoseProblem reads the layout's A^T (by parameter) as the rig deforms: one pose and a batch."""
    from sketchrig_nb import datasets
    from sketchrig_nb.posing.problem import PoseProblem
    from sketchrig_nb.surface import Surface, project_stroke
    camera = datasets.demo_camera(640, 480)
    ids = datasets.demo_face_features()["lower_lip"]
    curve = project_stroke(Surface(demo15.rest_vertices, demo15.faces), camera,
                           camera.project(demo15.rest_vertices[ids])[0])
    target = camera.project(curve.points_from_subset(demo15.deform(demo15.rest, curve.vertex_ids)))[0]
    problem = PoseProblem(demo15, camera, [curve], [target + [0.0, 3.0]], (), demo15.rest)
    poses = np.random.default_rng(3).uniform(0, 1, size=(3, demo15.n_params))
    for x in poses:
        deformed = curve.points_from_subset(demo15.deform(x, curve.vertex_ids))
        np.testing.assert_allclose(problem.curve_points(x), deformed, atol=1e-12)
    energies = problem.curve_energies(poses)
    np.testing.assert_allclose(energies[:, 0], [problem.energy(x) for x in poses], rtol=1e-12)
    # The kernel does not check bounds: a pose of the wrong length is refused before it.
    for bad in (np.zeros(demo15.n_params + 3), np.zeros(demo15.n_params - 1)):
        with pytest.raises(ValueError, match="parameters"):
            problem.curve_points(bad)
    with pytest.raises(ValueError, match="parameters"):
        problem.curve_energies(np.zeros((2, demo15.n_params + 1)))
    with pytest.raises(ValueError, match="x_start"):
        PoseProblem(demo15, camera, [curve], [target + [0.0, 3.0]], (), np.zeros(demo15.n_params + 2))


def test_normal_equations_take_a_negated_column_from_its_pair(compiled):
    """A column exactly minus another (an offset's -x after +x) given as that one's, with a sign, is not multiplied
    out: its row of H and entry of g are its partner's negated, to the bit, and H and g are those of multiplying
    it out to a few ulps (irls._columns passes such pairs)."""
    rng = np.random.default_rng(11)
    residual, weights = rng.normal(size=(193, 3)), rng.uniform(0.1, 2, 193)
    jacobian = rng.normal(size=(193, 3, 12))
    jacobian[:40, :, 8] = 0.0                           # zeros on the rows a feature's offset does not move
    jacobian[:, :, 5], jacobian[:, :, 9] = -jacobian[:, :, 4], -jacobian[:, :, 8]
    own = np.array([0, 1, 2, 3, 4, 6, 7, 8, 10, 11])
    source = np.array([0, 1, 2, 3, 4, 4, 5, 6, 7, 7, 8, 9])
    sign = np.where(np.isin(np.arange(12), own), 1.0, -1.0)
    found = compiled["normal_equations"](residual, np.ascontiguousarray(jacobian[:, :, own]), weights, 1e-10,
                                         source, sign)
    multiplied = compiled["normal_equations"](residual, jacobian, weights, 1e-10, np.arange(12), np.ones(12))
    # Taken from the pair: the same product times -1, an exact IEEE negation, so to the bit.
    hessian, gradient = found
    for p, partner in ((5, 4), (9, 8)):
        others = np.setdiff1d(np.arange(12), [p, partner])
        assert np.array_equal(hessian[p, others], -hessian[partner, others]) and gradient[p] == -gradient[partner]
        assert hessian[p, p] == hessian[partner, partner]
    # Multiplied out, the products fall to _dot4 and _dot in other groupings, which reassociate their sums by
    # the CPU's vector width (under 1 eps x scale apart on AVX2, 1.9 at most over 300 seeds): 4 ulps of each
    # sum's terms' magnitudes, sum_r |a_r b_r|, an explicit atol, as the off-diagonal terms cancel.
    rows = np.abs(jacobian * np.sqrt(weights)[:, None, None]).reshape(-1, 12)
    magnitudes = rows.T @ rows, rows.T @ np.abs(residual * np.sqrt(weights)[:, None]).ravel()
    for a, b, scale in zip(found, multiplied, magnitudes):
        assert_within_ulps(a, b, scale, ulps=4)
    reference = _reference.normal_equations(residual, jacobian, weights, 1e-10)
    for a, b in zip(found, reference):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-10)


def test_a_problem_finds_the_offsets_negated_columns(demo15):
    """with_offsets' one-sided +x/-x and +y/-y shifts are found as pairs; the rig's own shapes are not."""
    from sketchrig_nb import datasets
    from sketchrig_nb.posing.problem import PoseProblem
    from sketchrig_nb.surface import Surface, project_stroke
    from sketchrig_nb.video.offsets import with_offsets
    camera = datasets.demo_camera(640, 480)
    surface = Surface(demo15.rest_vertices, demo15.faces)
    features = datasets.demo_face_features()
    references = {name: project_stroke(surface, camera, camera.project(demo15.rest_vertices[features[name]])[0])
                  for name in ("upper_lip", "lower_lip")}
    rig, moved = with_offsets(demo15, references, {"mouth": ("upper_lip", "lower_lip")}, camera)
    targets = [camera.project(c.points_from_subset(rig.deform(rig.rest, c.vertex_ids)))[0] for c in moved.values()]
    problem = PoseProblem(rig, camera, list(moved.values()), targets, (), rig.rest)
    d = demo15.n_params
    everything = np.arange(rig.n_params)
    found = problem.negated_columns(everything)
    assert found[d + 1] == d and found[d + 3] == d + 2 and found[d] == d and found[d + 2] == d + 2
    # Every pair found is exact (the demo face's left and right jaw shapes are too, on the lips), no other is.
    basis = problem.curve_jacobian(rig.rest)
    for p in range(1, rig.n_params):
        exact = np.array_equal(basis[:, :, p], -basis[:, :, p - 1]) and found[p - 1] == p - 1
        assert (found[p] == p - 1) == exact and found[p] in (p, p - 1)
    # Without the +x, its -x has no partner before it; the +y/-y pair stays.
    without = problem.negated_columns(np.delete(everything, d))
    assert without[d] == d and without[d + 2] == d + 1
    # The premise, through the re-projected pairing: the residual Jacobian's -x column is exactly minus the +x's.
    x = rig.rest.copy()
    x[:d] = np.random.default_rng(4).uniform(0, 0.3, d)
    x[d] = 0.2
    _, d_residual = problem.residuals(x, everything)
    assert np.array_equal(d_residual[:, :, d + 1], -d_residual[:, :, d])
    assert np.array_equal(d_residual[:, :, d + 3], -d_residual[:, :, d + 2])


def test_poses_with_the_negated_pairs_taken_as_their_partners_are_the_poses_multiplied_out(demo15, monkeypatch):
    """pose() on a rig with offsets (the staged video prior): IRLS with irls._columns and with every column its own
    give the same poses, to rounding (the normal equations agree to a few ulps, not to the bit, on AVX2)."""
    from sketchrig_nb import datasets
    from sketchrig_nb.posing import irls, pose
    from sketchrig_nb.surface import Surface, project_stroke
    from sketchrig_nb.video.offsets import with_offsets
    from sketchrig_nb.video.sequence import VIDEO_PRIOR
    camera = datasets.demo_camera(640, 480)
    surface = Surface(demo15.rest_vertices, demo15.faces)
    features = datasets.demo_face_features()
    names = ("upper_lip", "lower_lip", "brow_L")
    references = {n: project_stroke(surface, camera, camera.project(demo15.rest_vertices[features[n]])[0])
                  for n in names}
    rig, moved = with_offsets(demo15, references, {"mouth": names[:2], "brow": names[2:]}, camera)
    rng = np.random.default_rng(9)
    curves = list(moved.values())

    def poses():
        found = []
        for _ in range(4):
            truth = rig.rest.copy()
            truth[:demo15.n_params] = rng.uniform(0, 0.4, demo15.n_params) * (rng.random(demo15.n_params) < 0.3)
            targets = [camera.project(c.points_from_subset(rig.deform(truth, c.vertex_ids)))[0]
                       + rng.normal(0, 0.8, (len(c), 2)) + [1.5, -1.0] for c in curves]
            found.append(pose(rig, camera, curves, targets, prior=VIDEO_PRIOR).x)
        return np.array(found)

    state = rng.bit_generator.state
    paired = poses()
    rng.bit_generator.state = state
    monkeypatch.setattr(irls, "_columns", lambda problem, active: (np.asarray(active), np.arange(len(active)),
                                                                    np.ones(len(active))))
    # The normal equations' few-ulp differences (see above) pass through each IRLS step's solve, amplified by its
    # conditioning: 26 eps here on AVX2, 132 at most over 12 seeds. An explicit atol on the
    # parameters' unit range (per-element ulps mean nothing for weights near 0): 256 eps, about 6e-14.
    assert_within_ulps(poses(), paired, scale=1.0, ulps=256)


def test_normal_equations_in_fours_are_one_product_at_a_time(compiled):
    """_dot4 and _dot2x4 form _dot's sums; the face's size (193 points, 27 parameters) and a strided Jacobian agree
    too, and so do odd and even counts of columns (the 2 x 4 tiles leave an odd last row to _dot4)."""
    from sketchrig_nb.posing._jit_pairing import _dot, _dot2x4, _dot4
    rng = np.random.default_rng(5)
    a, *b = rng.normal(size=(5, 579))
    # The two loops reassociate by the CPU's vector width (2 ulps of the value, 0.18 eps x scale, apart on AVX2;
    # 0.5 at most over 200 seeds): 4 ulps of sum_r |a_r b_r|, an explicit atol, as the terms cancel (the sums
    # are ~30, their terms' magnitudes ~460).
    assert_within_ulps(_dot4(a, *b), [_dot(a, column) for column in b], np.abs(a) @ np.abs(np.array(b)).T, ulps=4)
    rows = np.array([a, rng.normal(size=579)])
    assert_within_ulps(_dot2x4(*rows, *b), [_dot(row, column) for row in rows for column in b],
                       (np.abs(rows) @ np.abs(np.array(b)).T).ravel(), ulps=4)
    for size in (26, 27, 33):
        residual, weights = rng.normal(size=(61, 3)), rng.uniform(0.1, 2, 61)
        jacobian = rng.normal(size=(61, 3, size))
        hessian, gradient = compiled["normal_equations"](residual, jacobian, weights, 1e-10, np.arange(size),
                                                         np.ones(size))
        reference = _reference.normal_equations(residual, jacobian, weights, 1e-10)
        for found, expected in zip((hessian, gradient), reference):
            np.testing.assert_allclose(found, expected, rtol=1e-12, atol=1e-10)
        assert np.array_equal(hessian, hessian.T)
    residual, weights = rng.normal(size=(193, 3)), rng.uniform(0.1, 2, 193)
    strided = rng.normal(size=(193, 3, 54))[:, :, ::2]
    hessian, gradient = compiled["normal_equations"](residual, strided, weights, 1e-10, np.arange(27), np.ones(27))
    rows = (strided * np.sqrt(weights)[:, None, None]).reshape(-1, 27)
    expected = rows.T @ rows
    expected[np.diag_indices(27)] += 1e-10 * np.trace(expected) / 27
    np.testing.assert_allclose(hessian, expected, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(gradient, rows.T @ (residual * np.sqrt(weights)[:, None]).ravel(), rtol=1e-12,
                               atol=1e-10)
    assert np.array_equal(hessian, hessian.T)


@pytest.mark.parametrize("seed", range(4))
def test_reference_box_qp_is_optimal_and_agrees(compiled, seed):
    rng = np.random.default_rng(seed)
    d = 40
    hessian, gradient = posing_step(rng.normal(size=(20, d)), rng)
    lo, hi = -rng.uniform(0, 1, d), rng.uniform(0, 1, d)
    x = _reference.box_qp(hessian, gradient, (lo, hi), np.empty(0), 3 * d + 10)
    assert_optimal(hessian, gradient, lo, hi, x)
    y = compiled["box_qp"](hessian, gradient, (lo, hi), np.empty(0), 3 * d + 10)
    value = lambda z: 0.5 * z @ hessian @ z + gradient @ z  # noqa: E731
    assert abs(value(x) - value(y)) <= 1e-9 * abs(value(y))


def test_a_pose_with_the_reference_kernels_is_the_compiled_pose(compiled, demo15):
    from sketchrig_nb import datasets
    from sketchrig_nb.posing import pose
    from sketchrig_nb.surface import Surface, project_stroke
    camera = datasets.demo_camera(640, 480)
    ids = datasets.demo_face_features()["lower_lip"]
    curve = project_stroke(Surface(demo15.rest_vertices, demo15.faces), camera,
                           camera.project(demo15.rest_vertices[ids])[0])
    x_true = np.zeros(demo15.n_params)
    x_true[[0, 3, 7]] = 0.6
    target = camera.project(curve.points_from_subset(demo15.deform(x_true, curve.vertex_ids)))[0]
    results = {}
    for backend in ("reference", "compiled"):
        _kernels.use(backend)
        results[backend] = pose(demo15, camera, curve, target)
    assert _kernels.ready()
    np.testing.assert_allclose(results["reference"].x, results["compiled"].x, atol=1e-8)
    assert results["reference"].energy == pytest.approx(results["compiled"].energy, rel=1e-8, abs=1e-12)


def test_a_backend_switch_between_evaluating_and_differentiating_keeps_the_jacobian(compiled, demo15):
    """IRLS evaluates a step, then differentiates it; the warm-up may switch kernels in between: a problem keeps
    the kernels it was built with."""
    from sketchrig_nb import datasets
    from sketchrig_nb.posing.problem import PoseProblem
    from sketchrig_nb.surface import Surface, project_stroke
    camera = datasets.demo_camera(640, 480)
    ids = datasets.demo_face_features()["lower_lip"]
    curve = project_stroke(Surface(demo15.rest_vertices, demo15.faces), camera,
                           camera.project(demo15.rest_vertices[ids])[0])
    target = camera.project(curve.points_from_subset(demo15.deform(np.full(demo15.n_params, 0.3),
                                                                   curve.vertex_ids)))[0]
    x, active = np.full(demo15.n_params, 0.2), np.arange(demo15.n_params)
    expected = PoseProblem(demo15, camera, [curve], [target], (), demo15.rest).residuals(x, active)[1]
    try:
        for first, then in (("reference", "compiled"), ("compiled", "reference")):
            _kernels.use(first)
            problem = PoseProblem(demo15, camera, [curve], [target], (), demo15.rest)
            residual, state = problem.evaluate(x)
            _kernels.use(then)
            assert problem.kernels.name == first and _kernels.current().name == then
            np.testing.assert_allclose(problem.jacobian_from(state, active), expected, atol=1e-10)
    finally:                     # a failure must not leave the rest of the session on numpy's kernels
        _kernels.use("compiled")


def test_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="'compiled' or 'reference'"):
        _kernels.use("gpu")


def test_a_new_process_poses_at_once_and_switches_when_compiled(tmp_path):
    # An empty compile cache: the first pose may not wait for numba.
    code = (
        "import time, numpy as np\n"
        "from sketchrig_nb.posing import _kernels, _reference\n"
        "hessian = np.eye(3); gradient = -np.ones(3)\n"
        "start = time.perf_counter()\n"
        "x = _kernels.current().box_qp(hessian, gradient, (np.zeros(3), np.full(3, 0.5)), np.empty(0), 10)\n"
        "first = time.perf_counter() - start\n"
        "assert _kernels.state == 'reference' and np.allclose(x, 0.5), (_kernels.state, x)\n"
        "_kernels.warm_up_in_background().join(600)\n"
        "assert _kernels.ready() and _kernels.current() is _kernels.COMPILED_KERNELS, _kernels.state\n"
        "print(first)\n"
    )
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout.strip()) < 1.0
    assert any(tmp_path.rglob("*.nbi")), "the child process did not fill the cache"


@pytest.mark.parametrize("seed", range(3))
def test_growing_active_set_solves_large_rank_deficient_steps(compiled, seed):
    # 150 parameters seen through 60 residual rows, at the lower bound (a step from rest):
    # the large-rig case the growing method is for; it must finish, and be optimal.
    rng = np.random.default_rng(seed)
    d = 150
    hessian, gradient = posing_step(rng.normal(size=(60, d)) * (rng.uniform(size=(60, d)) < 0.2), rng)
    lo, hi = np.zeros(d), rng.uniform(0.2, 1, d)
    x, done = _jit_qp._growing(hessian, gradient, lo, hi, 3 * d + 10, _jit_qp.GROWING_MAX_FREE)
    assert done
    assert_optimal(hessian, gradient, lo, hi, x)
    found = _kernels.COMPILED_KERNELS.box_qp(hessian, gradient, (lo, hi), np.empty(0), 3 * d + 10)
    assert_optimal(hessian, gradient, lo, hi, found)


def test_each_points_target_segment_is_the_bisections(compiled):
    """The pairing walks on from the last point's segment: the segment bisection (bisect_right - 1, clamped) finds,
    also for arc-length fractions exactly on knots, repeated, and at the ends."""
    from sketchrig_nb.posing._jit_pairing import _S, _SEGMENT, _segment
    camera = Camera.look_at([0.0, 0.0, 30.0], [0, 0, 0], fov=30, width=640, height=480)
    model = CameraModel(camera)
    # Points evenly spaced on a line through the image: fractions 0, 1/8, ..., 1; two of them coincide.
    t = np.array([0, 1, 2, 2, 3, 4, 5, 6, 7, 8]) / 8.0
    points = np.column_stack([-4 + 8 * t, 0.5 * t, np.zeros_like(t)])
    for stroke in (np.column_stack([np.linspace(100, 500, 5), np.full(5, 200.0)]),         # knots 0, 1/4, ... 1
                   np.column_stack([np.linspace(100, 500, 17), np.linspace(200, 260, 17)])):
        target = TargetCurve(stroke)
        residual, work = np.empty((len(points), 3)), np.empty((len(points), _kernels.WORK_COLUMNS))
        none = np.empty((len(points), 3, 0))
        compiled["pairing"](points, none, model.kernel_args, target.kernel_args, (residual, none, work))
        s = np.clip(work[:, _S], 0, 1)
        assert s[0] == 0 and s[-1] == 1 and s[2] == s[3]
        assert [int(k) for k in work[:, _SEGMENT]] == [_segment(target.s, v) for v in s]


def test_a_non_linear_rigs_pose_compiles_nothing_after_the_warm_up(compiled):
    """A sketched rig's first pose waits for no compiler (issue 25: it took 8 s).

    Its Jacobian comes from central differences, and picking the active
    columns of it gave a strided array: to numba another signature than the
    warm-up's, compiled on the spot. Every kernel call must reuse a warmed-up one.
    """
    from test_sketch_rig import CAMERA, grid, plane_deformer, px

    from sketchrig_nb.posing import pose
    from sketchrig_nb.rigs.sketch import SketchRig
    from sketchrig_nb.surface import Surface, project_stroke

    bend = plane_deformer(0.0, 30, name="bend", bend=True, interpolation="rotation")[0]
    rig = SketchRig(*grid(), [bend, plane_deformer(2.0, -20, name="right")[0]])
    assert not rig.is_linear
    before = {name: len(kernel.signatures) for name, kernel in compiled.items()}
    # Along both deformers: two active columns, the case that picked a strided array.
    stroke = px(np.column_stack([np.linspace(-0.6, 2.6, 30), np.zeros(30), np.zeros(30)]))
    reference = project_stroke(Surface(rig.rest_vertices, rig.faces), CAMERA, stroke)
    pose(rig, CAMERA, reference, stroke + [0.0, 12.0])
    after = {name: len(kernel.signatures) for name, kernel in compiled.items()}
    assert after == before, {name: compiled[name].signatures[before[name]:] for name in after
                             if after[name] != before[name]}
