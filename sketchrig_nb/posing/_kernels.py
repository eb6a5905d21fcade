"""Compiled inner loops of posing (numba).

Posing problems are tiny (a few dozen curve points, 15 to a few hundred
parameters), so in numpy their cost is the ~1 us overhead of each of the
hundred-odd array operations an IRLS step needs, not arithmetic. These
kernels do the same arithmetic in one compiled pass each:

- :func:`pairing`: the re-projected correspondence of
  :mod:`sketchrig_nb.posing.correspondence` for one curve, its residual and
  closed-form Jacobian;
- :func:`curve_residuals`: eq. 2 + eq. 3 residuals of a whole posing
  problem (every reference curve and the constraint points) and their
  Jacobian, and :func:`curve_distances`, their norms for many poses (the
  cleanup stage);
- :func:`normal_equations`: the weighted normal equations of an IRLS step;
- :func:`box_qp`: the box-constrained QP of every IRLS step
  (:func:`sketchrig_nb.posing.qp.solve_box_qp`).

The maths is documented where the Python callers are; here every loop
names the formula it computes. Kernels are compiled on first use and cached
on disk (``cache=True``, next to this file or in numba's user cache when the
package folder is read-only): the first pose after installation compiles
them (about 20 s on a 2-core machine), later processes load them in about
0.4 s. :func:`warm_up` does that up front; the posing widget runs it in a
background thread when it is created.
"""
from __future__ import annotations

import threading

import numba
import numpy as np

__all__ = ["pairing", "curve_residuals", "curve_distances", "normal_equations",
           "box_qp", "warm_up", "warm_up_in_background"]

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


# Columns of the (n, WORK_COLUMNS) workspace that :func:`pairing` keeps per point:
# camera-space point, depth, pixel, arc-length fraction s, ray direction
# (world), unit ray m/|m| (camera), |m|, distance from the eye, target segment.
_LOCAL, _DEPTH, _PIXEL, _S, _DIRECTION, _UNIT, _RAY_NORM, _DISTANCE, _SEGMENT = 0, 3, 4, 6, 7, 10, 13, 14, 15
WORK_COLUMNS = 16


@_jit
def pairing(points, jacobian, eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset,
            knots, knot_pixels, knot_tangents, residual, d_residual, work):
    """Re-projected pairing of one posed reference curve with its drawn target.

    Writes f_i = p_i - t_i(x) into ``residual`` (n, 3) and, when ``d_residual``
    has d > 0 columns, df/dx = dp/dx - dt/dx into it (n, 3, d), where
    ``t_i = eye + r_i * ray(T(s_i))`` (see :mod:`sketchrig_nb.posing.correspondence`).

    Parameters
    ----------
    points : (n, 3) float
        Posed reference points p_i (world units).
    jacobian : (n, 3, d) float
        dp/dx; d may be 0 when no Jacobian is wanted.
    eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset
        The camera (:class:`sketchrig_nb.posing.correspondence.CameraModel`).
    knots, knot_pixels, knot_tangents : (m,), (m, 2), (m-1, 2) float
        The target: arc-length fractions, pixels and dT/ds per segment.
    residual : (n, 3) float, out
    d_residual : (n, 3, d) float, out
    work : (n, WORK_COLUMNS) float
        Scratch space, so that batches allocate nothing per pose.
    """
    n, d = points.shape[0], d_residual.shape[2]
    # Project: local = R^T (p - eye), depth = -local_z, pixel = local_xy / depth * scale + offset.
    for i in range(n):
        for j in range(3):
            work[i, _LOCAL + j] = ((points[i, 0] - eye[0]) * rotation[0, j] + (points[i, 1] - eye[1]) * rotation[1, j]
                                   + (points[i, 2] - eye[2]) * rotation[2, j])
        work[i, _DEPTH] = -work[i, _LOCAL + 2]
        for a in range(2):
            work[i, _PIXEL + a] = work[i, _LOCAL + a] / work[i, _DEPTH] * pixel_scale[a] + pixel_offset[a]
    # Arc-length fraction s_i of each point along the posed curve's image.
    work[0, _S] = 0.0
    for e in range(n - 1):
        dx, dy = work[e + 1, _PIXEL] - work[e, _PIXEL], work[e + 1, _PIXEL + 1] - work[e, _PIXEL + 1]
        work[e + 1, _S] = work[e, _S] + np.sqrt(dx * dx + dy * dy)
    total = work[n - 1, _S] if work[n - 1, _S] > 0 else 1.0
    for i in range(n):
        work[i, _S] /= total
    # Target t_i = eye + r_i * ray(T(s_i)): the ray through the target pixel, at the point's distance.
    for i in range(n):
        si = min(max(work[i, _S], 0.0), 1.0)
        k = _segment(knots, si)
        work[i, _SEGMENT] = k
        u = si - knots[k]
        m0 = (knot_pixels[k, 0] + u * knot_tangents[k, 0]) * ray_scale[0] + ray_offset[0]
        m1 = (knot_pixels[k, 1] + u * knot_tangents[k, 1]) * ray_scale[1] + ray_offset[1]
        norm = np.sqrt(m0 * m0 + m1 * m1 + 1.0)
        work[i, _RAY_NORM] = norm
        work[i, _UNIT], work[i, _UNIT + 1], work[i, _UNIT + 2] = m0 / norm, m1 / norm, -1.0 / norm
        offset2 = 0.0
        for c in range(3):
            work[i, _DIRECTION + c] = (rotation[c, 0] * work[i, _UNIT] + rotation[c, 1] * work[i, _UNIT + 1]
                                       + rotation[c, 2] * work[i, _UNIT + 2])
            offset2 += (points[i, c] - eye[c]) ** 2
        work[i, _DISTANCE] = np.sqrt(offset2)
        for c in range(3):
            residual[i, c] = points[i, c] - eye[c] - work[i, _DIRECTION + c] * work[i, _DISTANCE]
    if d > 0:
        _pairing_jacobian(points, jacobian, eye, rotation, pixel_scale, ray_scale, knot_tangents, total, work,
                          d_residual)


