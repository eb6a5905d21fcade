"""The cleanup stage of §3.1: parameters that barely change the energy go back to their start."""
from __future__ import annotations

import numpy as np

__all__ = ["cleanup", "DEFAULT_CLEANUP_THRESHOLD", "CLEANUP_PIXELS"]

#: Cleanup (§3.1) resets a parameter when returning it to its start raises the
#: energy by less than this fraction of the reference curve's length per
#: curve point. 2e-3 of a 5 cm lip is 0.1 mm a point: invisible, and ten
#: times more than the ~1e-4 cm leaks of ICT's brow and blink shapes into the
#: lips could ever buy.
DEFAULT_CLEANUP_THRESHOLD = 2e-3

#: Whatever the threshold, a return that costs less than this many pixels a
#: curve point (the energy measured in the curve's own image scale) is
#: invisible, so it always fits the budget: a shape at its bound that buys
#: 0.03 mm on the lips (ICT's browInnerUp_L for a lip stroke, ~0.05 px) goes
#: back. Larger floors hold back real slow motion in video (0.02 of jawOpen
#: a frame).
CLEANUP_PIXELS = 0.1


def _pixel_budgets(problem, pixels):
    """Per reference: ``pixels`` px a point, in world units at the curve's image scale (K,)."""
    budgets = []
    for part, length, image_length in zip(problem._slices, problem.reference_lengths, problem.image_lengths):
        world_per_pixel = length / max(image_length, 1e-12)
        budgets.append(pixels * world_per_pixel * (part.stop - part.start))
    return np.array(budgets)


def cleanup(problem, pricing, x, objective, anchor, *, threshold=DEFAULT_CLEANUP_THRESHOLD, pixels=CLEANUP_PIXELS,
            only=None):
    """The cleanup stage of §3.1: return to the anchor every parameter that barely matters.

    Each reference curve has a budget of ``threshold`` x its length x its
    point count; returning a set of parameters may raise the energy by at
    most the summed budgets of the curves they move (a brow parameter is
    judged by the brow curve's budget, not by every curve's). A parameter is
    a candidate when returning it alone stays within budget; candidates are
    taken cheapest first and the longest run of them whose returns
    *together* stay within the run's budget goes back, so many tiny changes
    cannot add up to a visible one. All trials are evaluated in two batches.

    ``pricing`` (:class:`.pricing.Pricing`) weighs the energy and adds its
    regularisation; ``objective`` is that at x; ``only`` ((d,) bool,
    optional) limits the candidates to those parameters.

    Returns (x, returned parameter ids, evaluations).
    """
    budgets, moves = problem.cleanup_budgets(threshold)
    budgets = np.maximum(budgets, _pixel_budgets(problem, pixels))

    def objectives(poses):
        return problem.energies(poses, pricing.weights) + pricing.regularisation.penalties(poses)

    solved = float(objective)
    changed = np.flatnonzero((x != anchor) if only is None else (x != anchor) & only)
    if changed.size == 0:
        return x, (), 0
    singles = np.repeat(x[None], len(changed), axis=0)
    singles[np.arange(len(changed)), changed] = anchor[changed]
    # A parameter that moves no curve costs nothing to return: it always goes.
    tiny = 1e-12 * problem.scale
    slack = objectives(singles) - solved - moves[:, changed].T @ budgets
    # ... so it goes first, and a run of others that overshoots the budget cannot hold it back.
    slack[~moves[:, changed].any(axis=0)] = -np.inf
    order = np.argsort(slack, kind="stable")
    candidates = changed[order][slack[order] <= tiny]
    evaluations = len(changed)
    if candidates.size == 0:
        return x, (), evaluations
    # Row j returns the j+1 cheapest candidates together.
    runs = np.repeat(x[None], len(candidates), axis=0)
    for j, k in enumerate(candidates):
        runs[j:, k] = anchor[k]
    touched = np.logical_or.accumulate(moves[:, candidates].T, axis=0)             # (runs, K)
    within = np.flatnonzero(objectives(runs) - solved <= touched @ budgets + tiny)
    evaluations += len(candidates)
    if within.size == 0:
        return x, (), evaluations
    keep = int(within.max()) + 1
    return runs[keep - 1].copy(), tuple(sorted(int(k) for k in candidates[:keep])), evaluations
