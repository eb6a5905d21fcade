"""The default posing solver: iteratively reweighted least squares on eq. 2 + eq. 3.

Each norm ||r|| is majorised by ||r||^2 / (2 ||r0||) + ||r0|| / 2, so every
step is a box-constrained quadratic programme in the active parameters,
solved exactly (:mod:`.qp`). For blend shapes the curve points and their
Jacobian are exact; other rigs are re-linearised each step
(Levenberg-Marquardt damped) over only the vertices under the curves.
"""
from __future__ import annotations

import numpy as np

from .correspondence import _norms
from .problem import PoseProblem
from .qp import solve_box_qp
from .result import Solved

__all__ = ["irls", "DEFAULT_MAX_ITERATIONS"]


def irls(problem: PoseProblem, pricing, x, active, settings) -> Solved:
    """Minimise eq. 2 + eq. 3 as ``pricing`` weighs them, over the ``active`` parameters, within the rig's bounds.

    Each iteration majorises every norm ||f_i|| at the current residual by
    ||f_i||^2 / (2 ||f_i0||) + const and linearises f (exact for blend
    shapes with fixed pairing), giving a box-constrained QP for the step;
    Levenberg-Marquardt damping keeps steps that do not lower the energy
    from being taken.

    Parameters
    ----------
    problem : PoseProblem
    pricing : Pricing
        Row weights, Huber floors (rows with a floor above the solver's own
        are Huber terms: the floored weight 1 / max(||r||, floor) is
        exactly Huber's IRLS weight) and regularisation.
    x : (d,) float
        Where the search starts.
    active : (a,) int
    settings : SolveSettings
        ``tol`` (1e-3 by default), ``max_iterations`` (100 by default),
        ``max_evaluations`` (residual evaluations; a step evaluates once,
        or more when damped) and ``stop``.
    """
    tol = 1e-3 if settings.tol is None else float(settings.tol)
    max_iterations = DEFAULT_MAX_ITERATIONS if settings.max_iterations is None else settings.max_iterations
    objective_of = _objective(problem, pricing)
    # Done at an exact fit: the mean point within 1e-13 of the curve's length of its target
    # (Gauss-Newton gets there in one more step, and no converged simplex is then lower).
    done = 1e-13 * problem.scale * len(pricing.weights)
    # Or when a step gains less than tol / 1e4 of the curve's length per point: where
    # the best fit is not exact, IRLS converges linearly and its tail is invisible.
    negligible = 1e-4 * tol * problem.scale * len(pricing.weights)
    step = _Stepper(problem, pricing, active)
    x = x.copy()
    residual, jac = problem.start_residuals(x, step.differentiated)
    norms = _norms(residual)
    objective = objective_of(norms, x)
    nfev, state = 1, None              # state: what jacobian_from needs at x, once a step is taken
    for iterations in range(1, max_iterations + 1):
        if jac is None:                # the step taken is differentiated only now that another follows
            jac = problem.jacobian_from(state, step.differentiated)
        candidate, value, evaluated, trials = step(x, residual, jac, norms, objective, objective_of)
        nfev += trials
        improvement = objective - value
        if value <= objective:
            x, objective, jac, state = candidate, value, None, evaluated[2]
            residual, norms = evaluated[0], evaluated[1]
        if settings.stop is not None and settings.stop(x, objective):
            return Solved(x, objective, iterations, nfev, "stopped by the callback")
        if objective <= done or improvement <= max(tol * objective, negligible):
            return Solved(x, objective, iterations, nfev, "converged")
        if settings.max_evaluations is not None and nfev >= settings.max_evaluations:
            return Solved(x, objective, iterations, nfev,
                          f"maximum number of evaluations ({settings.max_evaluations}) reached")
    return Solved(x, objective, max_iterations, nfev, f"maximum number of iterations ({max_iterations}) reached")


def _objective(problem, pricing):
    """``objective(norms (N,), x)``: the pricing's weighted (Huber where floored) norms plus its regularisation."""
    weights, penalty = pricing.weights, pricing.regularisation.penalty_of()
    floor = 1e-9 * problem.scale if pricing.floors is None else np.maximum(pricing.floors, 1e-9 * problem.scale)

    def objective(norms, x):
        if pricing.floors is None:
            value = float(weights @ norms)
        else:
            value = float(weights @ np.where(norms < floor, 0.5 * (norms * norms / floor + floor), norms))
        return value + penalty(x)
    objective.floor = floor
    return objective


