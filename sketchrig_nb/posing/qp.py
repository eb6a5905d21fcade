"""The box-constrained QP that every IRLS posing step solves (compiled in :mod:`._kernels`).

Small, dependency-free and deterministic, so that its cost is what posing
measures: no per-call set-up of a general-purpose library.
"""
from __future__ import annotations

import numpy as np

from .._validation import InputError
from . import _kernels

__all__ = ["solve_box_qp"]


def solve_box_qp(hessian, gradient, lo, hi, *, x0=None, max_iterations=None, factor=None, kernels=None):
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

    From 48 variables on (large rigs: d parameters seen through 3N < d
    residual rows, so H is rank-deficient and, with IRLS's 1e-10 ridge,
    conditioned about 1e10), a primal active-set method first grows the
    free set from none, one variable at a time with an O(k^2) update of
    the free block's factor (Lawson-Hanson / BVLS); early posing steps end
    with 15 to 35 free variables, so it needs that many small solves where
    the methods above needed several d x d ones. Past 32 free variables it
    stops and block pivoting starts from the bounds it reached.

    Given the Hessian's factor H = C C^T + diag(D), with C (d, m) and
    m much less than d (an IRLS step: m weighted residual rows; D the ridge,
    damping and regularisation), a free block of k > 2 m + 16 variables is
    solved through its m x m dual by the Woodbury identity, refined against
    the explicit H to round-off, in O(m^2 k) instead of O(k^3): on the
    500-parameter benchmark rigs late IRLS steps free 300 to 450 variables
    seen through 78 rows.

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
    factor : tuple (C (d, m) float, D (d,) float), optional
        H = C C^T + diag(D), D > 0; only makes large free blocks faster.
    kernels : Kernels, optional
        The backend to solve with (a problem's own, :func:`._kernels.current` by default).

    Returns
    -------
    (d,) float
    """
    hessian, gradient = _as_float64(hessian), _as_float64(gradient)
    d = len(gradient)
    if hessian.shape != (d, d):
        raise InputError(f"hessian must be ({d}, {d}) for a gradient of {d}, got {hessian.shape}")
    lo, hi = _as_float64(lo, d), _as_float64(hi, d)
    start = np.empty(0) if x0 is None else _as_float64(x0, d)
    iterations = 3 * d + 10 if max_iterations is None else int(max_iterations)
    kernels = _kernels.current() if kernels is None else kernels
    if factor is None:
        return kernels.box_qp(hessian, gradient, (lo, hi), start, iterations)
    columns, diagonal = _as_float64(factor[0]), _as_float64(factor[1], d)
    if columns.ndim != 2 or columns.shape[0] != d:
        raise InputError(f"factor's C must be ({d}, m) for a gradient of {d}, got {columns.shape}")
    return kernels.box_qp_factored(hessian, gradient, (lo, hi), start, iterations, (columns, diagonal))


def _as_float64(value, size=None):
    """A C-contiguous float64 array, broadcast to (size,) when a size is given (no copy when it already is)."""
    array = np.asarray(value, dtype=np.float64)
    if size is not None and array.shape != (size,):
        array = np.broadcast_to(array, (size,))
    return np.ascontiguousarray(array)
