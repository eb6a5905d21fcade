"""Compiled inner loops of posing (numba).

Posing problems are tiny (a few dozen curve points, 15 to a few hundred
parameters), so in numpy their cost is the ~1 us overhead of each of the
hundred-odd array operations an IRLS step needs, not arithmetic. These
kernels do the same arithmetic in one compiled pass each:

- :func:`pairing`: the re-projected correspondence of
  :mod:`sketchrig_nb.correspondence`, its residual and closed-form Jacobian;
- :func:`batch_pairing_distances`: the same pairing's distances for many
  candidate poses (the cleanup stage);
- :func:`box_qp`: the box-constrained QP of every IRLS step
  (:func:`sketchrig_nb.solvers.solve_box_qp`).

The maths is documented where the Python callers are; here every loop
names the formula it computes. Kernels are compiled on first use and cached
on disk (``cache=True``), so only the first call after installation pays
the few seconds of compilation.
"""
from __future__ import annotations

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)


# ----------------------------------------------------------- correspondence
@_jit
def _segment(knots, s):
    """Index of the target segment holding arc-length fraction s (searchsorted 'right' - 1, clamped)."""
    lo, hi = 0, len(knots)
    while lo < hi:                       # first knot > s
        mid = (lo + hi) // 2
        if knots[mid] <= s:
            lo = mid + 1
        else:
            hi = mid
    return min(max(lo - 1, 0), len(knots) - 2)


@_jit
def _project(points, eye, rotation, pixel_scale, pixel_offset):
    """Camera-space points (n, 3), depths (n,) and pixels (n, 2) of world points (n, 3)."""
    n = points.shape[0]
    local = np.empty((n, 3))
    pixels = np.empty((n, 2))
    depth = np.empty(n)
    for i in range(n):
        for j in range(3):
            local[i, j] = ((points[i, 0] - eye[0]) * rotation[0, j] + (points[i, 1] - eye[1]) * rotation[1, j]
                           + (points[i, 2] - eye[2]) * rotation[2, j])
        depth[i] = -local[i, 2]
        for a in range(2):
            pixels[i, a] = local[i, a] / depth[i] * pixel_scale[a] + pixel_offset[a]
    return local, depth, pixels


@_jit
def _arc_fractions(pixels):
    """Image arc-length fractions s (n,), edge lengths (n-1,) and the total length of a polyline."""
    n = pixels.shape[0]
    lengths = np.empty(max(n - 1, 0))
    s = np.zeros(n)
    for e in range(n - 1):
        dx, dy = pixels[e + 1, 0] - pixels[e, 0], pixels[e + 1, 1] - pixels[e, 1]
        lengths[e] = np.sqrt(dx * dx + dy * dy)
        s[e + 1] = s[e] + lengths[e]
    total = s[n - 1] if s[n - 1] > 0 else 1.0
    for i in range(n):
        s[i] /= total
    return s, lengths, total