@_jit
def _pairing_jacobian(points, jacobian, eye, rotation, pixel_scale, ray_scale, knot_tangents, total, work,
                      d_residual):
    """df/dx (n, 3, d) of :func:`pairing`, from the quantities it left in ``work``."""
    n, d = points.shape[0], jacobian.shape[2]
    # d(pixels)/dx through the perspective divide: (n, 2, d)
    d_pixels = np.empty((n, 2, d))
    for i in range(n):
        inv = 1.0 / work[i, _DEPTH]
        for c in range(d):
            dl0 = (rotation[0, 0] * jacobian[i, 0, c] + rotation[1, 0] * jacobian[i, 1, c]
                   + rotation[2, 0] * jacobian[i, 2, c])
            dl1 = (rotation[0, 1] * jacobian[i, 0, c] + rotation[1, 1] * jacobian[i, 1, c]
                   + rotation[2, 1] * jacobian[i, 2, c])
            dl2 = (rotation[0, 2] * jacobian[i, 0, c] + rotation[1, 2] * jacobian[i, 1, c]
                   + rotation[2, 2] * jacobian[i, 2, c])
            d_pixels[i, 0, c] = (dl0 + work[i, _LOCAL] * inv * dl2) * inv * pixel_scale[0]
            d_pixels[i, 1, c] = (dl1 + work[i, _LOCAL + 1] * inv * dl2) * inv * pixel_scale[1]
    # d(cumulative arc length)/dx, then d s_i = (d cum_i - s_i d cum_last) / total
    d_cumulative = np.zeros((n, d))
    for e in range(n - 1):
        dx, dy = work[e + 1, _PIXEL] - work[e, _PIXEL], work[e + 1, _PIXEL + 1] - work[e, _PIXEL + 1]
        length = max(np.sqrt(dx * dx + dy * dy), 1e-300)
        ux, uy = dx / length, dy / length
        for c in range(d):
            d_cumulative[e + 1, c] = d_cumulative[e, c] + ux * (d_pixels[e + 1, 0, c] - d_pixels[e, 0, c]) \
                + uy * (d_pixels[e + 1, 1, c] - d_pixels[e, 1, c])
    for i in range(n):
        k = int(work[i, _SEGMENT])
        inv_norm = 1.0 / work[i, _RAY_NORM]
        inv_distance = 1.0 / max(work[i, _DISTANCE], 1e-300)
        u0, u1, u2 = work[i, _UNIT], work[i, _UNIT + 1], work[i, _UNIT + 2]
        for c in range(d):
            d_s = (d_cumulative[i, c] - work[i, _S] * d_cumulative[n - 1, c]) / total
            # d(unit ray) from dm = (dT/ds * ds) * ray_scale, dm_z = 0
            dm0 = knot_tangents[k, 0] * d_s * ray_scale[0]
            dm1 = knot_tangents[k, 1] * d_s * ray_scale[1]
            along = u0 * dm0 + u1 * dm1
            du0 = (dm0 - u0 * along) * inv_norm
            du1 = (dm1 - u1 * along) * inv_norm
            du2 = -u2 * along * inv_norm
            d_distance = ((points[i, 0] - eye[0]) * jacobian[i, 0, c] + (points[i, 1] - eye[1]) * jacobian[i, 1, c]
                          + (points[i, 2] - eye[2]) * jacobian[i, 2, c]) * inv_distance
            for r in range(3):
                d_direction = rotation[r, 0] * du0 + rotation[r, 1] * du1 + rotation[r, 2] * du2
                d_residual[i, r, c] = (jacobian[i, r, c] - work[i, _DIRECTION + r] * d_distance
                                       - work[i, _DISTANCE] * d_direction)


