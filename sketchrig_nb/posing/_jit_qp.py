"""Compiled (numba) box-constrained QP of every IRLS step; see :mod:`._kernels` and :func:`.qp.solve_box_qp`.

Block principal pivoting, a growing free set for large rigs, and a primal
active-set finish, in scalar loops with a semidefinite Cholesky (no
``numpy.linalg``, which compiles slowly and has per-call overhead).
"""
from __future__ import annotations

import numba
import numpy as np

from ._jit_pairing import _dot

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _solve_block(hessian, gradient, x, free, factor):
    """Solve H_ff x_f = -(g_f + H_fb x_b) for the free variables, in place in x.

    ``factor`` is (columns, diagonal, full_dual). With a factor (``columns``
    (d, m), m > 0: H = columns columns^T + diag(``diagonal``)) and a free
    block much larger than m, the block is solved through its m x m dual
    (:func:`_factored_solve`; ``full_dual`` is every row's, or (0, 0)) in
    O(m^2 k) rather than by a k x k Cholesky in O(k^3).
    """
    columns, diagonal, _ = factor
    d = len(gradient)
    ids = np.empty(d, dtype=np.int64)
    k = 0
    for i in range(d):
        if free[i]:
            ids[k] = i
            k += 1
    rhs = np.empty(k)
    for a in range(k):
        row = ids[a]
        total = gradient[row]
        for b in range(d):
            if not free[b]:
                total += hessian[row, b] * x[b]
        rhs[a] = -total
    if _use_factor(hessian, columns, diagonal, ids, k):
        solution = _factored_solve(hessian, factor, free, ids, k, rhs)
    else:
        block = np.empty((k, k))
        for a in range(k):
            for b in range(k):
                block[a, b] = hessian[ids[a], ids[b]]
        solution = _semidefinite_solve(block, rhs)
    for a in range(k):
        x[ids[a]] = solution[a]


#: The dual solve is used from free blocks of this many times the factor's rows (plus 16)
#: on: its O(m^2 k) against the block Cholesky's O(k^3 / 6) pays from about k = 2.4 m on.
#: Chosen from that count, not tuned by measurement.
FACTOR_MIN_RATIO = 2


@_jit
def _use_factor(hessian, columns, diagonal, ids, k):
    """Whether the free block ids[:k] is solved through the factor: it is large, and its diagonal part is not so
    small against H's diagonal that its inverse would lose the block's scale (then the Cholesky, which drops null
    directions, is the safer one)."""
    m = columns.shape[1]
    if m == 0 or k <= FACTOR_MIN_RATIO * m + 16:
        return False
    for a in range(k):
        i = ids[a]
        if not diagonal[i] > 1e-14 * hessian[i, i]:
            return False
    return True


@_jit
def _factored_solve(hessian, factor, free, ids, k, rhs):
    """z with H_ff z = rhs for H = C C^T + diag(D), through the m x m dual (Woodbury).

    With C_f the free rows of ``columns`` (k, m) and D_f their diagonal,
    z = D_f^-1 (rhs - C_f y) where (I + C_f^T D_f^-1 C_f) y = C_f^T D_f^-1 rhs.
    The dual is built from the free rows, or, when most variables are free,
    as ``full_dual`` (every row's) less the bound rows' terms: late posing
    steps free 400 of 480 variables, and every pivoting round then costs
    O(m^2) per bound variable rather than per free one.
    When D is a tiny ridge the dual is badly conditioned and z loses about
    1e-6 of its size, so iterative refinement against the explicit H
    (O(k^2) a step; every other part of the QP reads that H) follows until
    the residual is at round-off.
    """
    columns, diagonal, full_dual = factor
    d = len(diagonal)
    if 2 * k > d:
        dual = full_dual.copy()
        for i in range(d):
            if not free[i]:
                _add_outer(dual, columns[i], -1.0 / diagonal[i])
    else:
        dual = _dual(columns, diagonal, ids, k)
    lower = _cholesky_dense(dual)
    z = _dual_apply(columns, diagonal, ids, k, lower, rhs)
    residual = np.empty(k)
    size = np.sqrt(_dot(rhs, rhs))
    last = np.inf
    for _ in range(MAX_REFINEMENTS):
        for a in range(k):
            total = rhs[a]
            for b in range(k):
                total -= hessian[ids[a], ids[b]] * z[b]
            residual[a] = total
        error = np.sqrt(_dot(residual, residual))
        # Done at round-off, or when refinement has stopped paying (rhs outside C's range:
        # the ridge alone sees it, and z is as exact as the explicit Cholesky's would be).
        if error <= 1e-14 * size or error > 0.5 * last:
            break
        last = error
        correction = _dual_apply(columns, diagonal, ids, k, lower, residual)
        for a in range(k):
            z[a] += correction[a]
    return z


