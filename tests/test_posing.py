"""Posing (paper §3.1): eq. 2 + eq. 3, the simplex, the IRLS solver, cleanup, correspondence."""
import numpy as np
import pytest

from sketchrig_nb.datasets import demo_camera, demo_face_features
from sketchrig_nb.posing import DEFAULT_CLEANUP_THRESHOLD, PoseProblem, pose
from sketchrig_nb.posing.cleanup import cleanup as _cleanup
from sketchrig_nb.posing.pricing import plain_pricing
from sketchrig_nb.posing.regularisation import Regularisation as _Regularisation
from sketchrig_nb.rigs import BlendShapeRig, Rig
from sketchrig_nb.surface import Surface, project_stroke


def feature_curve(rig, camera, name, vertices=None):
    """A reference curve drawn along a named feature of the demo face."""
    vertices = rig.rest_vertices if vertices is None else vertices
    ids = demo_face_features()[name]
    stroke = camera.project(vertices[ids])[0]
    return project_stroke(Surface(vertices, rig.faces), camera, stroke)


def target_from_pose(rig, camera, curve, x):
    """The stroke a person would draw: the reference's anchors posed at x, projected.

    Evaluated on the curve's own vertices (the exact float64 path posing uses).
    """
    return camera.project(curve.points_from_subset(rig.deform(x, curve.vertex_ids)))[0]


def image_error(rig, camera, curve, x_found, target):
    """Mean pixel distance of the posed anchors from where the known pose puts them."""
    found = camera.project(curve.points_from_subset(rig.deform(x_found, curve.vertex_ids)))[0]
    return float(np.linalg.norm(found - target, axis=1).mean())


def random_pose(rng, rig, active_fraction=0.6, high=0.8):
    x = rng.uniform(0.0, high, rig.n_params)
    return x * (rng.uniform(size=rig.n_params) < active_fraction)


@pytest.fixture(scope="module")
def camera():
    return demo_camera(640, 480)


@pytest.fixture(scope="module")
def lower_lip(demo15, camera):
    return feature_curve(demo15, camera, "lower_lip")


def test_energy_is_zero_at_the_true_pose(demo15, camera, lower_lip, rng):
    x_true = random_pose(rng, demo15)
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    problem = PoseProblem(demo15, camera, lower_lip, target, (), demo15.rest.copy())
    assert problem.energy(x_true) < 1e-9 * problem.scale
    assert problem.energy(demo15.rest) > 1e-3 * problem.scale


def test_energy_is_the_papers_sum_of_distances(demo15, camera, lower_lip):
    target = camera.project(lower_lip.points(demo15.rest_vertices))[0] + [0.0, 12.0]
    problem = PoseProblem(demo15, camera, lower_lip, target, (), demo15.rest.copy(), correspondence="fixed")
    x = np.full(demo15.n_params, 0.2)
    points = lower_lip.points_from_subset(demo15.deform(x, lower_lip.vertex_ids))
    expected = np.linalg.norm(points - problem.fixed, axis=1).sum()   # eq. 2
    assert problem.energy(x) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("trial", range(4))
def test_recovers_known_demo_poses_to_under_a_pixel(demo15, camera, lower_lip, trial):
    rng = np.random.default_rng(100 + trial)
    x_true = random_pose(rng, demo15)
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    result = pose(demo15, camera, lower_lip, target, tol=1e-10)
    error = image_error(demo15, camera, lower_lip, result.x, target)
    assert error < 1.0, f"posed lip is {error:.2f} px off the drawn target"
    assert np.all(result.x >= demo15.bounds[:, 0]) and np.all(result.x <= demo15.bounds[:, 1])


def test_default_settings_need_few_evaluations(demo15, camera, lower_lip, rng):
    """Milliseconds, not seconds: a handful of QP steps where the simplex needs hundreds of evaluations."""
    x_true = random_pose(rng, demo15)
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    # The solver's own cost: prior=None (the artist prior adds stages of its own, see test_person_strokes).
    fast = pose(demo15, camera, lower_lip, target, prior=None)
    paper = pose(demo15, camera, lower_lip, target, solver="simplex")
    assert fast.nit <= 10 and fast.nfev <= 60
    assert paper.nfev > 5 * fast.nfev
    assert fast.energy <= paper.energy * 1.01 + 1e-9
    assert image_error(demo15, camera, lower_lip, fast.x, target) < 1.0


