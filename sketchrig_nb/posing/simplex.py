"""The paper's optimiser (§3.1): Numerical Recipes' downhill simplex, bounded, and its driver for posing."""
from __future__ import annotations

import numpy as np

from .result import Solved

__all__ = ["downhill_simplex", "initial_simplex", "run_simplex"]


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


def downhill_simplex(func, x0, lo, hi, *, tol=0.05, max_evaluations=None, callback=None, scale=0.25,
                     max_iterations=None):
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
        Most evaluations of ``func``; 200 * d by default.
    max_iterations : int, optional
        Most simplex moves (reflections, expansions, contractions, shrinks);
        no limit beyond ``max_evaluations`` by default.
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
    message = "maximum number of evaluations reached"
    while nfev < max_evaluations:
        order = np.argsort(values)
        simplex, values = simplex[order], values[order]
        stop = _stop_reason(simplex, values, tol, nit, max_iterations)
        if stop is not None:
            message = stop
            break
        nit += 1
        nfev += _move(func, simplex, values, lo, hi)
        if callback is not None:
            best = int(np.argmin(values))
            try:
                callback(simplex[best].copy(), float(values[best]))
            except StopIteration:
                message = "stopped by the callback"
                break
    best = int(np.argmin(values))
    return simplex[best].copy(), float(values[best]), nit, nfev, message


def _stop_reason(simplex, values, tol, nit, max_iterations):
    """Why a sorted simplex stops (amoeba's fractional spread, a collapse, the move cap), or None."""
    spread = 2.0 * abs(values[-1] - values[0]) / (abs(values[-1]) + abs(values[0]) + 1e-12)
    if spread < tol:
        return f"fractional tolerance {tol} reached"
    if np.max(np.abs(simplex[1:] - simplex[0])) < 1e-12:
        return "simplex collapsed to a point"
    if max_iterations is not None and nit >= max_iterations:
        return "maximum number of iterations reached"
    return None


def _move(func, simplex, values, lo, hi):
    """One amoeba move of a sorted simplex (d + 1, d) and its values, in place; returns the evaluations.

    Reflect the worst vertex through the others' centroid; expand if that
    beats the best, contract if it is still the worst, shrink towards the
    best if even the contraction fails.
    """
    centroid = simplex[:-1].mean(axis=0)

    def trial(factor):
        point = _fold_into(centroid + factor * (simplex[-1] - centroid), lo, hi)
        return point, func(point)

    reflected, f_reflected = trial(-1.0)
    if f_reflected < values[0]:
        expanded, f_expanded = trial(-2.0)
        simplex[-1], values[-1] = (expanded, f_expanded) if f_expanded < f_reflected else (reflected, f_reflected)
        return 2
    if f_reflected < values[-2]:
        simplex[-1], values[-1] = reflected, f_reflected
        return 1
    if f_reflected < values[-1]:
        simplex[-1], values[-1] = reflected, f_reflected
    contracted, f_contracted = trial(0.5)
    if f_contracted < values[-1]:
        simplex[-1], values[-1] = contracted, f_contracted
        return 2
    # Shrink every vertex towards the best one.
    simplex[1:] = simplex[0] + 0.5 * (simplex[1:] - simplex[0])
    values[1:] = [func(p) for p in simplex[1:]]
    return 2 + len(simplex) - 1


def _fold_into(point, lo, hi):
    """Mirror a point at the bounds it crosses, then clip what is still outside."""
    point = np.where(point < lo, 2 * lo - point, point)
    point = np.where(point > hi, 2 * hi - point, point)
    return np.clip(point, lo, hi)


def run_simplex(problem, pricing, x_start, active, settings) -> Solved:
    """:func:`downhill_simplex` over the active parameters of a posing problem (``settings.tol`` 0.05 by default)."""
    lo, hi = problem.rig.bounds[:, 0], problem.rig.bounds[:, 1]
    tol = 0.05 if settings.tol is None else float(settings.tol)

    def full(sub_x):
        values = x_start.copy()
        values[active] = sub_x
        return values

    def objective(sub_x):
        values = full(sub_x)
        return problem.energy(values, pricing.weights) + pricing.regularisation.penalty(values)

    def wrapped(sub_x, value):
        if settings.stop is not None and settings.stop(full(sub_x), value):
            raise StopIteration

    sub, value, nit, nfev, message = downhill_simplex(objective, x_start[active], lo[active], hi[active], tol=tol,
                                                      max_evaluations=settings.max_evaluations, callback=wrapped,
                                                      max_iterations=settings.max_iterations)
    return Solved(full(sub), value, nit, nfev, message)
