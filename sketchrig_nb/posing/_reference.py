"""The posing kernels in numpy: what poses while the compiled ones are not ready.

Same signatures and results as the numba kernels of :mod:`._kernels` (the
tests compare them), written with array operations instead of scalar loops.
A first pose after installing would otherwise wait for numba to compile;
with these it takes tens of milliseconds more than a compiled one, and
:mod:`._kernels` switches to the compiled kernels once they are loaded.
The maths is documented with the compiled versions and in
:mod:`.correspondence` (whose ``_reprojected`` is a third, independent
transcription of the pairing).
"""
from __future__ import annotations

import numpy as np

__all__ = ["pairing", "curve_residuals", "curve_jacobian", "curve_distances", "normal_equations", "box_qp",
           "box_qp_factored"]


def _rows(vectors):
    return np.sqrt(np.einsum("...k,...k->...", vectors, vectors))


def pairing(points, jacobian, camera, target, out):
    """Re-projected pairing of one curve: f = p - t(x) (n, 3) and df/dx (n, 3, d) into the outputs.

    See :func:`sketchrig_nb.posing._jit_pairing._pairing`; ``out``'s work array is unused.
    """
    eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset = camera
    knots, knot_pixels, knot_tangents = target
    residual, d_residual, _ = out
    offset = points - eye
    local = offset @ rotation
    depth = -local[:, 2]
    pixels = local[:, :2] / depth[:, None] * pixel_scale + pixel_offset
    edges = pixels[1:] - pixels[:-1]
    lengths = _rows(edges)
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
    total = cumulative[-1] if cumulative[-1] > 0 else 1.0
    s = cumulative / total
    clipped = np.clip(s, 0.0, 1.0)
    segment = np.clip(np.searchsorted(knots, clipped, side="right") - 1, 0, len(knots) - 2)
    tangent = knot_tangents[segment]
    m = np.empty((len(points), 3))
    m[:, :2] = (knot_pixels[segment] + (clipped - knots[segment])[:, None] * tangent) * ray_scale + ray_offset
    m[:, 2] = -1.0
    norm = _rows(m)
    unit = m / norm[:, None]
    direction = unit @ rotation.T
    distance = _rows(offset)
    residual[:] = offset - direction * distance[:, None]
    if d_residual.shape[2] == 0:
        return
    d_local = np.einsum("ja,njd->nad", rotation, jacobian)                          # R^T dp
    inv = (1.0 / depth)[:, None]
    d_pixels = (d_local[:, :2] + local[:, :2, None] * inv[:, :, None] * d_local[:, 2:3]) \
        * inv[:, :, None] * pixel_scale[None, :, None]                               # (n, 2, d)
    units = edges / np.maximum(lengths, 1e-300)[:, None]
    d_lengths = np.einsum("ea,ead->ed", units, d_pixels[1:] - d_pixels[:-1])
    d_cumulative = np.vstack([np.zeros((1, d_lengths.shape[1])), np.cumsum(d_lengths, axis=0)])
    d_s = (d_cumulative - s[:, None] * d_cumulative[-1][None]) / total               # (n, d)
    d_m = tangent[:, :, None] * d_s[:, None, :] * ray_scale[None, :, None]           # (n, 2, d), dm_z = 0
    along = np.einsum("na,nad->nd", unit[:, :2], d_m)
    d_unit = -unit[:, :, None] * along[:, None, :]
    d_unit[:, :2] += d_m
    d_unit /= norm[:, None, None]
    d_direction = np.einsum("rc,ncd->nrd", rotation, d_unit)
    d_distance = np.einsum("nc,ncd->nd", offset, jacobian) / np.maximum(distance, 1e-300)[:, None]
    d_residual[:] = jacobian - direction[:, :, None] * d_distance[:, None, :] - distance[:, None, None] * d_direction