@pytest.mark.parametrize("seed", range(4))
def test_an_exact_fit_is_reached_in_a_few_steps(demo15, camera, lower_lip, seed):
    # Poses of shapes that move the lower lip can be fitted exactly; opposing
    # shapes (mouthLeft with mouthRight, the smiles with the frowns) make the
    # problem ill-conditioned, which must not slow IRLS to a crawl.
    rng = np.random.default_rng(seed)
    moving = [demo15.names.index(n) for n in ("jawOpen", "mouthSmile_L", "mouthSmile_R", "mouthFrown_L",
                                              "mouthLeft", "mouthRight")]
    x_true = np.zeros(demo15.n_params)
    x_true[moving] = rng.uniform(0.1, 0.7, len(moving))
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    # IRLS's own convergence: prior=None (the artist prior stops at a hand's accuracy, half a pixel).
    result = pose(demo15, camera, lower_lip, target, cleanup=False, prior=None)
    problem = PoseProblem(demo15, camera, lower_lip, target, (), demo15.rest.copy())
    assert result.energy < 1e-6 * problem.scale
    assert result.nit <= 8


def test_paper_simplex_lowers_the_energy(demo15, camera, lower_lip, rng):
    x_true = random_pose(rng, demo15)
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    problem = PoseProblem(demo15, camera, lower_lip, target, (), demo15.rest.copy(), correspondence="fixed")
    result = pose(demo15, camera, lower_lip, target, solver="simplex", correspondence="fixed", cleanup=False)
    assert result.energy < problem.energy(demo15.rest)
    assert result.energy == pytest.approx(problem.energy(result.x))
    assert "tolerance 0.05" in result.message


def test_reprojected_correspondence_beats_the_fixed_one(demo15, camera, lower_lip, rng):
    x_true = random_pose(rng, demo15, high=1.0)
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    fixed = pose(demo15, camera, lower_lip, target, correspondence="fixed", tol=1e-10)
    repaired = pose(demo15, camera, lower_lip, target, tol=1e-10)
    assert image_error(demo15, camera, lower_lip, repaired.x, target) <= \
        image_error(demo15, camera, lower_lip, fixed.x, target) + 1e-6


def test_reversed_target_stroke_gives_the_same_pose(demo15, camera, lower_lip, rng):
    target = target_from_pose(demo15, camera, lower_lip, random_pose(rng, demo15))
    forward = pose(demo15, camera, lower_lip, target)
    backward = pose(demo15, camera, lower_lip, target[::-1])
    np.testing.assert_allclose(forward.x, backward.x, atol=1e-6)


def test_cleanup_resets_a_parameter_that_does_not_move_the_curve(demo15, camera, lower_lip, rng):
    # A "leak": a shape that moves the lip by 1e-5 cm (as ICT's brow shapes leak into the lips).
    leak = np.zeros_like(demo15.deltas[0])
    leak[lower_lip.vertex_ids] = 1e-5
    rig = BlendShapeRig(demo15.rest_vertices, np.concatenate([demo15.deltas, leak[None]]), demo15.faces,
                        demo15.names + ("leak",))
    x_true = np.append(random_pose(rng, demo15), 0.0)
    target = target_from_pose(rig, camera, lower_lip, x_true)
    problem = PoseProblem(rig, camera, lower_lip, target, (), rig.rest.copy())
    found = pose(rig, camera, lower_lip, target, cleanup=False).x
    dirty = found.copy()
    dirty[-1] = 0.7          # what a solver may leave behind: a blink or brow raise in a lip pose
    cleaned, reset, _ = _cleanup(problem, plain_pricing(problem), dirty, problem.energy(dirty), rig.rest.copy(),
                                 threshold=DEFAULT_CLEANUP_THRESHOLD)
    assert rig.n_params - 1 in reset and cleaned[-1] == 0.0
    # Parameters that matter for the curve are kept.
    assert cleaned[rig.names.index("jawOpen")] == pytest.approx(dirty[rig.names.index("jawOpen")])
    assert problem.energy(cleaned) - problem.energy(dirty) < DEFAULT_CLEANUP_THRESHOLD * problem.scale * len(lower_lip)
    # And through pose(): the leak never survives cleanup.
    assert pose(rig, camera, lower_lip, target).x[-1] == 0.0