#: Refinement steps at most; each gains 3 to 5 digits on the posing steps' blocks, and block
#: pivoting needs the block's solution to round-off (at 1e-12 a variable at its bound flipped
#: back and forth between rounds and the QP fell through to the active-set method).
MAX_REFINEMENTS = 8


@_jit
def _add_outer(dual, column, weight):
    """dual += weight * column column^T, on the lower triangle."""
    for r in range(len(column)):
        scaled = weight * column[r]
        for c in range(r + 1):
            dual[r, c] += scaled * column[c]


@_jit
def _dual(columns, diagonal, ids, k):
    """I + C_f^T D_f^-1 C_f (m, m), lower triangle, over the rows ids[:k]."""
    m = columns.shape[1]
    dual = np.zeros((m, m))
    for i in range(m):
        dual[i, i] = 1.0
    for a in range(k):
        _add_outer(dual, columns[ids[a]], 1.0 / diagonal[ids[a]])
    return dual


@_jit
def _cholesky_dense(matrix):
    """Lower Cholesky factor of a symmetric positive definite matrix given by its lower triangle."""
    m = len(matrix)
    lower = np.zeros((m, m))
    for j in range(m):
        lower[j, j] = np.sqrt(max(matrix[j, j] - _dot(lower[j, :j], lower[j, :j]), 1e-300))
        for i in range(j + 1, m):
            lower[i, j] = (matrix[i, j] - _dot(lower[i, :j], lower[j, :j])) / lower[j, j]
    return lower


@_jit
def _dual_apply(columns, diagonal, ids, k, lower, rhs):
    """D_f^-1 (rhs - C_f y), (L L^T) y = C_f^T D_f^-1 rhs: one Woodbury solve with the dual's factor L."""
    m = columns.shape[1]
    t = np.zeros(m)
    for a in range(k):
        i = ids[a]
        scaled = rhs[a] / diagonal[i]
        for r in range(m):
            t[r] += columns[i, r] * scaled
    y = np.empty(m)
    for r in range(m):
        y[r] = (t[r] - _dot(lower[r, :r], y[:r])) / lower[r, r]
    for r in range(m - 1, -1, -1):
        value = y[r]
        for c in range(r + 1, m):
            value -= lower[c, r] * y[c]
        y[r] = value / lower[r, r]
    z = np.empty(k)
    for a in range(k):
        i = ids[a]
        z[a] = (rhs[a] - _dot(columns[i], y)) / diagonal[i]
    return z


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
        total = matrix[j, j] - _dot(lower[j, :j], lower[j, :j])
        if not total > floor:
            continue                      # a null direction: column j stays zero
        lower[j, j] = np.sqrt(total)
        for i in range(j + 1, k):
            lower[i, j] = (matrix[i, j] - _dot(lower[i, :j], lower[j, :j])) / lower[j, j]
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
#: the active-set method then needs tens of solves anyway (ICT-FaceKit).
PIVOTING_ROUNDS = 12