@_jit
def curve_residuals(points, jacobian, eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset,
                    curve_bounds, knot_bounds, knots, knot_pixels, knot_tangents, constraint_targets,
                    residual, d_residual, work):
    """Eq. 2 + eq. 3 residuals of a whole posing problem, and their Jacobian.

    Points are the K reference curves, one after another (curve k is rows
    ``curve_bounds[k]:curve_bounds[k+1]``, its target's knots rows
    ``knot_bounds[k]:knot_bounds[k+1]``), then the constraint points, whose
    residual is their offset from ``constraint_targets`` (eq. 3). Writes
    into ``residual`` (N, 3) and, when it has d > 0 columns,
    ``d_residual`` (N, 3, d); ``jacobian`` (N, 3, d) is dp/dx. ``work`` is
    (N, WORK_COLUMNS) scratch space.
    """
    for k in range(len(curve_bounds) - 1):
        a, b = curve_bounds[k], curve_bounds[k + 1]
        ka, kb = knot_bounds[k], knot_bounds[k + 1]
        pairing(points[a:b], jacobian[a:b], eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset,
                knots[ka:kb], knot_pixels[ka:kb], knot_tangents[ka:kb - 1], residual[a:b], d_residual[a:b],
                work[a:b])
    start = curve_bounds[len(curve_bounds) - 1]
    d = d_residual.shape[2]
    for i in range(start, points.shape[0]):
        for c in range(3):
            residual[i, c] = points[i, c] - constraint_targets[i - start, c]
            for p in range(d):
                d_residual[i, c, p] = jacobian[i, c, p]


@_jit
def curve_distances(points, eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset,
                    curve_bounds, knot_bounds, knots, knot_pixels, knot_tangents, constraint_targets):
    """Per-point distances ||f_i|| (m, N) of :func:`curve_residuals` for m poses' points (m, N, 3)."""
    m, count = points.shape[0], points.shape[1]
    out = np.empty((m, count))
    residual = np.empty((count, 3))
    no_jacobian = np.empty((count, 3, 0))
    work = np.empty((count, WORK_COLUMNS))
    for j in range(m):
        curve_residuals(points[j], no_jacobian, eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset,
                        curve_bounds, knot_bounds, knots, knot_pixels, knot_tangents, constraint_targets,
                        residual, no_jacobian, work)
        for i in range(count):
            out[j, i] = np.sqrt(residual[i, 0] ** 2 + residual[i, 1] ** 2 + residual[i, 2] ** 2)
    return out


@_jit
def normal_equations(residual, jacobian, weights, ridge):
    """IRLS normal equations H = sum_i w_i J_i^T J_i + ridge (d, d) and g = sum_i w_i J_i^T f_i (d,).

    ``residual`` (N, 3), ``jacobian`` (N, 3, d), ``weights`` (N,): the
    majoriser weights w_i / ||f_i|| of the current step. ``ridge`` times
    the mean of H's diagonal is added to the diagonal.
    """
    count, d = residual.shape[0], jacobian.shape[2]
    scaled = np.empty((3 * count, d))
    scaled_residual = np.empty(3 * count)
    for i in range(count):
        root = np.sqrt(weights[i])
        for c in range(3):
            scaled_residual[3 * i + c] = root * residual[i, c]
            for p in range(d):
                scaled[3 * i + c, p] = root * jacobian[i, c, p]
    hessian = scaled.T @ scaled
    mean = 0.0
    for p in range(d):
        mean += hessian[p, p] / d
    for p in range(d):
        hessian[p, p] += ridge * mean + 1e-300
    return hessian, scaled.T @ scaled_residual


# ------------------------------------------------------------------ box QP
# Written with scalar loops only (no numpy.linalg, no boolean-array algebra):
# that keeps the compile on first use to about a second.

