"""Optimisers used by posing: the paper's downhill simplex and a box-constrained QP.

Both are small, dependency-free and deterministic, so that their cost is
what posing measures: no per-call set-up of a general-purpose library.
"""
from __future__ import annotations

import numpy as np

from . import _kernels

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


def solve_box_qp(hessian, gradient, lo, hi, x0=None, max_iterations=None):
    """Minimise ``0.5 x^T H x + g^T x`` subject to ``lo <= x <= hi``.

    Block principal pivoting first (Judice & Pires): guess which variables
    sit at which bound, solve for the rest, and move every variable that
    violates feasibility or its multiplier's sign at once; this settles in
    2 to 4 d x d solves on most posing steps. The guess is warm-started:
    variables already at a bound that the gradient pushes against stay
    there (consecutive posing steps share most of their active set), and
    those the unconstrained minimiser puts beyond a bound start at it.
    After three rounds without progress only one variable is flipped at a
    time (Murty's safeguard, Portugal, Judice and Vicente 1994). If that has
    not settled in 12 rounds (badly conditioned Hessians), a primal
    active-set method finishes from the clipped unconstrained minimiser:
    Newton steps on the free variables, a ratio test that fixes the first
    variable to reach a bound, and release of fixed variables whose
    multiplier has the wrong sign; exact in finitely many steps for positive
    definite H. Blocks are solved by Cholesky; directions a singular block
    does not see get 0.

    Compiled (:func:`sketchrig_nb._kernels.box_qp`): a 15-variable step
    takes a few microseconds instead of the ~0.3 ms of numpy's per-call
    overhead.

    Parameters
    ----------
    hessian : (d, d) float, symmetric positive semi-definite
    gradient : (d,) float
    lo, hi : (d,) float, may be infinite
        In posing these bound a step, so 0 marks a variable at its bound.
    x0 : (d,) float, optional
        Start for the active-set phase.
    max_iterations : int, optional
        Of the active-set phase; 3 d + 10 by default.

    Returns
    -------
    (d,) float
    """
    hessian, gradient = _as_float64(hessian), _as_float64(gradient)
    d = len(gradient)
    if hessian.shape != (d, d):
        raise ValueError(f"hessian must be ({d}, {d}) for a gradient of {d}, got {hessian.shape}")
    lo, hi = _as_float64(lo, d), _as_float64(hi, d)
    start = np.empty(0) if x0 is None else _as_float64(x0, d)
    iterations = 3 * d + 10 if max_iterations is None else int(max_iterations)
    return _kernels.box_qp(hessian, gradient, lo, hi, start, iterations)


def _as_float64(value, size=None):
    """A C-contiguous float64 array, broadcast to (size,) when a size is given (no copy when it already is)."""
    array = np.asarray(value, dtype=np.float64)
    if size is not None and array.shape != (size,):
        array = np.broadcast_to(array, (size,))
    return np.ascontiguousarray(array)
