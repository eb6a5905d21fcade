"""The box-constrained QP and the paper's downhill simplex."""
import numpy as np
import pytest
from scipy.optimize import minimize

from sketchrig_nb.posing.qp import solve_box_qp
from sketchrig_nb.posing.simplex import downhill_simplex, initial_simplex


def posing_step(rows, rng):
    """(hessian, gradient) of an IRLS step seen through ``rows`` (k, d) residual rows, with the step's ridge.

    Rank k < d and a ridge of 1e-10 of the mean diagonal: conditioned like a posing step (about 1e10).
    """
    d = rows.shape[1]
    hessian = rows.T @ rows + 1e-10 * np.trace(rows.T @ rows) / d * np.eye(d)
    return hessian, rows.T @ rng.normal(size=len(rows)) * 3


def assert_optimal(hessian, gradient, lo, hi, x):
    """x is feasible, no worse than L-BFGS-B run to tight tolerances, and meets KKT."""
    def value(z):
        return 0.5 * z @ hessian @ z + gradient @ z
    reference = minimize(value, np.full(len(gradient), 0.5), jac=lambda z: hessian @ z + gradient,
                         bounds=list(zip(lo, hi)), method="L-BFGS-B",
                         options=dict(ftol=1e-15, gtol=1e-12, maxiter=20000)).x
    assert np.all(x >= lo) and np.all(x <= hi)
    assert value(x) <= value(reference) + 1e-9 * max(1.0, abs(value(reference)))
    # KKT: the gradient vanishes on free variables and points outward at bounds.
    grad = hessian @ x + gradient
    scale = np.abs(gradient).max()
    free = (x > lo + 1e-12) & (x < hi - 1e-12)
    np.testing.assert_allclose(grad[free], 0, atol=1e-8 * scale)
    assert np.all(grad[x <= lo + 1e-12] >= -1e-8 * scale) and np.all(grad[x >= hi - 1e-12] <= 1e-8 * scale)


@pytest.mark.parametrize("seed", range(6))
def test_box_qp_matches_a_general_solver(seed):
    rng = np.random.default_rng(seed)
    d = 12
    a = rng.normal(size=(30, d))
    hessian, gradient = a.T @ a, rng.normal(size=d) * 5
    lo, hi = np.zeros(d), np.ones(d)
    assert_optimal(hessian, gradient, lo, hi, solve_box_qp(hessian, gradient, lo, hi))


@pytest.mark.parametrize("seed", range(3))
def test_box_qp_on_a_rank_deficient_hessian_is_optimal(seed):
    # 60 shapes seen through 25 rows, like 53 blend shapes under one lip curve,
    # with a posing step's ridge: badly conditioned (about 1e10), as in IRLS.
    rng = np.random.default_rng(seed)
    d = 60
    hessian, gradient = posing_step(rng.normal(size=(25, d)), rng)
    lo, hi = -rng.uniform(0, 1, d), rng.uniform(0, 1, d)
    assert_optimal(hessian, gradient, lo, hi, solve_box_qp(hessian, gradient, lo, hi))


@pytest.mark.parametrize("seed", range(3))
def test_box_qp_through_the_hessians_factor_is_the_same_optimum(seed):
    # 300 parameters seen through 40 rows of rank 30 (mixtures of fewer shapes, as the
    # scaling benchmark's dense rigs): free blocks of up to 300 go through the 40 x 40 dual.
    rng = np.random.default_rng(seed)
    d = 300
    rows = rng.normal(size=(40, 30)) @ rng.normal(size=(30, d))
    hessian, gradient = posing_step(rows, rng)
    ridge = 1e-10 * np.trace(rows.T @ rows) / d
    lo, hi = -rng.uniform(0, 1, d), rng.uniform(0, 1, d)
    factored = solve_box_qp(hessian, gradient, lo, hi, factor=(rows.T, np.full(d, ridge)))
    assert_optimal(hessian, gradient, lo, hi, factored)
    explicit = solve_box_qp(hessian, gradient, lo, hi)
    value = lambda z: 0.5 * z @ hessian @ z + gradient @ z  # noqa: E731
    assert abs(value(factored) - value(explicit)) <= 1e-9 * abs(value(explicit))


def test_box_qp_factor_of_the_wrong_shape_is_refused():
    hessian, gradient = np.eye(3), np.ones(3)
    with pytest.raises(ValueError, match=r"factor's C must be \(3, m\)"):
        solve_box_qp(hessian, gradient, np.zeros(3), np.ones(3), factor=(np.ones((2, 3)), np.ones(3)))


def test_box_qp_handles_a_singular_hessian():
    hessian = np.diag([1.0, 0.0])
    x = solve_box_qp(hessian, np.array([-2.0, 0.0]), np.array([0.0, -1.0]), np.array([1.0, 1.0]))
    assert x[0] == pytest.approx(1.0)
    assert -1 <= x[1] <= 1


def test_initial_simplex_is_scaled_to_the_bounds_and_stays_inside():
    x0 = np.array([0.0, 1.0, 0.5])
    lo, hi = np.array([0.0, 0.0, -10.0]), np.array([1.0, 1.0, 10.0])
    simplex = initial_simplex(x0, lo, hi)
    assert simplex.shape == (4, 3)
    steps = np.abs(simplex[1:] - x0).max(axis=1)
    np.testing.assert_allclose(steps, [0.25, 0.25, 5.0])
    assert np.all(simplex >= lo) and np.all(simplex <= hi)


def test_simplex_finds_a_bounded_minimum():
    target = np.array([0.3, 0.8, 0.1])
    def func(x):
        return float(np.sum(np.abs(x - target)))
    x, f, nit, nfev, message = downhill_simplex(func, np.zeros(3), np.zeros(3), np.ones(3), tol=1e-10,
                                                max_evaluations=5000)
    np.testing.assert_allclose(x, target, atol=1e-4)
    assert nfev < 5000 and "maximum" not in message


def test_simplex_callback_can_stop():
    calls = []

    def callback(x, f):
        calls.append(f)
        if len(calls) == 3:
            raise StopIteration

    *_, message = downhill_simplex(lambda x: float(x @ x), np.ones(2), -np.ones(2) * 2, np.ones(2) * 2,
                                   tol=1e-12, callback=callback)
    assert len(calls) == 3 and "callback" in message


def test_warm_up_compiles_every_kernel():
    from sketchrig_nb.posing import _kernels
    _kernels.warm_up_in_background().join(timeout=600)
    assert _kernels.ready(), _kernels.failure
    for name, function in _kernels.COMPILED.items():
        assert function.signatures, f"{name} was not compiled by warm_up"
        assert getattr(_kernels.current(), name) is function, f"{name} still runs the numpy reference"