@_jit
def pairing(points, jacobian, eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset,
            knots, knot_pixels, knot_tangents, residual, d_residual):
    """Re-projected pairing of one posed reference curve with its drawn target.

    Writes f_i = p_i - t_i(x) into ``residual`` (n, 3) and, when ``d_residual``
    has d > 0 columns, df/dx = dp/dx - dt/dx into it (n, 3, d), where
    ``t_i = eye + r_i * ray(T(s_i))`` (see :mod:`sketchrig_nb.correspondence`).

    Parameters
    ----------
    points : (n, 3) float
        Posed reference points p_i (world units).
    jacobian : (n, 3, d) float
        dp/dx; d may be 0 when no Jacobian is wanted.
    eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset
        The camera (:class:`sketchrig_nb.correspondence.CameraModel`).
    knots, knot_pixels, knot_tangents : (m,), (m, 2), (m-1, 2) float
        The target: arc-length fractions, pixels and dT/ds per segment.
    residual : (n, 3) float, out
    d_residual : (n, 3, d) float, out
    """
    n, d = points.shape[0], d_residual.shape[2]
    local, depth, pixels = _project(points, eye, rotation, pixel_scale, pixel_offset)
    s, lengths, total = _arc_fractions(pixels)
    segments = np.empty(n, dtype=np.int64)
    directions = np.empty((n, 3))
    units = np.empty((n, 3))            # m / |m|, camera space
    ray_norms = np.empty(n)
    distances = np.empty(n)
    for i in range(n):
        si = min(max(s[i], 0.0), 1.0)
        k = _segment(knots, si)
        segments[i] = k
        u = si - knots[k]
        m0 = (knot_pixels[k, 0] + u * knot_tangents[k, 0]) * ray_scale[0] + ray_offset[0]
        m1 = (knot_pixels[k, 1] + u * knot_tangents[k, 1]) * ray_scale[1] + ray_offset[1]
        norm = np.sqrt(m0 * m0 + m1 * m1 + 1.0)
        ray_norms[i] = norm
        units[i, 0], units[i, 1], units[i, 2] = m0 / norm, m1 / norm, -1.0 / norm
        offset2 = 0.0
        for c in range(3):
            directions[i, c] = (rotation[c, 0] * units[i, 0] + rotation[c, 1] * units[i, 1]
                                + rotation[c, 2] * units[i, 2])
            offset2 += (points[i, c] - eye[c]) ** 2
        distances[i] = np.sqrt(offset2)
        for c in range(3):
            residual[i, c] = points[i, c] - eye[c] - directions[i, c] * distances[i]
    if d == 0:
        return
    # d(pixels)/dx through the perspective divide: (n, 2, d)
    d_pixels = np.empty((n, 2, d))
    for i in range(n):
        inv = 1.0 / depth[i]
        for c in range(d):
            dl0 = rotation[0, 0] * jacobian[i, 0, c] + rotation[1, 0] * jacobian[i, 1, c] + rotation[2, 0] * jacobian[i, 2, c]
            dl1 = rotation[0, 1] * jacobian[i, 0, c] + rotation[1, 1] * jacobian[i, 1, c] + rotation[2, 1] * jacobian[i, 2, c]
            dl2 = rotation[0, 2] * jacobian[i, 0, c] + rotation[1, 2] * jacobian[i, 1, c] + rotation[2, 2] * jacobian[i, 2, c]
            d_pixels[i, 0, c] = (dl0 + local[i, 0] * inv * dl2) * inv * pixel_scale[0]
            d_pixels[i, 1, c] = (dl1 + local[i, 1] * inv * dl2) * inv * pixel_scale[1]
    # d(cumulative arc length)/dx, then d s_i = (d cum_i - s_i d cum_last) / total
    d_cumulative = np.zeros((n, d))
    for e in range(n - 1):
        length = max(lengths[e], 1e-300)
        ux = (pixels[e + 1, 0] - pixels[e, 0]) / length
        uy = (pixels[e + 1, 1] - pixels[e, 1]) / length
        for c in range(d):
            d_cumulative[e + 1, c] = d_cumulative[e, c] + ux * (d_pixels[e + 1, 0, c] - d_pixels[e, 0, c]) \
                + uy * (d_pixels[e + 1, 1, c] - d_pixels[e, 1, c])
    for i in range(n):
        k = segments[i]
        inv_norm = 1.0 / ray_norms[i]
        inv_distance = 1.0 / max(distances[i], 1e-300)
        for c in range(d):
            d_s = (d_cumulative[i, c] - s[i] * d_cumulative[n - 1, c]) / total
            dm0 = knot_tangents[k, 0] * d_s * ray_scale[0]
            dm1 = knot_tangents[k, 1] * d_s * ray_scale[1]
            along = units[i, 0] * dm0 + units[i, 1] * dm1
            du0 = (dm0 - units[i, 0] * along) * inv_norm
            du1 = (dm1 - units[i, 1] * along) * inv_norm
            du2 = -units[i, 2] * along * inv_norm
            d_distance = ((points[i, 0] - eye[0]) * jacobian[i, 0, c] + (points[i, 1] - eye[1]) * jacobian[i, 1, c]
                          + (points[i, 2] - eye[2]) * jacobian[i, 2, c]) * inv_distance
            for r in range(3):
                d_direction = rotation[r, 0] * du0 + rotation[r, 1] * du1 + rotation[r, 2] * du2
                d_residual[i, r, c] = jacobian[i, r, c] - directions[i, r] * d_distance - distances[i] * d_direction


