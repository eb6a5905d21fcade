"""The artist prior's terms and stages around the solve (:mod:`.prior` says why; :func:`.solve.pose` runs them).

:func:`apply_prior` adds the prior's terms to eq. 2 + eq. 3 (price, ridge,
far-field hold). The continuous search (``search="continuous"``, the
default) adds, after its one IRLS solve, eq. 2 + eq. 3 alone
(:func:`plain_solve`), one re-priced solve if opposing shapes moved
together (:func:`charge_opposing`), the prior's weight from what it costs
in fit (:func:`prior_weight`, :func:`weigh_prior`), and cleanup. The staged
search (``search="staged"``), kept for comparison: after the first solve,
opposing shapes are separated, cleanup (§3.1) returns what barely matters,
the amplitudes are re-fitted without the price on the shapes kept (the
support), and the price is lowered step by step only while the fit misses
what was drawn (a discrepancy principle).
"""
from __future__ import annotations

import contextlib
import functools

import numpy as np
import scipy.linalg

from .cleanup import cleanup as _cleanup
from .irls import run_irls
from .prior import curve_motion, opposing_pairs
from .regularisation import Regularisation

__all__ = ["apply_prior", "discrepancy", "cleanup_and_resolve", "separate_opposing",
           "without_prior", "fit_on_support"]


def apply_prior(problem, regularisation, prior, hold, factors, anchor):
    """Weight the far-field hold's eq. 3 rows and price each parameter's curve motion (:mod:`.prior`).

    Everything is centred at the anchor, never at where the search starts:
    the price is zero and the hold holds at ``anchor``, so a warm start (a
    live drag's last preview, the previous video frame) changes where the
    search begins, not the problem it solves.
    """
    n = problem.n_reference
    pixel = world_per_pixel(problem)
    if hold is not None:
        # The hold's constraint targets are the layout's: the curves at the anchor.
        problem.weights[-len(hold):] = prior.hold * n * factors / factors.sum()
        # Huber below a pixel: at rest the hold's residuals are 0, and a plain norm's IRLS
        # weight 1/||r|| would freeze everything it touches (see irls).
        problem.floors = np.zeros(len(problem.weights))
        problem.floors[-len(hold):] = prior.hold_pixels * pixel
    motion = curve_motion(problem.curve_jacobian(anchor), n)
    regularisation.centre = np.asarray(anchor, dtype=np.float64).copy()
    if prior.price > 0:
        # A floor of price_pixels (px a unit): a shape that barely moves the curves is not cheap to set.
        floor = prior.price_pixels * pixel
        regularisation.price = prior.price * n * np.maximum(motion, floor)
    if prior.search == "continuous" and prior.ridge > 0:
        regularisation.ridge = ridge_weights(problem, prior, motion, pixel)
    if prior.search == "continuous" and prior.damping > 0:
        regularisation.ridge_matrix = damping_ridge(problem, prior, anchor, pixel)


def ridge_weights(problem, prior, motion, pixel):
    """(d,) the continuous prior's ridge towards the start: parameter k pays ``ridge_k * (x_k - start_k)^2``.

    In eq. 2's units (world distance summed over the n reference points),
    ``ridge_k = ridge * n * w * M_k^2 / 2``, where M_k is the mean distance
    (px) one unit of parameter k moves the reference points and w the world
    size of a pixel: ``ridge`` x the curvature eq. 2 has at 1 px of
    residual. It makes the problem strongly convex (one minimiser) without
    shrinking what was drawn; eq. 2's gradient is bounded (a sum of norms),
    so a stronger ridge pulls far strokes back (measured on the demo face:
    a ridge of 0.05 and more cost pixels of fit).
    """
    pixels = motion / max(pixel, 1e-300)
    return 0.5 * prior.ridge * problem.n_reference * pixel * pixels ** 2