@_jit
def _block_pivoting(qp, box, sides, x, rounds, factor):
    """Block principal pivoting with Murty's single-pivot safeguard; writes x, False if it stalls.

    See :func:`sketchrig_nb.posing.qp.solve_box_qp`. ``qp`` is (hessian,
    gradient), ``box`` (lo, hi); ``sides`` (at_lo, at_hi), (d,) bool, are
    the starting guess of which variables sit at which bound, updated in
    place; ``rounds`` is (backups, max_rounds), Murty's spare rounds and
    the most rounds; ``factor`` as for :func:`_solve_block`.
    """
    hessian, gradient = qp
    lo, hi = box
    at_lo, at_hi = sides
    backups, max_rounds = rounds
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
        _solve_block(hessian, gradient, x, free, factor)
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
def _active_set(hessian, gradient, box, x, max_iterations, factor):
    """Primal active-set method for the box QP from a feasible x (the stall fallback).

    Newton steps on the free variables, a ratio test that fixes the first
    variable to reach a bound, and release of the fixed variable whose
    multiplier has the wrong sign the most. ``box`` is (lo, hi).
    """
    lo, hi = box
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
            _solve_block(hessian, gradient, target, free, factor)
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


#: From this many variables on, the box QP first grows the free set from the start (see :func:`_growing`).
GROWING_MIN = 48


@_jit
def _cholesky(hessian, ids, k, lower):
    """Cholesky factor of H[ids[:k], ids[:k]] into lower[:k, :k]; False if a pivot is not positive enough."""
    scale = 0.0
    for a in range(k):
        scale = max(scale, abs(hessian[ids[a], ids[a]]))
    for j in range(k):
        if not _append(hessian, ids, j, lower, 1e-13 * scale):
            return False
    return True


@_jit
def _append(hessian, ids, k, lower, floor):
    """Extend the factor of H over ids[:k] by the variable ids[k] (O(k^2)); False if it is dependent."""
    row = ids[k]
    for a in range(k):
        value = hessian[ids[a], row] - _dot(lower[a, :a], lower[k, :a])
        lower[k, a] = value / lower[a, a]
    pivot = hessian[row, row] - _dot(lower[k, :k], lower[k, :k])
    if not pivot > floor:
        return False
    lower[k, k] = np.sqrt(pivot)
    return True


#: The growing method gives up past this many free variables, and block pivoting
#: continues from its bounds. Early IRLS steps of large rigs end with 15 to 35
#: free; late ones, where every parameter makes a tiny move, with 100 to 400,
#: which pivoting reaches in a few d x d solves (32 was the fastest of 32, 48
#: and 96 over the steps of the 200- and 500-parameter benchmark rigs).
GROWING_MAX_FREE = 32


@_jit
def _move(hessian, grad, x, i, value):
    """Set x_i = value and update grad = H x + g for it (O(d))."""
    change = value - x[i]
    x[i] = value
    if change != 0:
        for r in range(len(x)):
            grad[r] += hessian[i, r] * change     # H is symmetric: its row i, read contiguously


@_jit
def _growing(hessian, gradient, lo, hi, max_iterations, max_free):
    """Box QP by a primal active-set method that grows the free set from none; (x, True) if it finished.

    Starts at x = clip(0) with every variable fixed and frees, one at a
    time, the one whose gradient most wants to move it (Lawson and Hanson's
    NNLS, with bounds on both sides, Stark and Parker's BVLS). Each step is
    a Newton step on the free variables with a ratio test; a variable that
    reaches a bound is fixed again. The free set stays about as large as
    the solution's, so on the rank-deficient Hessians of large rigs (d
    parameters seen through 3N < d residual rows) every solve is a small
    one, and the factor of the free block is extended in O(k^2) rather than
    refactored. False when a freed variable is linearly dependent on the
    free ones, when more than ``max_free`` would be free, or after
    ``max_iterations``.
    """
    d = len(gradient)
    x = np.empty(d)
    for i in range(d):
        x[i] = min(max(0.0, lo[i]), hi[i])
    grad = np.empty(d)
    _qp_gradient(hessian, gradient, x, grad)
    scale, diagonal = 0.0, 0.0
    for i in range(d):
        scale = max(scale, abs(grad[i]))
        diagonal = max(diagonal, abs(hessian[i, i]))
    tol, floor = 1e-11 * scale, 1e-13 * diagonal
    free = np.zeros(d, dtype=np.bool_)
    ids = np.empty(d, dtype=np.int64)
    lower = np.empty((d, d))
    k = 0
    y = np.empty(d)
    step = np.empty(d)
    box = (lo, hi)
    for _ in range(max_iterations):
        worst = _most_wanted(grad, x, box, free, tol)
        if worst < 0:
            # The gradient was updated step by step: check with a fresh one before stopping.
            _qp_gradient(hessian, gradient, x, grad)
            if _is_optimal(hessian, gradient, lo, hi, x, grad):
                return x, True
            continue
        if k >= max_free:
            return x, False
        ids[k] = worst
        if not _append(hessian, ids, k, lower, floor):
            return x, False
        free[worst] = True
        k += 1
        while k > 0:
            _newton(grad, (ids, k), lower, y, step)
            t = _step_length(x, box, (ids, k), step)
            _take(hessian, grad, x, (ids, k), step, t)
            if t >= 1.0:
                break
            k = _fix_reached(hessian, (x, grad, free), box, (ids, k), step)
            if not _cholesky(hessian, ids, k, lower):
                return x, False
    return x, False


