"""Compiled (numba) correspondence, residuals and normal equations of posing; see :mod:`._kernels`.

Every loop names the formula it computes; the maths is documented where the
Python callers are (:mod:`.correspondence`, :mod:`.problem`, :mod:`.irls`).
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


# Columns of the (n, WORK_COLUMNS) workspace that :func:`pairing` keeps per point:
# camera-space point, depth, pixel, arc-length fraction s, ray direction
# (world), unit ray m/|m| (camera), |m|, distance from the eye, target segment,
# and (first row only) the curve's image length, so that :func:`_curve_jacobian`
# can differentiate later what one pass without a Jacobian paired.
_LOCAL, _DEPTH, _PIXEL, _S, _DIRECTION, _UNIT, _RAY_NORM, _DISTANCE, _SEGMENT, _TOTAL = (
    0, 3, 4, 6, 7, 10, 13, 14, 15, 16)
WORK_COLUMNS = 17


@_jit
def _pairing(points, jacobian, camera, target, out):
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
    camera : tuple (eye, rotation, pixel_scale, pixel_offset, ray_scale, ray_offset)
        The camera (:attr:`sketchrig_nb.posing.correspondence.CameraModel.kernel_args`).
    target : tuple (knots (m,), knot_pixels (m, 2), knot_tangents (m-1, 2)) float
        The target: arc-length fractions, pixels and dT/ds per segment.
    out : tuple (residual (n, 3), d_residual (n, 3, d), work (n, WORK_COLUMNS)) float
        Written: the residual, its Jacobian, and the scratch space (so
        batches allocate nothing per pose) the Jacobian can later be made from.
    """
    knot_tangents = target[2]
    residual, d_residual, work = out
    total = _image_fractions(points, camera, work)
    _reprojected_residuals(points, camera, target, residual, work)
    if d_residual.shape[2] > 0:
        _pairing_jacobian(points, jacobian, camera, knot_tangents, total, (work, d_residual))


@_jit
def _image_fractions(points, camera, work):
    """Project the posed points and take each one's arc-length fraction s_i of the curve's image, into ``work``.

    Returns the image's length (pixels; 1 for a curve of no length).
    """
    eye, rotation, pixel_scale, pixel_offset, _, _ = camera
    n = points.shape[0]
    # The camera in locals: the loops below write ``work``, which the compiler cannot tell apart from
    # the arrays they read, so it reloaded each entry on every point (same arithmetic, same bits).
    e0, e1, e2 = eye[0], eye[1], eye[2]
    r00, r01, r02 = rotation[0, 0], rotation[0, 1], rotation[0, 2]
    r10, r11, r12 = rotation[1, 0], rotation[1, 1], rotation[1, 2]
    r20, r21, r22 = rotation[2, 0], rotation[2, 1], rotation[2, 2]
    scale0, scale1, shift0, shift1 = pixel_scale[0], pixel_scale[1], pixel_offset[0], pixel_offset[1]
    # Project: local = R^T (p - eye), depth = -local_z, pixel = local_xy / depth * scale + offset.
    for i in range(n):
        o0, o1, o2 = points[i, 0] - e0, points[i, 1] - e1, points[i, 2] - e2
        local0 = o0 * r00 + o1 * r10 + o2 * r20
        local1 = o0 * r01 + o1 * r11 + o2 * r21
        local2 = o0 * r02 + o1 * r12 + o2 * r22
        depth = -local2
        row = work[i]
        row[_LOCAL], row[_LOCAL + 1], row[_LOCAL + 2], row[_DEPTH] = local0, local1, local2, depth
        row[_PIXEL] = local0 / depth * scale0 + shift0
        row[_PIXEL + 1] = local1 / depth * scale1 + shift1
    # Arc-length fraction s_i of each point along the posed curve's image.
    work[0, _S] = 0.0
    for e in range(n - 1):
        dx, dy = work[e + 1, _PIXEL] - work[e, _PIXEL], work[e + 1, _PIXEL + 1] - work[e, _PIXEL + 1]
        work[e + 1, _S] = work[e, _S] + np.sqrt(dx * dx + dy * dy)
    total = work[n - 1, _S] if work[n - 1, _S] > 0 else 1.0
    work[0, _TOTAL] = total
    for i in range(n):
        work[i, _S] /= total
    return total


