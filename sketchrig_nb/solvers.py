"""Optimisers used by posing: the paper's downhill simplex and a box-constrained QP.

Both are small, dependency-free and deterministic, so that their cost is
what posing measures: no per-call set-up of a general-purpose library.
"""
from __future__ import annotations

import numpy as np

__all__ = ["downhill_simplex", "initial_simplex", "solve_box_qp"]


def initial_simplex(x0: np.ndarray, lo: np.ndarray, hi: np.ndarray, scale: float = 0.25) -> np.ndarray:
    """(d+1, d) starting simplex scaled to each parameter's bounds.

    Vertex k+1 moves parameter k by ``scale`` of its range, towards the
    side with more room, so no vertex starts outside the bounds and none
    collapses onto x0 (scipy's default of 5 % of x0 is nothing at x0 = 0).
    Unbounded parameters step by ``scale``.
    """
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    step = scale * np.where(span > 0, span, 1.0)
    room_up = hi - x0
    direction = np.where(room_up >= x0 - lo, 1.0, -1.0)
    simplex = np.repeat(x0[None, :], len(x0) + 1, axis=0)
    simplex[1:] += np.diag(direction * step)
    return np.clip(simplex, lo, hi)


def downhill_simplex(func, x0, lo, hi, tol=0.05, max_evaluations=None, callback=None, scale=0.25):
    """Nelder-Mead downhill simplex as in Numerical Recipes' ``amoeba`` [PFTV92, pp. 408-412].

    The paper (§3.1) stops "when the ... distance travelled in one iteration
    is less than a fractional tolerance of 0.05"; ``amoeba``'s test, which
    the paper cites, is the fractional spread of the simplex's values,
    ``2 |f_hi - f_lo| / (|f_hi| + |f_lo|) < tol``. We use that test, and
    also stop when the simplex has shrunk to nothing. Trial points are
    folded back into the bounds (mirrored at the violated bound, then
    clipped): plain clipping would flatten the simplex onto a bound face and
    lose a dimension, which starting at x = 0 for blend shapes makes common.

    Parameters
    ----------
    func : callable (d,) -> float
    x0, lo, hi : (d,) float
    tol : float
        Fractional tolerance (the paper's 0.05 by default).
    max_evaluations : int, optional
        Defaults to 200 * d.
    callback : callable, optional
        Called with ``(best_x, best_f)`` after every iteration; may raise
        ``StopIteration`` to stop.

    Returns
    -------
    x : (d,) float
    f : float
    nit : int
    nfev : int
    message : str
    """
    d = len(x0)
    max_evaluations = 200 * d if max_evaluations is None else int(max_evaluations)
    simplex = initial_simplex(x0, lo, hi, scale)
    values = np.array([func(p) for p in simplex])
    nfev, nit = d + 1, 0
    tiny = 1e-12

    def trial(factor, centroid, worst):
        point = _fold_into(centroid + factor * (worst - centroid), lo, hi)
        return point, func(point)

    message = "maximum number of evaluations reached"
    while nfev < max_evaluations:
        order = np.argsort(values)
        simplex, values = simplex[order], values[order]
        spread = 2.0 * abs(values[-1] - values[0]) / (abs(values[-1]) + abs(values[0]) + tiny)
        if spread < tol:
            message = f"fractional tolerance {tol} reached"
            break
        if np.max(np.abs(simplex[1:] - simplex[0])) < 1e-12:
            message = "simplex collapsed to a point"
            break
        nit += 1
        centroid = simplex[:-1].mean(axis=0)
        reflected, f_reflected = trial(-1.0, centroid, simplex[-1])
        nfev += 1
        if f_reflected < values[0]:
            expanded, f_expanded = trial(-2.0, centroid, simplex[-1])
            nfev += 1
            if f_expanded < f_reflected:
                simplex[-1], values[-1] = expanded, f_expanded
            else:
                simplex[-1], values[-1] = reflected, f_reflected
        elif f_reflected < values[-2]:
            simplex[-1], values[-1] = reflected, f_reflected
        else:
            if f_reflected < values[-1]:
                simplex[-1], values[-1] = reflected, f_reflected
            contracted, f_contracted = trial(0.5, centroid, simplex[-1])
            nfev += 1
            if f_contracted < values[-1]:
                simplex[-1], values[-1] = contracted, f_contracted
            else:
                # Shrink every vertex towards the best one.
                simplex[1:] = simplex[0] + 0.5 * (simplex[1:] - simplex[0])
                values[1:] = [func(p) for p in simplex[1:]]
                nfev += d
        if callback is not None:
            best = int(np.argmin(values))
            try:
                callback(simplex[best].copy(), float(values[best]))
            except StopIteration:
                message = "stopped by the callback"
                break
    best = int(np.argmin(values))
    return simplex[best].copy(), float(values[best]), nit, nfev, message


def _fold_into(point, lo, hi):
    """Mirror a point at the bounds it crosses, then clip what is still outside."""
    point = np.where(point < lo, 2 * lo - point, point)
    point = np.where(point > hi, 2 * hi - point, point)
    return np.clip(point, lo, hi)