@_jit
def _most_wanted(grad, x, box, free, tol):
    """The fixed variable whose gradient points into the box the most (by more than ``tol``), or -1."""
    lo, hi = box
    worst, worst_size = -1, tol
    for i in range(len(x)):
        if free[i]:
            continue
        g = grad[i]
        size = -g if x[i] <= lo[i] else (g if x[i] >= hi[i] else abs(g))
        if size > worst_size:
            worst, worst_size = i, size
    return worst


@_jit
def _newton(grad, chosen, lower, y, step):
    """The Newton step on the free variables ``chosen`` = (ids, k), into ``step``: L L^T step = -grad_f."""
    ids, k = chosen
    for a in range(k):
        y[a] = (-grad[ids[a]] - _dot(lower[a, :a], y[:a])) / lower[a, a]
    for a in range(k - 1, -1, -1):
        value = y[a]
        for b in range(a + 1, k):
            value -= lower[b, a] * step[b]
        step[a] = value / lower[a, a]


@_jit
def _step_length(x, box, chosen, step):
    """The ratio test: the largest t in [0, 1] that keeps x + t step within ``box`` on the ``chosen`` variables."""
    lo, hi = box
    ids, k = chosen
    t = 1.0
    for a in range(k):
        i = ids[a]
        if step[a] < 0:
            t = min(t, (lo[i] - x[i]) / step[a])
        elif step[a] > 0:
            t = min(t, (hi[i] - x[i]) / step[a])
    return max(t, 0.0)


@_jit
def _take(hessian, grad, x, chosen, step, t):
    """x += t step on the ``chosen`` variables, and the gradient with it."""
    ids, k = chosen
    d = len(x)
    for a in range(k):
        i = ids[a]
        x[i] += t * step[a]
        moved = t * step[a]
        for r in range(d):
            grad[r] += hessian[i, r] * moved  # row i of the symmetric H: contiguous, unlike its column


@_jit
def _fix_reached(hessian, state, box, chosen, step):
    """Fix the ``chosen`` variables that reached a bound (at least the limiting one); returns how many stay free.

    ``state`` is (x, grad, free), updated in place; the free ids are compacted to the front of ``chosen``'s ids.
    """
    x, grad, free = state
    lo, hi = box
    ids, k = chosen
    kept = 0
    for a in range(k):
        i = ids[a]
        if step[a] != 0 and (x[i] - lo[i] <= 1e-12 * (hi[i] - lo[i] + 1) if step[a] < 0
                             else hi[i] - x[i] <= 1e-12 * (hi[i] - lo[i] + 1)):
            _move(hessian, grad, x, i, lo[i] if step[a] < 0 else hi[i])
            free[i] = False
        else:
            ids[kept] = i
            kept += 1
    if kept < k:
        return kept
    # Round-off: the limiting variable did not land. Fix the one with the least room.
    a = 0
    best = np.inf
    for b in range(k):
        i = ids[b]
        room = (x[i] - lo[i]) if step[b] < 0 else ((hi[i] - x[i]) if step[b] > 0 else np.inf)
        if room < best:
            best, a = room, b
    i = ids[a]
    _move(hessian, grad, x, i, lo[i] if step[a] < 0 else hi[i])
    free[i] = False
    for b in range(a, k - 1):
        ids[b] = ids[b + 1]
    return k - 1