@_jit
def _reprojected_residuals(points, camera, target, residual, work):
    """Each point's target t_i = eye + r_i * ray(T(s_i)) and residual p_i - t_i, from the fractions in ``work``.

    The ray goes through the target pixel at s_i, the target point sits on
    it at the posed point's distance from the eye.
    """
    eye, rotation, _, _, ray_scale, ray_offset = camera
    knots, knot_pixels, knot_tangents = target
    n = points.shape[0]
    e0, e1, e2 = eye[0], eye[1], eye[2]
    r00, r01, r02 = rotation[0, 0], rotation[0, 1], rotation[0, 2]
    r10, r11, r12 = rotation[1, 0], rotation[1, 1], rotation[1, 2]
    r20, r21, r22 = rotation[2, 0], rotation[2, 1], rotation[2, 2]
    ray0, ray1, ray_shift0, ray_shift1 = ray_scale[0], ray_scale[1], ray_offset[0], ray_offset[1]
    # s_i never decreases along the curve, so each point's target segment is found by walking on
    # from the last one's: the segment _segment's bisection finds, without its mispredicted branches.
    count, after = len(knots), 0                 # after: how many knots are <= s (bisect_right)
    for i in range(n):
        row = work[i]
        si = min(max(row[_S], 0.0), 1.0)
        while after < count and knots[after] <= si:
            after += 1
        k = min(max(after - 1, 0), count - 2)
        row[_SEGMENT] = k
        u = si - knots[k]
        m0 = (knot_pixels[k, 0] + u * knot_tangents[k, 0]) * ray0 + ray_shift0
        m1 = (knot_pixels[k, 1] + u * knot_tangents[k, 1]) * ray1 + ray_shift1
        norm = np.sqrt(m0 * m0 + m1 * m1 + 1.0)
        unit0, unit1, unit2 = m0 / norm, m1 / norm, -1.0 / norm
        row[_RAY_NORM], row[_UNIT], row[_UNIT + 1], row[_UNIT + 2] = norm, unit0, unit1, unit2
        direction0 = r00 * unit0 + r01 * unit1 + r02 * unit2
        direction1 = r10 * unit0 + r11 * unit1 + r12 * unit2
        direction2 = r20 * unit0 + r21 * unit1 + r22 * unit2
        row[_DIRECTION], row[_DIRECTION + 1], row[_DIRECTION + 2] = direction0, direction1, direction2
        p0, p1, p2 = points[i, 0], points[i, 1], points[i, 2]
        offset2 = 0.0
        offset2 += (p0 - e0) ** 2
        offset2 += (p1 - e1) ** 2
        offset2 += (p2 - e2) ** 2
        distance = np.sqrt(offset2)
        row[_DISTANCE] = distance
        residual[i, 0] = p0 - e0 - direction0 * distance
        residual[i, 1] = p1 - e1 - direction1 * distance
        residual[i, 2] = p2 - e2 - direction2 * distance