def curve_residuals(points, jacobian, camera, targets, constraint_targets, out):
    """Eq. 2 + eq. 3 residuals (N, 3) and Jacobian (N, 3, d): see :func:`._jit_pairing._curve_residuals`."""
    curve_bounds, knot_bounds, knots, knot_pixels, knot_tangents = targets
    residual, d_residual, _ = out
    for k in range(len(curve_bounds) - 1):
        a, b = curve_bounds[k], curve_bounds[k + 1]
        ka, kb = knot_bounds[k], knot_bounds[k + 1]
        pairing(points[a:b], jacobian[a:b], camera, (knots[ka:kb], knot_pixels[ka:kb], knot_tangents[ka:kb - 1]),
                (residual[a:b], d_residual[a:b], None))
    start = curve_bounds[-1]
    residual[start:] = points[start:] - constraint_targets
    if d_residual.shape[2]:
        d_residual[start:] = jacobian[start:]


def curve_jacobian(points, jacobian, camera, targets, constraint_targets, spaces):
    """The Jacobian (N, 3, d) of :func:`curve_residuals` at ``points``: see :func:`._jit_pairing._curve_jacobian`.

    The numpy stand-in keeps no workspace, so it pairs the points again (the same numbers).
    """
    work, d_residual = spaces
    residual = np.empty((len(points), 3))
    curve_residuals(points, jacobian, camera, targets, constraint_targets, (residual, d_residual, work))


def curve_distances(points, camera, targets, constraint_targets):
    """Per-point distances (m, N) for m poses' points (m, N, 3): see :func:`._kernels.curve_distances`."""
    m, count = points.shape[0], points.shape[1]
    out = np.empty((m, count))
    residual = np.empty((count, 3))
    none = np.empty((count, 3, 0))
    for j in range(m):
        curve_residuals(points[j], none, camera, targets, constraint_targets, (residual, none, None))
        out[j] = _rows(residual)
    return out


def linear_points(base, by_parameter, poses):
    """P0 + A x for each pose: (m, 3N) from base (3N,), A^T (d, 3N) and poses (m, d).

    einsum's own loop, not BLAS: single-threaded like the compiled kernel
    (:mod:`._jit_linear` says why).
    """
    return base[None] + np.einsum("md,dn->mn", poses, by_parameter)


def normal_equations(residual, jacobian, weights, ridge, source=None, sign=None):
    """H (d, d) and g (d,) of an IRLS step: see :func:`._kernels.normal_equations`."""
    if source is not None:
        jacobian = jacobian[:, :, source] * sign
    root = np.sqrt(weights)
    scaled = (jacobian * root[:, None, None]).reshape(-1, jacobian.shape[2])
    hessian = scaled.T @ scaled
    hessian[np.diag_indices_from(hessian)] += ridge * np.trace(hessian) / max(len(hessian), 1) + 1e-300
    return hessian, scaled.T @ (residual * root[:, None]).ravel()


# ------------------------------------------------------------------ box QP
def _semidefinite_solve(matrix, rhs):
    """Cholesky solve; pivots below 1e-13 of the largest diagonal are null directions (component 0)."""
    k = len(rhs)
    lower = np.zeros((k, k))
    floor = 1e-13 * (np.abs(np.diag(matrix)).max() if k else 0.0)
    for j in range(k):
        pivot = matrix[j, j] - lower[j, :j] @ lower[j, :j]
        if not pivot > floor:
            continue
        lower[j, j] = np.sqrt(pivot)
        lower[j + 1:, j] = (matrix[j + 1:, j] - lower[j + 1:, :j] @ lower[j, :j]) / lower[j, j]
    seen = np.diag(lower) > 0
    y = np.zeros(k)
    for i in np.flatnonzero(seen):
        y[i] = (rhs[i] - lower[i, :i] @ y[:i]) / lower[i, i]
    x = np.zeros(k)
    for i in np.flatnonzero(seen)[::-1]:
        x[i] = (y[i] - lower[i + 1:, i] @ x[i + 1:]) / lower[i, i]
    return x