def test_constraint_curves_stay_in_place(demo15, camera, lower_lip):
    """Eq. 3: an upper-lip constraint keeps the upper lip where it was while the lower lip moves."""
    upper = feature_curve(demo15, camera, "upper_lip")
    wanted = np.zeros(demo15.n_params)
    wanted[demo15.names.index("mouthPucker")] = 0.9
    wanted[demo15.names.index("mouthSmile_L")] = 0.5
    target = target_from_pose(demo15, camera, lower_lip, wanted)
    free = pose(demo15, camera, lower_lip, target)
    held = pose(demo15, camera, lower_lip, target, constraints=[upper], constraint_weight=5.0)

    def moved(x):
        return np.linalg.norm(upper.points(demo15.deform(x)) - upper.points(demo15.rest_vertices), axis=1).mean()
    assert moved(free.x) > 0.05, "the unconstrained pose should move the upper lip"
    assert moved(held.x) < 0.5 * moved(free.x)


def test_callback_sees_progress_and_can_stop(demo15, camera, lower_lip, rng):
    target = target_from_pose(demo15, camera, lower_lip, random_pose(rng, demo15))
    seen = []

    def callback(intermediate):
        seen.append(intermediate.energy)
        raise StopIteration

    for solver in ("irls", "simplex"):
        seen.clear()
        result = pose(demo15, camera, lower_lip, target, solver=solver, callback=callback)
        assert len(seen) == 1 and "callback" in result.message and not result.success


def test_warm_start_at_the_answer_stays_there(demo15, camera, lower_lip, rng):
    x_true = random_pose(rng, demo15)
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    result = pose(demo15, camera, lower_lip, target, x0=x_true)
    np.testing.assert_allclose(result.x, x_true, atol=1e-9)
    assert result.nit <= 2  # one step to confirm, one more after cleanup returns round-off values


def test_active_parameters_are_found_from_the_rig(demo15, camera, lower_lip, rng):
    target = target_from_pose(demo15, camera, lower_lip, random_pose(rng, demo15))
    result = pose(demo15, camera, lower_lip, target)
    names = {demo15.names[i] for i in result.active}
    assert "jawOpen" in names and "browInnerUp" not in names and "eyeBlink_L" not in names


def test_l2_regularisation_pulls_towards_rest(demo15, camera, lower_lip, rng):
    target = target_from_pose(demo15, camera, lower_lip, random_pose(rng, demo15))
    plain = pose(demo15, camera, lower_lip, target, cleanup=False)
    shrunk = pose(demo15, camera, lower_lip, target, cleanup=False, l2=50.0)
    assert np.abs(shrunk.x).sum() < np.abs(plain.x).sum()


class NonLinear(Rig):
    """A blend-shape rig hidden behind the generic (finite-difference) path."""

    def __init__(self, rig):
        self.inner = rig
        self.names, self.rest, self.bounds = rig.names, rig.rest, rig.bounds
        self.faces, self.rest_vertices = rig.faces, rig.rest_vertices

    def _deform(self, x, vertex_ids):
        return self.inner._deform(x, vertex_ids)


def test_generic_rigs_are_posed_through_finite_differences(demo15, camera, lower_lip, rng):
    rig = NonLinear(demo15)
    x_true = random_pose(rng, demo15)
    target = target_from_pose(rig, camera, lower_lip, x_true)
    result = pose(rig, camera, lower_lip, target)
    assert image_error(rig, camera, lower_lip, result.x, target) < 1.0


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(target=np.zeros((1, 2))), ValueError, "at least 2"),
    (dict(target=np.array([[1.0, 2.0], [np.nan, 3.0]])), ValueError, "finite"),
    (dict(x0=np.zeros(3)), ValueError, "length 15"),
    (dict(solver="bfgs"), ValueError, "solver"),
    (dict(correspondence="nearest"), ValueError, "correspondence"),
    (dict(reference="lip"), TypeError, "SurfaceCurve"),
    (dict(l2=-1.0), ValueError, "regularisation"),
])
def test_bad_input_is_refused(demo15, camera, lower_lip, kwargs, error, message):
    args = dict(target=camera.project(lower_lip.points(demo15.rest_vertices))[0], reference=lower_lip)
    args.update(kwargs)
    before = demo15.deform(np.full(15, 0.3)).copy()
    with pytest.raises(error, match=message):
        pose(demo15, camera, args.pop("reference"), args.pop("target"), **args)
    np.testing.assert_array_equal(demo15.deform(np.full(15, 0.3)), before)