# No fastmath here: IRLS takes a column that is exactly minus another's as that one's result negated
# (.irls._columns), which holds because every operation below negates exactly in IEEE arithmetic.
@_jit
def _pairing_jacobian(points, jacobian, camera, knot_tangents, total, spaces):
    """df/dx (n, 3, d) of :func:`pairing` into ``spaces[1]``, from the quantities it left in ``spaces[0]`` (work).

    Loops over the d columns read what does not depend on the column from
    locals and touch few arrays each: the compiler cannot tell that the
    arrays written do not overlap those read, and left a loop over many of
    them scalar. Each value is computed by the same operations in the same
    order as before, so every bit of the result is unchanged (checked on
    the 11 GRID clips' animations, lips and face).
    """
    eye, rotation, pixel_scale, _, ray_scale, _ = camera
    work, d_residual = spaces
    n, d = points.shape[0], jacobian.shape[2]
    r00, r01, r02 = rotation[0, 0], rotation[0, 1], rotation[0, 2]
    r10, r11, r12 = rotation[1, 0], rotation[1, 1], rotation[1, 2]
    r20, r21, r22 = rotation[2, 0], rotation[2, 1], rotation[2, 2]
    scale0, scale1 = pixel_scale[0], pixel_scale[1]
    # d(pixels)/dx through the perspective divide: (n, 2, d)
    d_pixels = np.empty((n, 2, d))
    for i in range(n):
        inv = 1.0 / work[i, _DEPTH]
        t0, t1 = work[i, _LOCAL] * inv, work[i, _LOCAL + 1] * inv
        jac, out = jacobian[i], d_pixels[i]
        for c in range(d):
            j0, j1, j2 = jac[0, c], jac[1, c], jac[2, c]
            dl0 = r00 * j0 + r10 * j1 + r20 * j2
            dl1 = r01 * j0 + r11 * j1 + r21 * j2
            dl2 = r02 * j0 + r12 * j1 + r22 * j2
            out[0, c] = (dl0 + t0 * dl2) * inv * scale0
            out[1, c] = (dl1 + t1 * dl2) * inv * scale1
    # d(cumulative arc length)/dx, then d s_i = (d cum_i - s_i d cum_last) / total
    d_cumulative = np.zeros((n, d))
    for e in range(n - 1):
        dx, dy = work[e + 1, _PIXEL] - work[e, _PIXEL], work[e + 1, _PIXEL + 1] - work[e, _PIXEL + 1]
        length = max(np.sqrt(dx * dx + dy * dy), 1e-300)
        ux, uy = dx / length, dy / length
        before, after, here, there = d_cumulative[e], d_cumulative[e + 1], d_pixels[e], d_pixels[e + 1]
        for c in range(d):
            after[c] = before[c] + ux * (there[0, c] - here[0, c]) + uy * (there[1, c] - here[1, c])
    last = d_cumulative[n - 1]
    # Per point, the column loop is split in three, each touching few arrays: one loop over all of
    # them was not vectorised (much slower on a face's curves).
    scratch = np.empty((4, d))
    du0s, du1s, du2s, d_distances = scratch[0], scratch[1], scratch[2], scratch[3]
    ray0, ray1 = ray_scale[0], ray_scale[1]
    for i in range(n):
        k = int(work[i, _SEGMENT])
        inv_norm = 1.0 / work[i, _RAY_NORM]
        inv_distance = 1.0 / max(work[i, _DISTANCE], 1e-300)
        u0, u1, minus_u2 = work[i, _UNIT], work[i, _UNIT + 1], -work[i, _UNIT + 2]
        s_i, distance = work[i, _S], work[i, _DISTANCE]
        tangent0, tangent1 = knot_tangents[k, 0], knot_tangents[k, 1]
        cumulative = d_cumulative[i]
        for c in range(d):
            d_s = (cumulative[c] - s_i * last[c]) / total
            # d(unit ray) from dm = (dT/ds * ds) * ray_scale, dm_z = 0
            dm0 = tangent0 * d_s * ray0
            dm1 = tangent1 * d_s * ray1
            along = u0 * dm0 + u1 * dm1
            du0s[c] = (dm0 - u0 * along) * inv_norm
            du1s[c] = (dm1 - u1 * along) * inv_norm
            du2s[c] = minus_u2 * along * inv_norm
        o0, o1, o2 = points[i, 0] - eye[0], points[i, 1] - eye[1], points[i, 2] - eye[2]
        j0, j1, j2 = jacobian[i, 0], jacobian[i, 1], jacobian[i, 2]
        for c in range(d):
            d_distances[c] = (o0 * j0[c] + o1 * j1[c] + o2 * j2[c]) * inv_distance
        for r in range(3):
            # df = dp - direction * d(distance) - distance * d(direction), d(direction) = R d(unit ray)
            direction, rot0, rot1, rot2 = work[i, _DIRECTION + r], rotation[r, 0], rotation[r, 1], rotation[r, 2]
            moved, out = jacobian[i, r], d_residual[i, r]
            for c in range(d):
                out[c] = (moved[c] - direction * d_distances[c]
                          - distance * (rot0 * du0s[c] + rot1 * du1s[c] + rot2 * du2s[c]))


@_jit
def _curve_residuals(points, jacobian, camera, targets, constraint_targets, out):
    """Eq. 2 + eq. 3 residuals of a whole posing problem, and their Jacobian.

    ``targets`` is (curve_bounds, knot_bounds, knots, knot_pixels,
    knot_tangents): points are the K reference curves, one after another
    (curve k is rows ``curve_bounds[k]:curve_bounds[k+1]``, its target's
    knots rows ``knot_bounds[k]:knot_bounds[k+1]``), then the constraint
    points, whose residual is their offset from ``constraint_targets``
    (eq. 3). ``out`` is (residual (N, 3), d_residual (N, 3, d), work (N,
    WORK_COLUMNS)): the residual is written, and the Jacobian when
    d_residual has d > 0 columns; ``jacobian`` (N, 3, d) is dp/dx.
    """
    curve_bounds, knot_bounds, knots, knot_pixels, knot_tangents = targets
    residual, d_residual, work = out
    for k in range(len(curve_bounds) - 1):
        a, b = curve_bounds[k], curve_bounds[k + 1]
        ka, kb = knot_bounds[k], knot_bounds[k + 1]
        _pairing(points[a:b], jacobian[a:b], camera, (knots[ka:kb], knot_pixels[ka:kb], knot_tangents[ka:kb - 1]),
                 (residual[a:b], d_residual[a:b], work[a:b]))
    start = curve_bounds[len(curve_bounds) - 1]
    d = d_residual.shape[2]
    for i in range(start, points.shape[0]):
        for c in range(3):
            residual[i, c] = points[i, c] - constraint_targets[i - start, c]
            for p in range(d):
                d_residual[i, c, p] = jacobian[i, c, p]


