"""The box-constrained QP that every IRLS posing step solves (compiled in :mod:`._kernels`).

Small, dependency-free and deterministic, so that its cost is what posing
measures: no per-call set-up of a general-purpose library.
"""
from __future__ import annotations

import numpy as np

from . import _kernels

__all__ = ["solve_box_qp"]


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

    Compiled (:func:`sketchrig_nb.posing._kernels.box_qp`): a 15-variable step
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