def test_blendshape_rig_refuses_bad_shapes():
    with pytest.raises(ValueError, match=r"deltas must be \(d, 4, 3\)"):
        BlendShapeRig(np.zeros((4, 3)), np.zeros((2, 5, 3)), [[0, 1, 2]], ["a", "b"])
    with pytest.raises(ValueError, match="lo <= hi"):
        BlendShapeRig(np.zeros((4, 3)), np.zeros((1, 4, 3)), [[0, 1, 2]], ["a"], bounds=[[1.0, 0.0]])
    with pytest.raises(ValueError, match="one name per shape"):
        BlendShapeRig(np.zeros((4, 3)), np.zeros((2, 4, 3)), [[0, 1, 2]], ["a"])


# ------------------------------------------------------------------ ICT face
def ict_curve(rig, camera, landmarks, ids):
    stroke = camera.project(rig.rest_vertices[landmarks[list(ids)]])[0]
    return project_stroke(Surface(rig.rest_vertices, rig.faces), camera, stroke)


@pytest.mark.data
@pytest.mark.parametrize("lip", ["lower", "upper"])
def test_recovers_known_ict_poses_to_under_a_pixel(ict15, ict_landmarks, lip):
    from sketchrig_nb.camera import Camera
    camera = Camera.look_at([0, -5, 60], [0, -5, 0], fov=30, width=640, height=480)
    # Multi-PIE 68: outer lip 48..59; lower lip 54..59 + 48, upper 48..54.
    ids = [54, 55, 56, 57, 58, 59, 48] if lip == "lower" else [48, 49, 50, 51, 52, 53, 54]
    curve = ict_curve(ict15, camera, ict_landmarks, ids)
    rng = np.random.default_rng(7)
    errors = []
    for _ in range(3):
        x_true = random_pose(rng, ict15)
        target = target_from_pose(ict15, camera, curve, x_true)
        result = pose(ict15, camera, curve, target, tol=1e-10)
        errors.append(image_error(ict15, camera, curve, result.x, target))
    assert max(errors) < 1.0, f"ICT {lip} lip: mean pixel errors {np.round(errors, 3)}"


def test_several_pairs_are_posed_together(demo15, camera, lower_lip, rng):
    upper = feature_curve(demo15, camera, "upper_lip")
    brow = feature_curve(demo15, camera, "brow_L")
    x_true = random_pose(rng, demo15)
    curves = [lower_lip, upper, brow]
    targets = [target_from_pose(demo15, camera, c, x_true) for c in curves]
    result = pose(demo15, camera, curves, targets, tol=1e-10)
    for curve, target in zip(curves, targets):
        assert image_error(demo15, camera, curve, result.x, target) < 1.0
    with pytest.raises(ValueError, match="one target stroke per reference"):
        pose(demo15, camera, curves, targets[:2])


def test_search_start_and_anchor_are_separate(demo15, camera, lower_lip, rng):
    """Video frames start at the previous pose but keep constraints and cleanup at rest."""
    x_true = random_pose(rng, demo15)
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    previous = np.clip(x_true + 0.1, 0, 1)
    brow = demo15.names.index("browInnerUp")
    previous[brow] = 0.6                        # moves no lip vertex
    result = pose(demo15, camera, lower_lip, target, x0=previous, anchor=demo15.rest)
    assert result.x[brow] == 0.0, "a parameter that cannot move the curve stays at the anchor, not at x0"
    assert image_error(demo15, camera, lower_lip, result.x, target) < 1.0
    with pytest.raises(ValueError, match="anchor must lie within"):
        pose(demo15, camera, lower_lip, target, anchor=np.full(15, 2.0))


def test_l1_regularisation_lets_parameters_leave_rest(demo15, camera, lower_lip, rng):
    x_true = random_pose(rng, demo15)
    target = target_from_pose(demo15, camera, lower_lip, x_true)
    sparse = pose(demo15, camera, lower_lip, target, l1=1e-3)
    assert np.count_nonzero(sparse.x) > 0
    assert image_error(demo15, camera, lower_lip, sparse.x, target) < 2.0


