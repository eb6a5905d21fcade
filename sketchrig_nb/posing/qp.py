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

    Block principal pivoting (Judice & Pires), warm-started from the bounds
    the gradient pushes against, with Murty's one-at-a-time safeguard; a
    primal active-set method (BVLS-like) first for large rank-deficient
    Hessians and to finish badly conditioned ones; with ``factor``, large
    free blocks are solved through the m x m dual (Woodbury), O(m^2 k)
    instead of O(k^3). Exact in finitely many steps for positive definite H;
    why each stage: the site's *Design notes* (``docs/notes.md``).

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