def damping_ridge(problem, prior, start, pixel):
    """(d, d) the damped-SVD ridge R (``z^T R z``, z = x - start): no direction of x is cheap to swing.

    G = J^T J / n is the mean squared motion of the n reference points per
    unit of x, in pixels: J is their 3D Jacobian at ``start`` over w, the
    world size of a pixel at the curves (eq. 2's own metric, so motion
    towards the camera counts too), G = V diag(g) V^T.
    ``R = damping * n * w / 2 * V diag(max(F^2 - g, 0)) V^T`` with F =
    ``damping_pixels``: along a direction that moves the curves by F px a
    unit or more nothing is added (strong shapes keep their reach), along
    one that moves them s < F px (a weak shape; the difference of two shapes
    that move a curve alike, eyeWide and eyeLookUp on ICT's upper lid) the
    curvature is raised as if it moved them F px, at ``damping`` (d) x
    eq. 2's curvature at 1 px of residual. Such a direction's sensitivity
    to the stroke is then s / ((1 - d) s^2 + d F^2) units a pixel, at most
    1 / (2 F sqrt(d (1 - d))): half a pixel moves it 0.083 at most for
    d = 0.1 and F = 10 while eq. 2's weights are those of 1 px residuals
    (IRLS reweights by each residual, so this is a guide; measured max
    0.044-0.068). It also pulls weak shapes and such trades back towards
    the start, which costs fit.
    """
    n = problem.n_reference
    jacobian = problem.curve_jacobian(start)[:n].reshape(3 * n, -1) / max(pixel, 1e-300)
    # scipy's divide-and-conquer driver: numpy's eigh took 70 ms for 53 shapes on a busy machine (0.2 here).
    motion, basis = scipy.linalg.eigh(jacobian.T @ jacobian / n, driver="evd")
    shortfall = np.maximum(prior.damping_pixels ** 2 - motion, 0.0)
    return 0.5 * prior.damping * n * pixel * (basis * shortfall) @ basis.T


#: The artist prior's price is lowered by these factors, in turn, while the pose misses the
#: strokes by more than FIT_PIXELS (mean px a point) and each step gains FIT_GAIN_PIXELS.
PRICE_STEPS = (1.0, 0.25, 0.06, 0.0)
FIT_PIXELS = 0.4
#: A stroke eq. 2 alone fits within this (mean px a point) is one the rig can draw: below a hand's tremor.
FIT_EXACT = 0.3
FIT_GAIN_PIXELS = 0.35
#: ... and for a hand's stroke (eq. 2 alone misses it by more than FIT_EXACT), within a hand's own error.
HAND_GAIN_PIXELS = 0.75
#: A shape counts as used when it moves more than this from the anchor.
SHAPE_ON = 0.05


def discrepancy(problem, stage, first, x_start, objective_start):
    """Lower the prior's price while the pose misses what was drawn (Morozov's discrepancy principle).

    ``first`` is the pose at the full price; it stands if it fits within
    FIT_PIXELS (mean px a point). Otherwise eq. 2 + eq. 3 alone shows what
    the rig can reach. If that fits exactly (within FIT_EXACT) the stroke
    is one the rig can draw, and the sparsest pose of the prices in
    PRICE_STEPS that fits within FIT_GAIN_PIXELS of it is kept, or eq. 2's
    own pose (opposing shapes and all: the drawing asks for them). If not,
    the stroke is a hand's, beyond reach or off it: the tolerance is
    HAND_GAIN_PIXELS and no price below PRICE_STEPS[-2] is used: the pose saturates instead of flipping shapes
    to their bounds for fractions of a pixel. Among the poses that fit, the
    one moving fewest shapes (by more than SHAPE_ON) wins.

    ``stage(x, objective, factor)`` poses at ``factor`` x the price and
    returns (x, reset ids, (iterations, evaluations)); at factor 0 it also
    takes ``settle=False`` (stop after the solve, return (x, objective,
    counts)) and ``solved=True`` (x is that solve's: run the rest), so the
    cleanup of eq. 2's own pose is skipped when it cannot change the verdict
    (:func:`_verdict_stands`). Every price is tried on every call: nothing
    carries from one search to the next.

    Returns (x, reset ids, iterations, evaluations).
    """
    nit = nfev = 0
    error = problem.summary(first[0])[2]
    if error <= FIT_PIXELS:
        return (*first, nit, nfev)
    solved, solved_objective, counts = stage(x_start, objective_start, 0.0, settle=False)
    nit, nfev = nit + counts[0], nfev + counts[1]
    if _verdict_stands(problem.summary(solved)[2], error):
        return (*first, nit, nfev)
    plain, plain_reset, counts = stage(solved, solved_objective, 0.0, solved=True)
    nit, nfev = nit + counts[0], nfev + counts[1]
    reachable = problem.summary(plain)[2]
    exact = reachable <= FIT_EXACT
    gain = FIT_GAIN_PIXELS if exact else HAND_GAIN_PIXELS
    if error <= reachable + gain:
        return (*first, nit, nfev)
    candidates = [(first[0], first[1], error)]
    for factor in PRICE_STEPS[1:-1]:
        x, reset, counts = stage(x_start, objective_start, factor)
        nit, nfev = nit + counts[0], nfev + counts[1]
        candidates.append((x, reset, problem.summary(x)[2]))
    if exact:
        candidates.append((plain, plain_reset, reachable))
    fitting = [c for c in candidates if c[2] <= reachable + gain] or candidates[-1:]
    # The simplest that fits: no opposing shapes on together, fewest shapes moved, then the closer fit.
    anchor = problem.anchor
    pairs = problem.constant("opposing", lambda: opposing_pairs(problem.curve_jacobian(anchor)[: problem.n_reference]))

    def simplicity(candidate):
        moved = np.abs(candidate[0] - anchor)
        fighting = sum(1 for i, j in pairs if min(moved[i], moved[j]) > OPPOSING_TOGETHER)
        return fighting, int((moved > SHAPE_ON).sum()), candidate[2]

    chosen = min(fitting, key=simplicity)
    if simplicity(chosen)[0]:
        # Opposing shapes on together must buy SEPARATION_PIXELS, as in separate_opposing.
        calmer = [c for c in candidates if not simplicity(c)[0] and c[2] <= reachable + SEPARATION_PIXELS]
        chosen = min(calmer, key=simplicity) if calmer else chosen
    return chosen[0], chosen[1], nit, nfev