@_jit
def _curve_jacobian(points, jacobian, camera, targets, constraint_targets, spaces):
    """The Jacobian (N, 3, d) :func:`curve_residuals` would have given at ``points``, from the ``work`` it left.

    ``work`` is what a call of :func:`curve_residuals` without a Jacobian
    (d = 0) wrote at these points; the arithmetic is that call's with a
    Jacobian, so the result is the same to the last bit. IRLS evaluates a
    candidate step without its Jacobian and differentiates only a step it
    takes and goes on from: the last step of a solve is never differentiated.
    Same arguments as :func:`curve_residuals`; ``spaces`` is (work, d_residual).
    """
    curve_bounds, knot_bounds, _, _, knot_tangents = targets
    work, d_residual = spaces
    for k in range(len(curve_bounds) - 1):
        a, b = curve_bounds[k], curve_bounds[k + 1]
        ka, kb = knot_bounds[k], knot_bounds[k + 1]
        _pairing_jacobian(points[a:b], jacobian[a:b], camera, knot_tangents[ka:kb - 1], work[a, _TOTAL],
                          (work[a:b], d_residual[a:b]))
    start = curve_bounds[len(curve_bounds) - 1]
    d = d_residual.shape[2]
    for i in range(start, points.shape[0]):
        for c in range(3):
            for p in range(d):
                d_residual[i, c, p] = jacobian[i, c, p]


@_jit
def _curve_distances(points, camera, targets, constraint_targets):
    """Per-point distances ||f_i|| (m, N) of :func:`curve_residuals` for m poses' points (m, N, 3)."""
    m, count = points.shape[0], points.shape[1]
    out = np.empty((m, count))
    residual = np.empty((count, 3))
    no_jacobian = np.empty((count, 3, 0))
    work = np.empty((count, WORK_COLUMNS))
    for j in range(m):
        _curve_residuals(points[j], no_jacobian, camera, targets, constraint_targets, (residual, no_jacobian, work))
        for i in range(count):
            out[j, i] = np.sqrt(residual[i, 0] ** 2 + residual[i, 1] ** 2 + residual[i, 2] ** 2)
    return out


@numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def _dot(a, b):
    """sum_r a_r b_r, reassociated so that it vectorises (the order of a sum of 3N terms is immaterial)."""
    total = 0.0
    for r in range(len(a)):
        total += a[r] * b[r]
    return total


@numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def _dot4(a, b0, b1, b2, b3):
    """(a.b0, a.b1, a.b2, a.b3): four :func:`_dot` products in one pass over ``a``.

    Each sum is the one :func:`_dot` would form (one reduction per
    accumulator, vectorised alike), so the values are :func:`_dot`'s to the
    last bit (checked on the 11 GRID clips' animations, lips and face).
    """
    s0 = s1 = s2 = s3 = 0.0
    for r in range(len(a)):
        s0 += a[r] * b0[r]
        s1 += a[r] * b1[r]
        s2 += a[r] * b2[r]
        s3 += a[r] * b3[r]
    return s0, s1, s2, s3


@numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
def _dot2x4(a0, a1, b0, b1, b2, b3):
    """The eight products of ``a0`` and ``a1`` with ``b0`` to ``b3``, (a0.b0, ..., a0.b3, a1.b0, ..., a1.b3).

    One pass over six rows for eight sums: :func:`_dot4` reads five rows for
    four, and the normal equations' rows (3N of a face's 209 points, 627
    doubles) come from the second-level cache, whose bandwidth, not the
    multiplications, bounds the products. Each sum is reassociated by the
    CPU's vector width, as :func:`_dot`'s, though its partial sums may be
    grouped otherwise (a few ulps of the terms' magnitudes apart).
    """
    s00 = s01 = s02 = s03 = s10 = s11 = s12 = s13 = 0.0
    for r in range(len(a0)):
        x, y = a0[r], a1[r]
        s00 += x * b0[r]
        s01 += x * b1[r]
        s02 += x * b2[r]
        s03 += x * b3[r]
        s10 += y * b0[r]
        s11 += y * b1[r]
        s12 += y * b2[r]
        s13 += y * b3[r]
    return s00, s01, s02, s03, s10, s11, s12, s13