@_jit
def batch_pairing_distances(points, eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset,
                            knots, knot_pixels, knot_tangents):
    """||p_i - t_i(x)|| for m candidate poses of one curve: points (m, n, 3) -> (m, n)."""
    m, n = points.shape[0], points.shape[1]
    out = np.empty((m, n))
    residual = np.empty((n, 3))
    no_jacobian = np.empty((n, 3, 0))
    for j in range(m):
        pairing(points[j], no_jacobian, eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset,
                knots, knot_pixels, knot_tangents, residual, no_jacobian)
        for i in range(n):
            out[j, i] = np.sqrt(residual[i, 0] ** 2 + residual[i, 1] ** 2 + residual[i, 2] ** 2)
    return out


# ------------------------------------------------------------------ box QP
@_jit
def _solve_block(hessian, gradient, x, free):
    """Solve H_ff x_f = -(g_f + H_fb x_b) for the free variables, in place in x.

    Cholesky for the (positive definite) block; least squares when it is
    singular, like ``numpy.linalg.lstsq``.
    """
    ids = np.flatnonzero(free)
    fixed = np.flatnonzero(~free)
    k = len(ids)
    block = np.empty((k, k))
    rhs = np.empty(k)
    for a in range(k):
        total = gradient[ids[a]]
        for b in fixed:
            total += hessian[ids[a], b] * x[b]
        rhs[a] = -total
        for b in range(k):
            block[a, b] = hessian[ids[a], ids[b]]
    solution = _cholesky_solve(block, rhs)
    if solution is None:
        solution = np.linalg.lstsq(block, rhs)[0]
    for a in range(k):
        x[ids[a]] = solution[a]


@_jit
def _cholesky_solve(matrix, rhs):
    """x with matrix @ x = rhs for symmetric positive definite matrix; None if it is not (numerically)."""
    k = len(rhs)
    lower = np.zeros((k, k))
    scale = 0.0
    for a in range(k):
        scale = max(scale, abs(matrix[a, a]))
    floor = 1e-13 * scale
    for j in range(k):
        total = matrix[j, j]
        for p in range(j):
            total -= lower[j, p] * lower[j, p]
        if not total > floor:
            return None
        lower[j, j] = np.sqrt(total)
        for i in range(j + 1, k):
            value = matrix[i, j]
            for p in range(j):
                value -= lower[i, p] * lower[j, p]
            lower[i, j] = value / lower[j, j]
    y = np.empty(k)
    for i in range(k):
        value = rhs[i]
        for p in range(i):
            value -= lower[i, p] * y[p]
        y[i] = value / lower[i, i]
    x = np.empty(k)
    for i in range(k - 1, -1, -1):
        value = y[i]
        for p in range(i + 1, k):
            value -= lower[p, i] * x[p]
        x[i] = value / lower[i, i]
    return x