#: How much cleanup may lower the miss of eq. 2's own pose (mean px a point) and still be assumed not to.
#: Cleanup returns parameters and re-solves the rest from there (at most 5 steps): it raises the
#: miss, or lowers it only by what the solve before it left (a step gaining under tol of itself).
CLEANUP_SLACK = 0.05


def _verdict_stands(solved_error, error):
    """Whether the price's pose stands whatever cleanup does to eq. 2's own pose (which misses by ``solved_error``).

    :func:`discrepancy` keeps the priced pose when it misses the strokes by
    at most the gain more than eq. 2's pose after cleanup. When eq. 2's pose
    before cleanup is a hand's (beyond FIT_EXACT + CLEANUP_SLACK) and the
    priced pose is within HAND_GAIN_PIXELS - CLEANUP_SLACK of it, cleanup
    (which raises that miss, or lowers it by under CLEANUP_SLACK) leaves
    the stroke a hand's and the priced pose within the gain: the same
    verdict without it. On the 11 GRID clips (face and lips) every frame's
    parameters are bit-for-bit those of the full test.
    """
    return solved_error > FIT_EXACT + CLEANUP_SLACK and error <= solved_error + HAND_GAIN_PIXELS - CLEANUP_SLACK


def cleanup_and_resolve(problem, x, objective, anchor, regularisation, threshold, searched, solver, lo, hi, tol,
                        plain=False, hold=None):
    """Cleanup (§3.1), then let the parameters that stay make up for the ones returned (IRLS only).

    ``plain`` (the continuous artist prior): only parameters the search
    started away from the anchor are candidates, and their returns are
    judged by eq. 2 + eq. 3 alone, without the prior's price, ridge and
    far-field ``hold`` (``objective`` is then not used), so what those save
    cannot pay for a visible loss of fit; the re-solve still minimises with
    them.

    Returns (x, reset ids, cleanup evaluations, iterations, evaluations).
    """
    if not plain:
        x, reset, extra = _cleanup(problem, x, objective, anchor, regularisation, threshold)
    else:
        with without_prior(problem, regularisation, hold):
            plain = Regularisation(l2=regularisation.l2, l1=regularisation.l1, rest=regularisation.rest)
            # Only what the search started away from the anchor: the price (an L1 towards the start) has
            # already returned, continuously, every other parameter that buys less than it costs.
            started = regularisation.centre != anchor
            x, reset, extra = _cleanup(problem, x, problem.energy(x) + plain.penalty(x), anchor, plain, threshold,
                                       only=started)
    returned = np.zeros(problem.rig.n_params, dtype=bool)
    returned[list(reset)] = True
    searched_and_reset = returned[searched]
    kept = searched[~searched_and_reset]
    # Returning a parameter that was never searched (it moves no curve) needs no re-solve.
    if solver == "irls" and kept.size and searched_and_reset.any():
        x, _, nit, nfev, _ = run_irls(problem, x, lo, hi, kept, tol, regularisation, None, max_iterations=5)
        return x, reset, extra, nit, nfev
    return x, reset, extra, 0, 0