@_jit
def _normal_equations(residual, jacobian, weights, ridge, source, sign):
    """IRLS normal equations H = sum_i w_i J_i^T J_i + ridge (d, d) and g = sum_i w_i J_i^T f_i (d,).

    ``residual`` (N, 3), ``jacobian`` (N, 3, u), ``weights`` (N,): the
    majoriser weights w_i / ||f_i|| of the current step; ``source`` (d,)
    int64 and ``sign`` (d,) of +-1: parameter p's column of J is
    ``sign[p]`` x column ``source[p]`` of ``jacobian`` (the identity and
    ones when u = d). ``ridge`` times the mean of H's diagonal is added to
    the diagonal.

    Written as u (u + 1) / 2 contiguous dot products over the 3N rows
    rather than a BLAS product, whose threads cost more than the product on
    a loaded machine; it never starts a thread. The rows of (sqrt(w) J)^T
    are written one Jacobian row at a time (contiguous reads: the
    transpose's cost is in its reads), and the upper triangle of H is
    formed two rows by four columns a pass (:func:`_dot2x4`), then
    mirrored, so H is symmetric to the bit.

    The parameters given by another's column (the one-sided feature
    offsets of :func:`sketchrig_nb.video.offsets.with_offsets` come in
    +x/-x, +y/-y pairs, :func:`.irls._columns`) are not multiplied out:
    their products are the other's with the sign flipped, which is what
    multiplying them out gives, value for value (every product and partial
    sum changes sign exactly; only an exact zero may come out -0.0 where
    multiplying out gives +0.0, which no comparison or sum downstream tells
    apart). The face's 31 parameters have 23 columns: 496 products become 276.
    """
    count, d, computed = residual.shape[0], source.shape[0], jacobian.shape[2]
    rows = 3 * count
    columns = np.empty((computed, rows))             # (sqrt(w) J)^T, one contiguous row per parameter
    scaled_residual = np.empty(rows)
    for i in range(count):
        root = np.sqrt(weights[i])
        for c in range(3):
            r = 3 * i + c
            scaled_residual[r] = root * residual[i, c]
            moved = jacobian[i, c]
            for a in range(computed):
                columns[a, r] = root * moved[a]
    # Every parameter its own column (no pairs, the usual case): the products are H and g themselves.
    own = computed == d
    for p in range(d):
        own = own and source[p] == p and sign[p] == 1.0
    products = np.empty((computed, computed))
    dots = np.empty(computed)
    for a in range(computed):
        dots[a] = _dot(columns[a], scaled_residual)
    paired = computed - computed % 2                 # rows a, a + 1 together; an odd last row alone
    for a in range(0, paired, 2):
        tail = a + (computed - a) // 4 * 4           # columns a..tail-1 in fours, the rest one by one
        for b in range(a, tail, 4):
            values = _dot2x4(columns[a], columns[a + 1], columns[b], columns[b + 1], columns[b + 2], columns[b + 3])
            for j in range(4):
                products[a, b + j] = values[j]
                products[a + 1, b + j] = values[4 + j]     # (a + 1, a) is below the diagonal: mirrored below
        for b in range(tail, computed):
            products[a, b] = _dot(columns[a], columns[b])
            products[a + 1, b] = _dot(columns[a + 1], columns[b])
    for a in range(paired, computed):
        tail = a + (computed - a) // 4 * 4
        for b in range(a, tail, 4):
            values = _dot4(columns[a], columns[b], columns[b + 1], columns[b + 2], columns[b + 3])
            for j in range(4):
                products[a, b + j] = values[j]
        for b in range(tail, computed):
            products[a, b] = _dot(columns[a], columns[b])
    for a in range(computed):
        for b in range(a + 1, computed):
            products[b, a] = products[a, b]
    if own:
        hessian, gradient = products, dots
    else:
        hessian = np.empty((d, d))
        gradient = np.empty(d)
        for p in range(d):
            a = source[p]
            gradient[p] = sign[p] * dots[a]
            for q in range(d):
                hessian[p, q] = sign[p] * sign[q] * products[a, source[q]]
    mean = 0.0
    for p in range(d):
        mean += hessian[p, p] / d
    for p in range(d):
        hessian[p, p] += ridge * mean + 1e-300
    return hessian, gradient


# ------------------------------------------------------------------ box QP
# Written with scalar loops only (no numpy.linalg, no boolean-array algebra):
# that keeps the compile on first use to about a second.