class _Stepper:
    """One IRLS step from x: the majorised, linearised QP solved, damped until it descends (Levenberg-Marquardt).

    Holds what stays fixed over a solve's steps: the differentiated
    columns (:func:`_columns`), the regularisation's step model, the box.
    """

    def __init__(self, problem, pricing, active):
        self.problem, self.pricing, self.active = problem, pricing, active
        self.differentiated, self.source, self.sign = _columns(problem, active)
        lo, hi = problem.rig.bounds[:, 0], problem.rig.bounds[:, 1]
        self.add_regularisation = pricing.regularisation.step_model(active, lo, hi)
        self.lo, self.hi = lo[active], hi[active]
        self.damping = 0.0
        # Whether steps solve through H's low-rank factor: fixed by the solve's shapes (N points, the
        # differentiated columns) and a dense ridge, which breaks the H = C C^T + diagonal form.
        self.low_rank = (pricing.regularisation.ridge_matrix is None
                         and _low_rank_pays_at(problem.n_points, len(self.differentiated)))

    def __call__(self, x, residual, jac, norms, objective, objective_of):
        """(candidate x, its objective, (residual, norms, state), evaluations): the step, damped until it descends."""
        problem, active = self.problem, self.active
        # A tiny ridge on the step (Levenberg): shapes that move the curve alike make
        # H singular. It must stay tiny: at 1e-6 of the mean diagonal it halved every
        # step along the valley of mouthLeft/mouthRight and IRLS crept for 100 steps.
        row_weights = self.pricing.weights / np.maximum(norms, objective_of.floor)
        kernels = problem.kernels
        hessian, gradient = kernels.normal_equations(residual, jac, row_weights, RIDGE, self.source, self.sign)
        low_rank = self.low_rank
        unregularised = hessian.diagonal().copy() if low_rank else None
        hessian, gradient = self.add_regularisation(hessian, gradient, x)
        diagonal = hessian.reshape(-1)[:: len(hessian) + 1]       # a view, for the damping below
        # What the regularisation added to the diagonal (exactly 0 where it added nothing).
        factor = _low_rank_factor(jac, row_weights, diagonal - unregularised) if low_rank else None
        x_active = x[active]
        step_lo, step_hi = self.lo - x_active, self.hi - x_active
        trials = 0
        while True:
            damping = self.damping
            damped = hessian if damping == 0 else hessian + np.diag(damping * diagonal)
            if factor is None:
                # solve_box_qp's checks hold by construction here (C-contiguous float64 of matching sizes).
                step = kernels.box_qp(damped, gradient, (step_lo, step_hi), _NO_START, 3 * len(gradient) + 10)
            else:
                damped_factor = factor if damping == 0 else (factor[0], factor[1] + damping * diagonal)
                step = solve_box_qp(damped, gradient, step_lo, step_hi, factor=damped_factor, kernels=kernels)
            candidate = x.copy()
            candidate[active] = np.minimum(np.maximum(x_active + step, self.lo), self.hi)  # round-off
            new_residual, new_state = problem.evaluate(candidate)
            new_norms = _norms(new_residual)
            value = objective_of(new_norms, candidate)
            trials += 1
            # The majoriser guarantees descent when the residual is affine.
            if problem.affine or value <= objective or damping > 1e6:
                self.damping = damping / 4 if damping > 1e-6 else 0.0
                return candidate, value, (new_residual, new_norms, new_state), trials
            self.damping = max(damping * 8, 1e-3)


#: The ridge on each step's Hessian, relative to the mean of its diagonal (see :func:`irls`).
RIDGE = 1e-10


def _columns(problem, active):
    """The parameters a solve differentiates, and how the active ones' Jacobian columns follow from theirs.

    Returns (ids (u,), source (a,) int64, sign (a,) float): active
    parameter p's residual Jacobian column is ``sign[p]`` x column
    ``source[p]`` of the Jacobian over ``ids``. A parameter whose column
    is exactly minus another's (:meth:`.problem.PoseProblem.negated_columns`:
    the one-sided offsets' -x and -y) is neither differentiated nor
    multiplied out (:func:`._kernels.normal_equations`): the same steps to
    the bit (tests/test_kernels.py poses with and without it). Every
    parameter is its own where the low-rank path (:func:`_low_rank_factor`)
    needs the whole Jacobian.
    """
    active = np.asarray(active)
    # The same few active sets recur frame after frame (a video's layout is shared): found once each.
    return problem.constant(("irls columns", active.tobytes()), lambda: _columns_of(problem, active.copy()))


def _columns_of(problem, active):
    """:func:`_columns`, computed."""
    own = np.arange(len(active))
    negated = problem.negated_columns(active)
    if np.array_equal(negated, own) or _low_rank_pays_at(problem.n_points, len(active)):
        return active, own, np.ones(len(active))
    kept = negated == own
    slot = np.cumsum(kept) - 1
    return active[kept], slot[negated], np.where(kept, 1.0, -1.0)


#: No start for the QP's active-set phase (:func:`.qp.solve_box_qp`'s ``x0=None``).
_NO_START = np.empty(0)


def _low_rank_pays_at(count, d):
    """Whether a step's d parameters outnumber its 3N residual rows (N = ``count`` points) enough for
    :func:`_low_rank_factor`."""
    return d > 2 * 3 * count + 16


def _low_rank_factor(jacobian, row_weights, added_diagonal):
    """H = C C^T + diag(D) of a step whose parameters outnumber its rows enough to pay (:func:`_low_rank_pays_at`).

    ``jacobian`` (N, 3, d), ``row_weights`` (N,) the majoriser weights;
    C (d, 3N) = (sqrt(w) J)^T and D (d,) the ridge that
    :func:`._kernels.normal_equations` adds plus ``added_diagonal`` (the
    regularisation's). Large rigs seen through one or two curves (d of
    200 to 500 parameters, 3N of 78 rows) then solve their QP blocks
    through the 3N x 3N dual (:func:`.qp.solve_box_qp`).
    """
    count, _, d = jacobian.shape
    columns = np.ascontiguousarray((jacobian * np.sqrt(row_weights)[:, None, None]).reshape(3 * count, d).T)
    ridge = RIDGE * float(np.einsum("ij,ij->", columns, columns)) / d + 1e-300
    return columns, ridge + added_diagonal


#: IRLS steps allowed when ``pose(max_iterations=None)``; posing converges in 2 to 20.
DEFAULT_MAX_ITERATIONS = 100