#: Two parameters the rig says undo each other (:func:`.prior.opposing_pairs`) may not both
#: move from the anchor by more than this (units of x) in an artist's pose.
OPPOSING_TOGETHER = 0.15
#: ... unless keeping only one misses the strokes by this much more (mean px a point).
SEPARATION_PIXELS = 1.0


def separate_opposing(problem, x, objective, anchor, lo, hi, active, tol, regularisation, pair_pixels=None):
    """Never two opposing shapes on together: for each such pair, keep the one whose pose is cheaper.

    The price already makes exact cancellation pointless, but shapes that
    oppose over the curves while each also does something else (the demo
    face's jawOpen and jawForward on the lower lip) can still both buy fit.
    Each pair found on together is settled by re-solving twice, with one or
    the other returned to the anchor, and keeping the lower objective, unless
    that pose misses the strokes by SEPARATION_PIXELS more (mean px a point)
    than the pair did: then the drawing asks for both. The one returned leaves the searched parameters (so
    cleanup's re-solve does not bring it back).

    ``pair_pixels`` (``ArtistPrior.pair_pixels``, None: not asked) also keeps
    both when the separated pose misses the points the pair moves
    (:func:`_pair_points`) by more than that many px (mean a point) more
    than the pair did: a local test, as a pair that fits one feature
    clearly better together (a brow raised and knitted, AU1 + AU4) is
    diluted in the mean over every curve (on ICT's nine video curves,
    separating a brow raised and knitted, or a pucker with a stretch, misses
    the pair's points by 1.8-2.7 px and the whole drawing by 0.3-0.7 px).

    Returns (x, iterations, evaluations, objective, searched parameter ids).
    """
    nit = nfev = 0

    def among_active():
        jacobian = problem.curve_jacobian(anchor)[: problem.n_reference]
        return [(int(active[i]), int(active[j])) for i, j in opposing_pairs(jacobian[:, :, active])]

    pairs = problem.constant(("opposing among", active.tobytes()), among_active)
    for i, j in pairs:
        if min(abs(x[i] - anchor[i]), abs(x[j] - anchor[j])) <= OPPOSING_TOGETHER:
            continue
        if i not in active or j not in active:
            continue
        best = None
        for off in (i, j):
            trial = x.copy()
            trial[off] = anchor[off]
            kept = active[active != off]
            trial, value, more_nit, more_nfev, _ = run_irls(problem, trial, lo, hi, kept, tol, regularisation, None,
                                                           max_iterations=20)
            nit, nfev = nit + more_nit, nfev + more_nfev
            if best is None or value < best[1]:
                best = (trial, value, kept)
        if problem.summary(best[0])[2] > problem.summary(x)[2] + SEPARATION_PIXELS:
            continue
        if pair_pixels is not None:
            near = problem.constant(("pair points", i, j), functools.partial(_pair_points, problem, anchor, i, j))
            if problem.point_misses(best[0])[near].mean() > problem.point_misses(x)[near].mean() + pair_pixels:
                continue
        x, objective, active = best
    return x, nit, nfev, objective, active


def _pair_points(problem, anchor, i, j):
    """(n,) bool: the reference points parameters i and j move most.

    Those whose summed motion (world units a unit of each, at the anchor;
    depth included) is over a quarter of the largest: a point either shape
    moves well counts, one both barely touch does not. Never empty for a
    pair :func:`.prior.opposing_pairs` found (it needs motion of both).
    """
    jacobian = problem.curve_jacobian(anchor)[: problem.n_reference]
    motion = np.linalg.norm(jacobian[:, :, i], axis=1) + np.linalg.norm(jacobian[:, :, j], axis=1)
    return motion > 0.25 * motion.max(initial=0.0)


@contextlib.contextmanager
def without_prior(problem, regularisation, hold, active=True):
    """Within the block, the problem is eq. 2 + eq. 3 alone (when ``active``): no hold rows, price or ridge.

    The damping ridge (``ArtistPrior.damping``) stays: it is asked for
    stability, not simplicity, so what the rig can reach is measured with it
    and a stroke that falls back to eq. 2 stays damped.
    """
    if not active:
        yield
        return
    weights, floors = problem.weights, getattr(problem, "floors", None)
    price, ridge = regularisation.price, regularisation.ridge
    if hold is not None:
        problem.weights = weights.copy()
        problem.weights[-len(hold):] = 0.0
    problem.floors, regularisation.price, regularisation.ridge = None, None, None
    try:
        yield
    finally:
        problem.weights, problem.floors = weights, floors
        regularisation.price, regularisation.ridge = price, ridge