def _solve_symmetric(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a symmetric positive (semi-)definite system, least squares when singular."""
    try:
        return np.linalg.solve(matrix, rhs)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(matrix, rhs, rcond=None)[0]


def solve_box_qp(hessian, gradient, lo, hi, x0=None, max_iterations=None):
    """Minimise ``0.5 x^T H x + g^T x`` subject to ``lo <= x <= hi``.

    Block principal pivoting first (Judice & Pires): guess which variables
    sit at which bound, solve for the rest, and move every variable that
    violates feasibility or its multiplier's sign at once; this settles in
    a few d x d solves on posing problems. If it stalls (singular blocks),
    a primal active-set method takes over: Newton steps on the free variables, a ratio
    test that fixes the first variable to reach a bound, and release of
    fixed variables whose multiplier has the wrong sign; exact in finitely
    many steps for positive definite H.

    Parameters
    ----------
    hessian : (d, d) float, symmetric positive semi-definite
    gradient : (d,) float
    lo, hi : (d,) float, may be infinite
        In posing these bound a step, so 0 marks a variable at its bound.
    x0 : (d,) float, optional
        Start for the active-set phase.

    Returns
    -------
    (d,) float
    """
    # Fast path: the unconstrained minimiser is often inside the box.
    unconstrained = _solve_symmetric(hessian, -gradient)
    if np.all(unconstrained >= lo) and np.all(unconstrained <= hi):
        return unconstrained
    # Warm start: variables already at a bound that the gradient pushes against
    # stay there (consecutive posing steps share most of their active set).
    at_lo = (lo == 0) & (gradient > 0)
    at_hi = (hi == 0) & (gradient < 0)
    x = None
    if at_lo.any() or at_hi.any():
        x = _block_pivoting(hessian, gradient, lo, hi, at_lo, at_hi)
    if x is None:
        x = _block_pivoting(hessian, gradient, lo, hi, unconstrained < lo, unconstrained > hi)
    if x is not None:
        return x
    return _active_set(hessian, gradient, lo, hi, np.clip(unconstrained if x0 is None else x0, lo, hi),
                       max_iterations)


def _block_pivoting(hessian, gradient, lo, hi, at_lo, at_hi, backups=3):
    """Block principal pivoting with Murty's single-pivot safeguard; None if it stalls.

    While the count of infeasible variables keeps falling, every one is
    flipped at once; after ``backups`` rounds without progress only the
    highest-index one is flipped, which terminates (Portugal, Judice and
    Vicente 1994).
    """
    d = len(gradient)
    best, spare = d + 1, backups
    for _ in range(2 * d + 10):
        free = ~(at_lo | at_hi)
        x = np.where(at_lo, lo, np.where(at_hi, hi, 0.0))
        if not np.all(np.isfinite(x[~free])):
            return None
        if free.any():
            rows = hessian[free]
            x[free] = _solve_symmetric(rows[:, free], -(gradient[free] + rows[:, ~free] @ x[~free]))
        grad = hessian @ x + gradient
        below, above = free & (x < lo), free & (x > hi)
        release = (at_lo & (grad < 0)) | (at_hi & (grad > 0))
        infeasible = below | above | release
        count = int(infeasible.sum())
        if count == 0:
            return x
        if count < best:
            best, spare = count, backups
        elif spare > 0:
            spare -= 1
        else:
            only = np.zeros(d, dtype=bool)
            only[np.flatnonzero(infeasible)[-1]] = True
            below, above, release = below & only, above & only, release & only
        at_lo = (at_lo & ~release) | below
        at_hi = (at_hi & ~release) | above
    return None


def _active_set(hessian, gradient, lo, hi, x, max_iterations=None):
    """Primal active-set method for the box QP, from a feasible x."""
    d = len(gradient)
    x = x.astype(np.float64, copy=True)
    grad = hessian @ x + gradient
    free = ~(((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0)))
    max_iterations = 3 * d + 10 if max_iterations is None else max_iterations
    for _ in range(max_iterations):
        if free.any():
            fixed = ~free
            rows = hessian[free]
            rhs = -(gradient[free] + rows[:, fixed] @ x[fixed])
            target = _solve_symmetric(rows[:, free], rhs)
            step = target - x[free]
            with np.errstate(divide="ignore", invalid="ignore"):
                to_lo = np.where(step < 0, (lo[free] - x[free]) / step, np.inf)
                to_hi = np.where(step > 0, (hi[free] - x[free]) / step, np.inf)
            limit = np.minimum(to_lo, to_hi)
            t = min(1.0, float(limit.min(initial=np.inf)))
            x[free] += t * step
            if t < 1.0:
                hit = limit <= t * (1 + 1e-12)
                blocking = np.flatnonzero(free)[hit]
                x[blocking] = np.where(step[hit] < 0, lo[blocking], hi[blocking])
                free[blocking] = False
                continue
        grad = hessian @ x + gradient
        fixed = ~free
        wrong = fixed & (((x <= lo) & (grad < 0)) | ((x >= hi) & (grad > 0)))
        if not wrong.any():
            break
        free[int(np.argmax(np.where(wrong, np.abs(grad), -1.0)))] = True
    return np.clip(x, lo, hi)
