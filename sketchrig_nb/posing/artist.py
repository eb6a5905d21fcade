"""The artist prior's search (``pose(prior="artist")``): one convex problem, weighted by what it costs in fit.

:mod:`.prior` says what the prior prefers and why; :mod:`.pricing` builds
its terms. The search, in order (each a solve of :func:`.irls.irls`):

1. the priced problem from the search's start (eq. 2 + eq. 3, the price,
   the ridge and the far-field hold, all centred at the anchor);
2. if two shapes the rig says undo each other both moved, each is priced
   up by its partner's share of their motion and the problem solved again
   (:func:`charge_opposing`);
3. unless that pose is within ``fit_loss[0]`` of every stroke, eq. 2 + eq. 3
   alone, from the anchor, shows what the rig can reach, and
   :func:`prior_weight` says how much of the prior to keep; below 1 the
   price and hold are scaled and the problem solved again.

Every step is a function of the strokes and the anchor: a warm start
changes where step 1 begins, not the problem, which is strongly convex at
a fixed correspondence.
"""
from __future__ import annotations

import numpy as np

from .._beside import beside
from .irls import irls
from .prior import curve_motion, opposing_pairs
from .result import Solved, SolveSettings

__all__ = ["artist_pose", "charge_opposing", "prior_weight"]


def artist_pose(problem, pricing, prior, start, active, settings, second_core: bool = False) -> Solved:
    """The artist prior's pose of ``problem`` (module docstring), searched from ``start`` over ``active``.

    With caps or a callback in ``settings``, the caller sees one solve: step 1 alone.
    Step 3's solve of eq. 2 + eq. 3 alone starts from the anchor and reads
    nothing of steps 1 and 2, so with ``second_core``, for a linear rig,
    whose every evaluation is a compiled kernel over the problem's own
    arrays, it runs beside them on the helper thread
    (:mod:`sketchrig_nb._beside`): the same solve, wherever it runs. Other
    rigs evaluate through their own code (a deformer's mesh constraint
    queries trimesh), so theirs runs after them, as it does without
    ``second_core``.
    """
    if settings.capped:
        return irls(problem, pricing, start, active, settings)
    reach = beside(lambda stop: _reach(problem, pricing.plain(), active, settings.tol, stop),
                   on_helper=second_core and problem.linear)
    try:
        return _staged(problem, pricing, prior, start, active, SolveSettings(settings.tol), reach)
    finally:
        reach.drop()


def _reach(problem, plain, active, tol, stop) -> Solved:
    """Eq. 2 + eq. 3 alone (``plain``) solved from the anchor, and its misses per curve, remembered by the problem.

    :func:`prior_weight` asks for those misses; evaluated here, on the
    helper thread, they are ready when it does. ``stop`` (an Event) ends
    the solve at its next step once the pose is not wanted.
    """
    solved = irls(problem, plain, plain.regularisation.centre, active,
                  SolveSettings(tol, stop=lambda x, objective: stop.is_set()))
    if not stop.is_set():
        problem.curve_misses(solved.x)
    return solved


def _staged(problem, pricing, prior, start, active, more, reach) -> Solved:
    """Steps 1 to 3 of the module docstring; ``reach.result()`` is step 3's solve of eq. 2 + eq. 3 alone."""
    priced = irls(problem, pricing, start, active, more)
    charged = charge_opposing(problem, pricing, prior, priced.x)
    if charged is not None:
        pricing = charged
        priced = irls(problem, pricing, priced.x, active, more).after(priced)
    if problem.curve_misses(priced.x).max() <= prior.fit_loss[0]:
        return priced                 # every curve within fit_loss[0]: the weight is 1 whatever eq. 2 reaches
    plain = reach.result()
    weight = prior_weight(problem, prior, plain.x, priced.x)
    counted = plain.after(priced)
    if weight == 1:
        return priced._replace(nit=counted.nit, nfev=counted.nfev)
    if weight == 0:
        return counted                # the drawing asks for what eq. 2 uses
    return irls(problem, pricing.scaled(weight), priced.x, active, more).after(counted)


def prior_weight(problem, prior, plain, priced) -> float:
    """How strongly the prior speaks: 1 unless it costs more fit than a hand's error (a discrepancy).

    ``plain`` and ``priced`` are the poses of eq. 2 + eq. 3 alone (what the
    rig can reach) and with the full prior. Each reference curve is judged
    on its own, and the least weight is kept: a brow raised and knitted
    that the prior flattens is not hidden by the lips it fits. If the
    prior's pose misses a curve by at most ``fit_loss[0]`` (mean px a point
    of that curve) more than eq. 2's,
    the weight is 1; from ``fit_loss[1]`` more it is 0 (a known pose, a
    stroke the rig draws exactly); linear between. A stroke eq. 2 itself
    misses by ``reach[1]`` or more (a hand's, beyond what the rig can draw)
    keeps the whole prior, and one it misses by ``reach[0]`` to ``reach[1]``
    that share: chasing an unreachable stroke is what flips opposing shapes
    to their bounds. Both fits are values of minimisations, which move
    continuously with the strokes, so the weight never jumps.
    """
    low, high = prior.fit_loss
    reached = problem.curve_misses(plain)
    loss = problem.curve_misses(priced) - reached
    costly = np.clip((high - loss) / (high - low), 0.0, 1.0)
    exact, hand = prior.reach
    unreachable = np.clip((reached - exact) / (hand - exact), 0.0, 1.0)
    # Judged curve by curve, the least weight: a feature the prior misses is not hidden by others it fits.
    return float(np.maximum(costly, unreachable).min())


def charge_opposing(problem, pricing, prior, x):
    """The pricing with each of two opposing shapes moved together priced by its partner's share; None if none.

    For a pair the rig says undo each other over the curves
    (:func:`.prior.opposing_pairs`), both moved from the anchor in x, each
    one's price is multiplied by ``1 + opposing * s``, where s is the share
    of the pair's curve motion its partner makes: the lesser of the two pays
    most, and the price is a Lipschitz function of x (no choice of which
    one goes).
    """
    price = pricing.regularisation.price
    if price is None or prior.opposing <= 0:
        return None
    jacobian = problem.curve_jacobian(x)[: problem.n_reference]
    # A linear rig's Jacobian is the same at every x: its motion per unit, as its pairs, once per layout.
    motion = np.abs(x - pricing.regularisation.centre) * problem.constant(
        "reference motion", lambda: curve_motion(jacobian, problem.n_reference))
    first, second = problem.constant("opposing", lambda: _as_columns(opposing_pairs(jacobian)))
    both = motion[first] + motion[second]
    moved = both > 0
    first, second, both = first[moved], second[moved], both[moved]
    # Each shape keeps its largest charge over its pairs (a maximum: in any order the same number).
    factor = np.ones(len(x))
    np.maximum.at(factor, first, 1 + prior.opposing * motion[second] / both)
    np.maximum.at(factor, second, 1 + prior.opposing * motion[first] / both)
    if (factor == 1).all():
        return None
    return pricing.with_price(price * factor)


def _as_columns(pairs):
    """(i (k,), j (k,)) int64 of a list of k index pairs: the pairs' two sides, for vectorised charges."""
    both = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    return both[:, 0].copy(), both[:, 1].copy()