@_jit
def _solve_block(hessian, gradient, x, free):
    """Solve H_ff x_f = -(g_f + H_fb x_b) for the free variables, in place in x."""
    d = len(gradient)
    ids = np.empty(d, dtype=np.int64)
    k = 0
    for i in range(d):
        if free[i]:
            ids[k] = i
            k += 1
    block = np.empty((k, k))
    rhs = np.empty(k)
    for a in range(k):
        row = ids[a]
        total = gradient[row]
        for b in range(d):
            if not free[b]:
                total += hessian[row, b] * x[b]
        rhs[a] = -total
        for b in range(k):
            block[a, b] = hessian[row, ids[b]]
    solution = _semidefinite_solve(block, rhs)
    for a in range(k):
        x[ids[a]] = solution[a]


@_jit
def _semidefinite_solve(matrix, rhs):
    """x with matrix @ x = rhs for a symmetric positive semi-definite matrix.

    Cholesky; a pivot below 1e-13 of the largest diagonal marks a direction
    the matrix does not see, whose component is set to 0 (shapes that move
    the curves identically, or not at all). Exact for positive definite
    matrices; for singular ones a solution when rhs is in the range.
    """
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
            continue                      # a null direction: column j stays zero
        lower[j, j] = np.sqrt(total)
        for i in range(j + 1, k):
            value = matrix[i, j]
            for p in range(j):
                value -= lower[i, p] * lower[j, p]
            lower[i, j] = value / lower[j, j]
    y = np.zeros(k)
    for i in range(k):
        if lower[i, i] > 0:
            value = rhs[i]
            for p in range(i):
                value -= lower[i, p] * y[p]
            y[i] = value / lower[i, i]
    x = np.zeros(k)
    for i in range(k - 1, -1, -1):
        if lower[i, i] > 0:
            value = y[i]
            for p in range(i + 1, k):
                value -= lower[p, i] * x[p]
            x[i] = value / lower[i, i]
    return x


@_jit
def _qp_gradient(hessian, gradient, x, out):
    """out = H x + g."""
    d = len(gradient)
    for i in range(d):
        total = gradient[i]
        for j in range(d):
            total += hessian[i, j] * x[j]
        out[i] = total


#: Block pivoting rounds before the active-set method takes over. Pivoting settles in
#: 2 to 4 rounds on most posing steps; on the badly conditioned Hessians of 50
#: shapes under one curve it can flip variables for 2 d + 10 rounds and fail, and
#: the active-set method then needs 40 to 70 solves anyway (measured on ICT-FaceKit).
PIVOTING_ROUNDS = 12


@_jit
def _block_pivoting(hessian, gradient, lo, hi, at_lo, at_hi, backups, x, max_rounds):
    """Block principal pivoting with Murty's single-pivot safeguard; writes x, False if it stalls.

    See :func:`sketchrig_nb.posing.qp.solve_box_qp`. ``at_lo``/``at_hi`` (d,)
    bool are the starting guess of which variables sit at which bound, and
    are updated in place.
    """
    d = len(gradient)
    free = np.empty(d, dtype=np.bool_)
    grad = np.empty(d)
    flip = np.empty(d, dtype=np.bool_)
    best, spare = d + 1, backups
    for _ in range(max_rounds):
        for i in range(d):
            free[i] = not (at_lo[i] or at_hi[i])
            x[i] = lo[i] if at_lo[i] else (hi[i] if at_hi[i] else 0.0)
            if not free[i] and not np.isfinite(x[i]):
                return False
        _solve_block(hessian, gradient, x, free)
        _qp_gradient(hessian, gradient, x, grad)
        count, last = 0, -1
        for i in range(d):
            # infeasible: a free variable outside its bounds, or a bound one the gradient pulls inside
            flip[i] = (free[i] and (x[i] < lo[i] or x[i] > hi[i])) or (at_lo[i] and grad[i] < 0) \
                or (at_hi[i] and grad[i] > 0)
            if flip[i]:
                count += 1
                last = i
        if count == 0:
            return True
        if count < best:
            best, spare = count, backups
        elif spare > 0:
            spare -= 1
        else:
            for i in range(d):
                flip[i] = i == last
        for i in range(d):
            if flip[i]:
                if free[i]:
                    at_lo[i], at_hi[i] = x[i] < lo[i], x[i] > hi[i]
                else:
                    at_lo[i], at_hi[i] = False, False
    return False