@_jit
def _box_qp(hessian, gradient, box, x0, max_iterations):
    """Minimise 0.5 x^T H x + g^T x on lo <= x <= hi, ``box`` = (lo, hi): see :func:`.qp.solve_box_qp`.

    ``x0`` (d,) starts the active-set fallback; an empty array means "from
    the clipped unconstrained minimiser".
    """
    return _box_qp_factored(hessian, gradient, box, x0, max_iterations, (np.empty((len(gradient), 0)), np.empty(0)))


@_jit
def _box_qp_factored(hessian, gradient, box, x0, max_iterations, low_rank):
    """:func:`_box_qp` given also H's factor ``low_rank`` = (columns (d, m), diagonal (d,)), H = C C^T + diag(D).

    The factor only changes how large free blocks are solved (:func:`_solve_block`).
    """
    lo, hi = box
    columns, diagonal = low_rank
    d = len(gradient)
    x = np.empty(d)
    at_lo = np.empty(d, dtype=np.bool_)
    at_hi = np.empty(d, dtype=np.bool_)
    if d >= GROWING_MIN:
        grown, done = _growing(hessian, gradient, lo, hi, max_iterations, GROWING_MAX_FREE)
        if done:
            return grown
    # Every row's dual, for the large free blocks of what follows (not built when growing finished).
    m = columns.shape[1]
    full_dual = _dual(columns, diagonal, np.arange(d), d) if m > 0 and d > FACTOR_MIN_RATIO * m + 16 \
        else np.empty((0, 0))
    factor = (columns, diagonal, full_dual)
    if d >= GROWING_MIN:
        # It stopped with a large free set: its bounds so far are the pivoting's first guess.
        for i in range(d):
            at_lo[i] = grown[i] <= lo[i] and lo[i] < hi[i]
            at_hi[i] = grown[i] >= hi[i] and lo[i] < hi[i]
        if _block_pivoting((hessian, gradient), box, (at_lo, at_hi), x, (3, PIVOTING_ROUNDS), factor):
            return x
    unconstrained = np.zeros(d)
    everything = np.ones(d, dtype=np.bool_)
    _solve_block(hessian, gradient, unconstrained, everything, factor)
    inside = True
    for i in range(d):
        inside = inside and lo[i] <= unconstrained[i] <= hi[i]
    if inside:
        return unconstrained
    # Warm start: variables at a bound (a step bound of 0) that the gradient pushes
    # against, and those the unconstrained minimiser puts beyond any other bound.
    for i in range(d):
        at_lo[i] = (lo[i] == 0 and gradient[i] > 0) or (lo[i] != 0 and unconstrained[i] < lo[i])
        at_hi[i] = (hi[i] == 0 and gradient[i] < 0) or (hi[i] != 0 and unconstrained[i] > hi[i])
    if _block_pivoting((hessian, gradient), box, (at_lo, at_hi), x, (3, PIVOTING_ROUNDS), factor):
        return x
    start = unconstrained.copy() if len(x0) == 0 else x0.copy()
    for i in range(d):
        start[i] = min(max(start[i], lo[i]), hi[i])
    return _active_set(hessian, gradient, box, start, max_iterations, factor)


@_jit
def _is_optimal(hessian, gradient, lo, hi, x, grad):
    """KKT at x to 1e-9 of max |g|: ``grad`` (H x + g) is 0 on free variables and points outward at bounds."""
    d = len(gradient)
    scale = 0.0
    for i in range(d):
        scale = max(scale, abs(gradient[i]))
    tol = 1e-9 * scale
    for i in range(d):
        g = grad[i]
        if (x[i] <= lo[i] and g < -tol) or (x[i] >= hi[i] and g > tol) or (lo[i] < x[i] < hi[i] and abs(g) > tol):
            return False
    return True


# ----------------------------------------------------------------- warm-up