def test_pose_result_rejects_unknown_fields_and_lists_its_own(demo15, camera, lower_lip):
    target = camera.project(lower_lip.points(demo15.rest_vertices))[0] + [0.0, 6.0]
    result = pose(demo15, camera, lower_lip, target)
    with pytest.raises(AttributeError, match="no field 'enrgy'"):
        result.enrgy  # noqa: B018  (the misspelling is the point)
    fields = dir(result)
    for name in ("x", "energy", "nit", "nfev", "reset", "reset_names", "message", "success", "pixel_error", "time"):
        assert name in fields and getattr(result, name) is result[name]
    assert not hasattr(result, "enrgy")


def test_iteration_and_evaluation_caps_are_what_they_say(demo15, camera, lower_lip):
    target = camera.project(lower_lip.points(demo15.rest_vertices))[0] + [3.0, 14.0]
    capped = pose(demo15, camera, lower_lip, target, max_iterations=1, cleanup=False)
    assert capped.nit == 1 and "maximum number of iterations (1)" in capped.message
    few = pose(demo15, camera, lower_lip, target, max_evaluations=2, cleanup=False)
    assert few.nfev <= 3 and "maximum number of evaluations (2)" in few.message
    simplex = pose(demo15, camera, lower_lip, target, solver="simplex", max_iterations=3, cleanup=False)
    assert simplex.nit == 3 and "iterations" in simplex.message
    assert pose(demo15, camera, lower_lip, target).message == "converged"


def test_auto_prior_is_the_artist_prior_up_to_its_searched_limit(demo15, camera, lower_lip, monkeypatch):
    from sketchrig_nb.posing import solve

    target = camera.project(lower_lip.points(demo15.rest_vertices))[0] + [0.0, 9.0]
    artist = pose(demo15, camera, lower_lip, target, prior="artist")
    auto = pose(demo15, camera, lower_lip, target)
    assert np.array_equal(auto.x, artist.x)
    # A problem searching more parameters than the limit poses with eq. 2 alone, unless asked.
    monkeypatch.setattr(solve, "AUTO_PRIOR_MAX_SEARCHED", len(auto.active) - 1)
    plain = pose(demo15, camera, lower_lip, target, prior=None)
    assert not np.allclose(plain.x, artist.x, atol=1e-3)       # the two are told apart
    assert np.array_equal(pose(demo15, camera, lower_lip, target).x, plain.x)
    assert np.array_equal(pose(demo15, camera, lower_lip, target, prior="artist").x, artist.x)


@pytest.mark.parametrize("terms", [{}, {"price": True}, {"price": True, "l1": 0.2}, {"price": True, "ridge": True},
                                   {"l2": 0.3}, {"price": True, "ridge": True, "at bounds": True}])
def test_a_solves_step_model_adds_what_add_to_adds_to_the_last_bit(terms, rng):
    """IRLS gathers the regularisation once a solve (step_model); every step's model is add_to's, bit for bit.

    Exact operations only (sums with zeros, the same products in the same order): the same on every CPU.
    """
    d, active = 9, np.array([0, 2, 3, 5, 6, 8])
    lo, hi = np.zeros(d), np.ones(d)
    centre = rng.uniform(0, 1, d)
    centre[[0, 5]], centre[3] = 0.0, 1.0                  # centres at a bound: the price enters as a gradient term
    if terms.get("at bounds"):
        centre = np.where(rng.uniform(size=d) < 0.7, 0.0, 1.0)     # every one (blend shapes at rest)
    regularisation = _Regularisation(l2=terms.get("l2", 0.0), l1=terms.get("l1", 0.0), rest=np.zeros(d),
                                     centre=centre, price=rng.uniform(0.1, 2, d) if terms.get("price") else None,
                                     ridge=rng.uniform(0, 1, d) if terms.get("ridge") else None)
    add = regularisation.step_model(active, lo, hi)
    for _ in range(3):
        x = rng.uniform(0, 1, d)
        x[2] = centre[2] + 1e-3                             # |z| under the majoriser's 1e-2 floor
        root = rng.normal(size=(len(active), len(active)))
        hessian, gradient = root @ root.T, rng.normal(size=len(active))
        expected = regularisation.add_to(hessian.copy(), gradient.copy(), x, active, lo=lo, hi=hi)
        found = add(hessian.copy(), gradient.copy(), x)
        assert np.array_equal(found[0], expected[0]) and np.array_equal(found[1], expected[1])