def _solve_free(hessian, gradient, x, free):
    """x with H_ff x_f = -(g_f + H_fb x_b), the bound entries of x kept."""
    x = x.copy()
    if free.any():
        rhs = -(gradient[free] + hessian[np.ix_(free, ~free)] @ x[~free])
        x[free] = _semidefinite_solve(hessian[np.ix_(free, free)], rhs)
    return x


def box_qp(hessian, gradient, box, x0, max_iterations):
    """Minimise 0.5 x^T H x + g^T x on lo <= x <= hi, ``box`` = (lo, hi): see :func:`.qp.solve_box_qp`.

    Block principal pivoting with Murty's safeguard, then the primal
    active-set method, as the compiled kernel.
    """
    lo, hi = box
    d = len(gradient)
    unconstrained = _solve_free(hessian, gradient, np.zeros(d), np.ones(d, dtype=bool))
    if np.all((lo <= unconstrained) & (unconstrained <= hi)):
        return unconstrained
    at_lo = ((lo == 0) & (gradient > 0)) | ((lo != 0) & (unconstrained < lo))
    at_hi = ((hi == 0) & (gradient < 0)) | ((hi != 0) & (unconstrained > hi))
    best, spare = d + 1, 3
    for _ in range(12):                                  # _jit_qp.PIVOTING_ROUNDS
        free = ~(at_lo | at_hi)
        x = np.where(at_lo, lo, np.where(at_hi, hi, 0.0))
        if not np.isfinite(x[~free]).all():
            break
        x = _solve_free(hessian, gradient, x, free)
        grad = hessian @ x + gradient
        flip = (free & ((x < lo) | (x > hi))) | (at_lo & (grad < 0)) | (at_hi & (grad > 0))
        count = int(flip.sum())
        if count == 0:
            return x
        if count < best:
            best, spare = count, 3
        elif spare > 0:
            spare -= 1
        else:
            last = np.flatnonzero(flip)[-1]
            flip = np.zeros(d, dtype=bool)
            flip[last] = True
        was_free = flip & free
        at_lo = np.where(flip, was_free & (x < lo), at_lo)
        at_hi = np.where(flip, was_free & (x > hi), at_hi)
    start = unconstrained if len(x0) == 0 else x0
    return _active_set(hessian, gradient, lo, hi, np.clip(start, lo, hi), max_iterations)


def box_qp_factored(hessian, gradient, box, x0, max_iterations, low_rank):
    """:func:`box_qp`: the factor ``low_rank`` (H = C C^T + diag(D)) only makes the compiled kernel faster."""
    return box_qp(hessian, gradient, box, x0, max_iterations)


def _active_set(hessian, gradient, lo, hi, x, max_iterations):
    """The primal active-set method of :func:`._jit_qp._active_set`, from a feasible x."""
    grad = hessian @ x + gradient
    free = ~(((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0)))
    for _ in range(max_iterations):
        if free.any():
            target = _solve_free(hessian, gradient, x, free)
            step = target - x
            with np.errstate(divide="ignore", invalid="ignore"):
                limit = np.where(free & (step < 0), (lo - x) / step,
                                 np.where(free & (step > 0), (hi - x) / step, np.inf))
            t = min(1.0, float(limit.min()))
            x = np.where(free, x + t * step, x)
            if t < 1.0:
                hit = free & (limit <= t * (1 + 1e-12))
                x = np.where(hit, np.where(step < 0, lo, hi), x)
                free &= ~hit
                continue
        grad = hessian @ x + gradient
        wrong = ~free & (((x <= lo) & (grad < 0)) | ((x >= hi) & (grad > 0)))
        if not wrong.any():
            break
        free[np.argmax(np.where(wrong, np.abs(grad), -1.0))] = True
    return np.clip(x, lo, hi)