def fit_on_support(problem, x, anchor, lo, hi, tol, regularisation, hold):
    """Re-solve without the price over the parameters the prior chose (a relaxed lasso).

    The prior decides which shapes move; the drawing (and the far-field
    hold, which stays) decides how far. The price, left in, would shrink
    every amplitude and leave strokes a pixel or more short.
    """
    support = np.flatnonzero(x != anchor)
    if support.size == 0:
        return x, 0, 0
    price = regularisation.price
    regularisation.price = None
    try:
        x, _, nit, nfev, _ = run_irls(problem, x, lo, hi, support, tol, regularisation, None)
    finally:
        regularisation.price = price
    return x, nit, nfev


def world_per_pixel(problem):
    """World units per pixel at the reference curves' depth (their length over their image length)."""
    return float(problem.reference_lengths.sum()) / max(sum(problem.image_lengths), 1e-12)



def plain_solve(problem, regularisation, hold, x, lo, hi, active, tol):
    """Eq. 2 + eq. 3 alone from x (and the damping ridge, when asked for): (x, objective, iterations, evaluations,
    message); what the rig can reach."""
    with without_prior(problem, regularisation, hold):
        return run_irls(problem, x, lo, hi, active, tol, regularisation, None)


def prior_weight(problem, prior, plain, priced):
    """How strongly the continuous prior speaks: 1 unless it costs more fit than a hand's error (a discrepancy).

    ``plain`` and ``priced`` are the poses of eq. 2 + eq. 3 alone (what the
    rig can reach; with the damping ridge, when asked for) and with the full
    prior. If the prior's pose misses the
    strokes by at most ``fit_loss[0]`` (mean px a point) more than eq. 2's,
    the weight is 1: the prior's simpler pose stands. From ``fit_loss[1]``
    on it is 0: the drawing asks for the shapes eq. 2 uses (a known pose, a
    stroke the rig draws exactly). In between, linear. But a stroke eq. 2
    itself misses by ``reach[1]`` or more (a hand's, beyond what the rig can
    draw) keeps the whole prior whatever it costs, and one it misses by
    ``reach[0]`` to ``reach[1]`` keeps that share: chasing an unreachable
    stroke is what flips opposing shapes to their bounds. Both fits are values
    of minimisations, which move continuously with the strokes, so, unlike
    a choice between prices (Morozov's discrepancy principle as the staged
    search applies it), the weight never jumps.
    """
    low, high = prior.fit_loss
    reached = problem.summary(plain)[2]
    loss = problem.summary(priced)[2] - reached
    costly = np.clip((high - loss) / (high - low), 0.0, 1.0)
    exact, hand = prior.reach
    unreachable = np.clip((reached - exact) / (hand - exact), 0.0, 1.0)
    return float(max(costly, unreachable))


def weigh_prior(problem, regularisation, hold, weight):
    """Scale the prior's price and far-field hold rows by ``weight`` (in place); the damping ridge stays whole."""
    if regularisation.price is not None:
        regularisation.price = regularisation.price * weight
    if hold is not None:
        problem.weights[-len(hold):] *= weight


def charge_opposing(problem, regularisation, prior, x):
    """Price each of two opposing shapes moved together by its partner's share of their motion (in place).

    For a pair the rig says undo each other over the curves
    (:func:`.prior.opposing_pairs`), both moved from the start in x, each
    one's price is multiplied by ``1 + opposing * s``, where s is the share
    of the pair's curve motion its partner makes: the lesser of the two pays
    most, and the price is a Lipschitz function of x (no choice of which
    one goes). Returns whether any price changed.
    """
    if regularisation.price is None or prior.opposing <= 0:
        return False
    jacobian = problem.curve_jacobian(x)[: problem.n_reference]
    motion = np.abs(x - regularisation.centre) * curve_motion(jacobian, problem.n_reference)
    factor = np.ones(len(x))
    for i, j in opposing_pairs(jacobian):
        both = motion[i] + motion[j]
        if both > 0:
            factor[i] = max(factor[i], 1 + prior.opposing * motion[j] / both)
            factor[j] = max(factor[j], 1 + prior.opposing * motion[i] / both)
    if (factor == 1).all():
        return False
    regularisation.price = regularisation.price * factor
    return True