@_jit
def _block_pivoting(hessian, gradient, lo, hi, at_lo, at_hi, backups):
    """Block principal pivoting with Murty's single-pivot safeguard.

    Returns (x, True) on success, (x, False) if it stalls: see
    :func:`sketchrig_nb.solvers.solve_box_qp`.
    """
    d = len(gradient)
    at_lo, at_hi = at_lo.copy(), at_hi.copy()
    best, spare = d + 1, backups
    x = np.zeros(d)
    for _ in range(2 * d + 10):
        free = ~(at_lo | at_hi)
        for i in range(d):
            x[i] = lo[i] if at_lo[i] else (hi[i] if at_hi[i] else 0.0)
            if not free[i] and not np.isfinite(x[i]):
                return x, False
        if free.any():
            _solve_block(hessian, gradient, x, free)
        grad = hessian @ x + gradient
        below = free & (x < lo)
        above = free & (x > hi)
        release = (at_lo & (grad < 0)) | (at_hi & (grad > 0))
        infeasible = below | above | release
        count = int(infeasible.sum())
        if count == 0:
            return x, True
        if count < best:
            best, spare = count, backups
        elif spare > 0:
            spare -= 1
        else:
            last = np.flatnonzero(infeasible)[-1]
            only = np.zeros(d, dtype=np.bool_)
            only[last] = True
            below, above, release = below & only, above & only, release & only
        at_lo = (at_lo & ~release) | below
        at_hi = (at_hi & ~release) | above
    return x, False


@_jit
def _active_set(hessian, gradient, lo, hi, x, max_iterations):
    """Primal active-set method for the box QP from a feasible x (the stall fallback).

    Newton steps on the free variables, a ratio test that fixes the first
    variable to reach a bound, and release of the fixed variable whose
    multiplier has the wrong sign the most.
    """
    d = len(gradient)
    x = x.copy()
    grad = hessian @ x + gradient
    free = ~(((x <= lo) & (grad > 0)) | ((x >= hi) & (grad < 0)))
    limit = np.empty(d)
    for _ in range(max_iterations):
        if free.any():
            target = x.copy()
            _solve_block(hessian, gradient, target, free)
            t = 1.0
            for i in range(d):
                limit[i] = np.inf
                step = target[i] - x[i]
                if free[i] and step < 0:
                    limit[i] = (lo[i] - x[i]) / step
                elif free[i] and step > 0:
                    limit[i] = (hi[i] - x[i]) / step
                t = min(t, limit[i])
            for i in range(d):
                if free[i]:
                    step = target[i] - x[i]
                    x[i] += t * step
                    if t < 1.0 and limit[i] <= t * (1 + 1e-12):
                        x[i] = lo[i] if step < 0 else hi[i]
                        free[i] = False
            if t < 1.0:
                continue
        grad = hessian @ x + gradient
        worst, worst_size = -1, -1.0
        for i in range(d):
            if not free[i] and ((x[i] <= lo[i] and grad[i] < 0) or (x[i] >= hi[i] and grad[i] > 0)):
                if abs(grad[i]) > worst_size:
                    worst, worst_size = i, abs(grad[i])
        if worst < 0:
            break
        free[worst] = True
    return np.minimum(np.maximum(x, lo), hi)


@_jit
def box_qp(hessian, gradient, lo, hi, x0, max_iterations):
    """Minimise 0.5 x^T H x + g^T x on lo <= x <= hi: see :func:`sketchrig_nb.solvers.solve_box_qp`.

    ``x0`` (d,) starts the active-set fallback; an empty array means "from
    the clipped unconstrained minimiser".
    """
    d = len(gradient)
    unconstrained = np.zeros(d)
    _solve_block(hessian, gradient, unconstrained, np.ones(d, dtype=np.bool_))
    if np.all(unconstrained >= lo) and np.all(unconstrained <= hi):
        return unconstrained
    at_lo = (lo == 0) & (gradient > 0)
    at_hi = (hi == 0) & (gradient < 0)
    if at_lo.any() or at_hi.any():
        x, ok = _block_pivoting(hessian, gradient, lo, hi, at_lo, at_hi, 3)
        if ok:
            return x
    x, ok = _block_pivoting(hessian, gradient, lo, hi, unconstrained < lo, unconstrained > hi, 3)
    if ok:
        return x
    start = unconstrained if len(x0) == 0 else x0
    return _active_set(hessian, gradient, lo, hi, np.minimum(np.maximum(start, lo), hi), max_iterations)