@_jit
def _active_set(hessian, gradient, lo, hi, x, max_iterations):
    """Primal active-set method for the box QP from a feasible x (the stall fallback).

    Newton steps on the free variables, a ratio test that fixes the first
    variable to reach a bound, and release of the fixed variable whose
    multiplier has the wrong sign the most.
    """
    d = len(gradient)
    x = x.copy()
    grad = np.empty(d)
    _qp_gradient(hessian, gradient, x, grad)
    free = np.empty(d, dtype=np.bool_)
    for i in range(d):
        free[i] = not ((x[i] <= lo[i] and grad[i] > 0) or (x[i] >= hi[i] and grad[i] < 0))
    limit = np.empty(d)
    target = np.empty(d)
    for _ in range(max_iterations):
        if free.any():
            target[:] = x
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
        _qp_gradient(hessian, gradient, x, grad)
        worst, worst_size = -1, -1.0
        for i in range(d):
            if not free[i] and ((x[i] <= lo[i] and grad[i] < 0) or (x[i] >= hi[i] and grad[i] > 0)):
                if abs(grad[i]) > worst_size:
                    worst, worst_size = i, abs(grad[i])
        if worst < 0:
            break
        free[worst] = True
    for i in range(d):
        x[i] = min(max(x[i], lo[i]), hi[i])
    return x


@_jit
def box_qp(hessian, gradient, lo, hi, x0, max_iterations):
    """Minimise 0.5 x^T H x + g^T x on lo <= x <= hi: see :func:`sketchrig_nb.posing.qp.solve_box_qp`.

    ``x0`` (d,) starts the active-set fallback; an empty array means "from
    the clipped unconstrained minimiser".
    """
    d = len(gradient)
    unconstrained = np.zeros(d)
    everything = np.ones(d, dtype=np.bool_)
    _solve_block(hessian, gradient, unconstrained, everything)
    inside = True
    for i in range(d):
        inside = inside and lo[i] <= unconstrained[i] <= hi[i]
    if inside:
        return unconstrained
    x = np.empty(d)
    # Warm start: variables at a bound (a step bound of 0) that the gradient pushes
    # against, and those the unconstrained minimiser puts beyond any other bound.
    at_lo = np.empty(d, dtype=np.bool_)
    at_hi = np.empty(d, dtype=np.bool_)
    for i in range(d):
        at_lo[i] = (lo[i] == 0 and gradient[i] > 0) or (lo[i] != 0 and unconstrained[i] < lo[i])
        at_hi[i] = (hi[i] == 0 and gradient[i] < 0) or (hi[i] != 0 and unconstrained[i] > hi[i])
    if _block_pivoting(hessian, gradient, lo, hi, at_lo, at_hi, 3, x, PIVOTING_ROUNDS):
        return x
    start = unconstrained.copy() if len(x0) == 0 else x0.copy()
    for i in range(d):
        start[i] = min(max(start[i], lo[i]), hi[i])
    return _active_set(hessian, gradient, lo, hi, start, max_iterations)


# ----------------------------------------------------------------- warm-up
def warm_up() -> None:
    """Compile (or load from the disk cache) every kernel, on a tiny problem."""
    n, d = 4, 2
    points = np.column_stack([np.linspace(-1, 1, n), np.zeros(n), np.full(n, -10.0)])
    jacobian = np.ones((n, 3, d))
    camera = (np.zeros(3), np.eye(3), np.ones(2), np.zeros(2), np.ones(2), np.zeros(2))
    knots, knot_pixels, tangents = np.array([0.0, 1.0]), np.array([[0.0, 0.0], [1.0, 0.0]]), np.zeros((2, 2))
    bounds = np.array([0, n], dtype=np.int64), np.array([0, 2], dtype=np.int64)
    residual, d_residual = np.empty((n, 3)), np.empty((n, 3, d))
    work = np.empty((n, WORK_COLUMNS))
    curve_residuals(points, jacobian, *camera, *bounds, knots, knot_pixels, tangents, np.empty((0, 3)),
                    residual, d_residual, work)
    curve_residuals(points, np.empty((n, 3, 0)), *camera, *bounds, knots, knot_pixels, tangents,
                    np.empty((0, 3)), residual, np.empty((n, 3, 0)), work)
    curve_distances(points[None].copy(), *camera, *bounds, knots, knot_pixels, tangents, np.empty((0, 3)))
    pairing(points, jacobian, *camera, knots, knot_pixels, tangents, residual, d_residual, work)
    hessian, gradient = normal_equations(residual, d_residual, np.ones(n), 1e-10)
    box_qp(hessian + np.eye(d), gradient, np.full(d, -1.0), np.ones(d), np.empty(0), 10)


_warming = None


def warm_up_in_background() -> threading.Thread:
    """Start :func:`warm_up` in a daemon thread (once per process) and return it."""
    global _warming
    if _warming is None:
        _warming = threading.Thread(target=warm_up, name="sketchrig-warm-up", daemon=True)
        _warming.start()
    return _warming