def test_a_solves_start_is_evaluated_once_per_start(demo15, camera, lower_lip, rng):
    """start_residuals: the residuals at a solve's start, remembered for the same x, active set and constraints."""
    x_true = random_pose(rng, demo15)
    upper = feature_curve(demo15, camera, "upper_lip")
    problem = PoseProblem(demo15, camera, lower_lip, target_from_pose(demo15, camera, lower_lip, x_true), (upper,),
                          demo15.rest.copy())
    x, active = random_pose(rng, demo15), np.arange(demo15.n_params)
    first = problem.start_residuals(x, active)
    expected = problem.residuals(x, active)
    assert np.array_equal(first[0], expected[0]) and np.array_equal(first[1], expected[1])
    assert problem.start_residuals(x.copy(), active.copy()) is first
    assert problem.start_residuals(x, active[:5]) is not first


@pytest.mark.parametrize("terms", [{}, {"price": True}, {"price": True, "l1": 0.2}, {"ridge": True}])
def test_a_batchs_penalties_are_penalty_value_for_value(terms, rng):
    """The cleanup stage's batched penalties are penalty()'s, bit for bit."""
    d = 7
    regularisation = _Regularisation(l1=terms.get("l1", 0.0), rest=np.zeros(d), centre=rng.uniform(0, 1, d),
                                     price=rng.uniform(0.1, 2, d) if terms.get("price") else None,
                                     ridge=rng.uniform(0, 1, d) if terms.get("ridge") else None)
    poses = rng.uniform(0, 1, (5, d))
    assert np.array_equal(regularisation.penalties(poses), [regularisation.penalty(p) for p in poses])


def test_a_summary_is_remembered_only_while_what_it_depends_on_stays(demo15, camera, lower_lip, rng):
    problem = PoseProblem(demo15, camera, lower_lip, target_from_pose(demo15, camera, lower_lip,
                                                                      random_pose(rng, demo15)), (), demo15.rest.copy())
    x = random_pose(rng, demo15)
    first = problem.summary(x)
    assert problem.summary(x.copy()) is first
    doubled = problem.summary(x, problem.weights * 2)          # a pricing's weights (the prior's hold)
    assert doubled is not first and doubled[0] == pytest.approx(2 * first[0]) and doubled[2] == first[2]


def test_the_eq2_solve_beside_the_priced_ones_poses_as_it_does_after_them(demo15, camera, lower_lip, rng,
                                                                            monkeypatch):
    """The artist prior's eq. 2 alone solve on the helper thread, or after the priced ones in the caller: one pose."""
    import sketchrig_nb.posing.artist as artist
    from sketchrig_nb._beside import beside

    curves = [lower_lip, feature_curve(demo15, camera, "upper_lip"), feature_curve(demo15, camera, "brow_L")]
    # Strokes off what the rig draws, so that the prior's weight is asked (step 3 of artist_pose).
    strokes = [target_from_pose(demo15, camera, c, random_pose(rng, demo15)) + rng.normal(0, 3, (len(c), 2))
               for c in curves]
    starts = (None, random_pose(rng, demo15))
    on_helper = [pose(demo15, camera, curves, strokes, x0=x0, second_core=True) for x0 in starts]
    monkeypatch.setattr(artist, "beside", lambda compute, on_helper=True: beside(compute, on_helper=False))
    after = [pose(demo15, camera, curves, strokes, x0=x0, second_core=True) for x0 in starts]
    in_order = [pose(demo15, camera, curves, strokes, x0=x0) for x0 in starts]      # the default: no helper
    for a, b in zip(on_helper, in_order):
        assert np.array_equal(a.x, b.x) and a.nit == b.nit
    for a, b in zip(on_helper, after):
        assert np.array_equal(a.x, b.x) and a.nit == b.nit


def test_a_job_beside_is_run_by_the_caller_when_the_helper_has_not_started_it():
    import threading

    from sketchrig_nb._beside import beside

    release = threading.Event()
    busy = beside(lambda stop: release.wait(5))              # holds the helper
    queued = beside(lambda stop: threading.current_thread().name)
    assert queued.result() == threading.current_thread().name
    release.set()
    assert busy.result() is True
    dropped = beside(lambda stop: stop.wait(5))
    dropped.drop()                                           # asked to stop: the helper is free at once
    assert beside(lambda stop: 1).result() == 1
    assert beside(lambda stop: 2, on_helper=False).result() == 2
