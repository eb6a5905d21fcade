"""Sketch-based posing (paper §3.1): find the rig parameters that carry a
reference curve on the mesh onto a sketched target curve.

The energy is the paper's: eq. 2, the summed distance between corresponding
reference and target points, plus eq. 3 for every constraint curve, the
summed distance its points move from where they were. Two solvers minimise
it:

``"simplex"``
    The paper's downhill simplex (Numerical Recipes' amoeba) with its
    fractional tolerance of 0.05, and no knowledge of the rig.
``"irls"`` (default)
    Iteratively reweighted least squares on the same sum of norms: each
    norm ||r|| is majorised by ||r||^2 / (2 ||r0||) + ||r0|| / 2, so every
    step is a box-constrained quadratic programme in d unknowns, solved
    exactly by block principal pivoting (:mod:`sketchrig_nb.posing.qp`).
    For blend shapes the curve points and their Jacobian are exact; other
    rigs are re-linearised each step (Levenberg-Marquardt damped) over only
    the vertices under the curves. The residuals, their Jacobian, the
    normal equations and the QP are compiled (:mod:`sketchrig_nb.posing._kernels`):
    a 15-shape pose takes about 2 ms, the paper's took seconds.

Correspondence. The paper pairs the points once, by arc length, and puts the
target at the reference's depths (``correspondence="fixed"``). When a pose
stretches the curve unevenly or moves it in depth, even the exact optimum of
that problem leaves the posed curve off what was drawn. The default,
``"reproject"``, pairs every posed reference point with the target point at
its own arc-length fraction of the posed curve's image, at its own posed
distance from the camera, at every evaluation, and differentiates that
pairing in closed form (:mod:`sketchrig_nb.posing.correspondence`). The energy is
still eq. 2 + eq. 3; its zero set is "the posed curve lies on the drawn one".

Large rigs (paper §6): ``active="auto"`` searches only the parameters that
can move the curves; ``l2``/``l1`` add optional regularisation towards rest.

Which pose among those that fit (:mod:`sketchrig_nb.posing.prior`). A
person's stroke is never exactly reachable, and eq. 2 alone then buys
fractions of a pixel with opposing shapes and far-away motion. The IRLS
default, ``prior="artist"``, prices curve motion (L1 towards the start),
holds the mesh far from the curves (implicit eq. 3) and adds a small
ridge: one strongly convex problem, re-priced once for opposing shapes
moved together and weighted by what it costs in fit against eq. 2 alone,
so half a pixel of stroke changes the pose continuously, never by a choice
between explanations (``search="staged"`` is the earlier search over
prices). ``prior=None`` is eq. 2 + eq. 3 alone;
``solver="simplex"`` is never changed by the prior.
"""
from __future__ import annotations

import functools
import time

import numpy as np

from .._validation import (
    InputError,
    InputTypeError,
    as_number,
    as_stroke,
    as_vector,
    as_whole,
)
from ..camera import Camera, as_camera
from ..rigs.base import Rig
from ..surface import SurfaceCurve
from .cleanup import DEFAULT_CLEANUP_THRESHOLD
from .irls import run_irls
from .prior import DEFAULT_PRIOR, ArtistPrior, far_field_hold
from .problem import PoseProblem
from .regularisation import Regularisation
from .result import PoseResult
from .selection import AUTO_ACTIVE_FRACTION, searched_count, searched_parameters
from .simplex import run_simplex
from .stages import (
    apply_prior,
    charge_opposing,
    cleanup_and_resolve,
    discrepancy,
    fit_on_support,
    plain_solve,
    prior_weight,
    separate_opposing,
    weigh_prior,
    without_prior,
)

__all__ = ["pose", "SOLVERS", "AUTO_ACTIVE_FRACTION", "AUTO_PRIOR_MAX_SEARCHED"]

SOLVERS = ("irls", "simplex")

#: ``prior="auto"`` is the artist prior only for problems that search at most this many
#: parameters (see ``pose``'s ``prior``): beyond it, it costs 2-3x eq. 2 alone and, on the
#: scaling benchmark's dense rigs, moves as many shapes.
AUTO_PRIOR_MAX_SEARCHED = 128


def _check_curve(curve, name, vertex_count):
    if not isinstance(curve, SurfaceCurve):
        raise InputTypeError(f"{name} must be a SurfaceCurve (see project_stroke), got {type(curve).__name__}")
    if curve.corners.max() >= vertex_count:
        raise InputError(f"{name} refers to vertex {curve.corners.max()} but the rig has {vertex_count} vertices")
    return curve


def pose(rig: Rig, camera: Camera, reference: SurfaceCurve, target, constraints=(), x0=None,
         solver: str = "irls", cleanup: bool = True, callback=None, *, tol: float | None = None,
         correspondence: str = "reproject", cleanup_threshold: float = DEFAULT_CLEANUP_THRESHOLD,
         active="auto", l2: float = 0.0, l1: float = 0.0, constraint_weight: float = 1.0,
         max_iterations: int | None = None, max_evaluations: int | None = None, anchor=None,
         prior="auto") -> PoseResult:
    """Pose a rig so that a reference curve meets a sketched target (paper §3.1).

    Parameters
    ----------
    rig : Rig
        Any articulation space (blend shapes, sketch deformers, ...).
    camera : Camera
        The camera the strokes were drawn through.
    reference : SurfaceCurve or list of SurfaceCurve
        The curve on the mesh to move (its anchors follow the pose). A list
        poses several pairs at once (their eq. 2 terms add up).
    target : (m, 2) float, or a list of them (one per reference)
        The target stroke in canvas pixels; reversed if its end is nearer
        the reference's start than its start is (§3.1), and resampled to
        the reference's point count (eq. 1).
    constraints : sequence of SurfaceCurve
        Curves to keep where they are at the start pose (eq. 3).
    x0 : (d,) float, optional
        Where the search starts (warm start); the rig's rest pose by default.
        With an ``anchor``, only a start: the problem is the anchor's (the
        prior is centred there, parameters not searched stay there).
    anchor : (d,) float, optional
        The pose whose constraint curve positions eq. 3 keeps and to which
        cleanup returns parameters; ``x0`` by default. Video animation
        starts each frame at the previous frame's pose but anchors at rest.
    solver : {"irls", "simplex"}
        ``"simplex"`` is always the paper's downhill simplex.
    cleanup : bool
        Run the cleanup stage: parameters whose return to the anchor raises
        the energy by less than ``cleanup_threshold`` x (reference length)
        per point of the curves they move go back (see :func:`.cleanup.cleanup`); the
        others are then re-solved.
    callback : callable, optional
        ``callback(intermediate_result)`` with ``x`` and ``energy``
        attributes after each iteration; raise ``StopIteration`` to stop.
    tol : float, optional
        The stopping tolerance, which each solver reads its own way (as in
        ``scipy.optimize.minimize``). Simplex: the fractional spread of the
        simplex's energies (0.05, the paper's, by default). IRLS: it stops
        when a step lowers the energy by less than ``tol`` (1e-3 by
        default) of itself and by less than ``tol`` / 1e4 of the
        reference's length per point, or at an exact fit (the mean point
        within 1e-13 of the reference's length of its target).
    max_iterations : int, optional
        Most solver iterations: IRLS steps (100 by default; poses take 2 to
        20) or simplex moves (no limit by default). Reaching it is said in
        ``message``.
    max_evaluations : int, optional
        Most energy evaluations: the simplex's ``func`` calls (200 x the
        searched parameters by default) or IRLS's residual evaluations (no
        limit by default).
    correspondence : {"reproject", "fixed"}
        ``"fixed"`` is the paper's one-off arc-length pairing at the
        reference's depths; ``"reproject"`` re-pairs points from the posed
        curve at every evaluation (see the module docstring).
    active : "auto", None or sequence of int
        Parameters to search. ``"auto"`` keeps those that can move the
        curves by at least ``AUTO_ACTIVE_FRACTION`` (1e-3) of what the
        strongest parameter can (paper §6's remedy for large rigs) and move
        them visibly, 0.5 px at half a unit (:mod:`.selection`); ``None``
        searches all.
    l2, l1 : float
        Optional regularisation towards the rest pose, added to the energy
        as ``l2 * ||x - rest||^2 + l1 * ||x - rest||_1`` (world units per
        unit of x); off by default. Use for sketches that leave the pose
        under-determined; l1 prefers sparse poses.
    constraint_weight : float
        Weight of eq. 3 relative to eq. 2 (the paper's 1).
    prior : "auto", "artist", None or ArtistPrior
        What to prefer among the poses that fit (:mod:`.prior`). ``"artist"``
        (with :data:`.prior.DEFAULT_PRIOR`'s weights, or an ``ArtistPrior``
        of your own) adds a price on curve motion (few shapes, none undoing
        another) and an implicit eq. 3 hold on the mesh far from every
        curve (nothing far moves unless the rig ties it to the curves).
        ``None`` minimises eq. 2 + eq. 3 alone, as the paper does.
        ``"auto"`` (default) is ``"artist"`` for ``solver="irls"`` when at
        most :data:`AUTO_PRIOR_MAX_SEARCHED` (128) parameters can move the
        curves, and ``None`` for ``"simplex"``, which stays the paper's
        exactly; the paper's whole method is ``solver="simplex",
        correspondence="fixed"``. Above 128 searched parameters the prior
        costs 2-3x eq. 2 alone (measured: 36 against 17 ms at 200 dense
        synthetic shapes, 207 against 63 ms at 500) and moved as many shapes
        there (a median of 125 and 326), so ``"auto"`` is ``None`` there;
        ``prior="artist"`` insists.
        ``result.energy`` is eq. 2 + eq. 3 of the given curves either way.

    Returns
    -------
    PoseResult

    Raises
    ------
    ValueError, TypeError
        On bad input; nothing is changed.
    """
    started = time.perf_counter()
    if not isinstance(rig, Rig):
        raise InputTypeError(f"rig must be a Rig (e.g. BlendShapeRig), got {type(rig).__name__}")
    camera = as_camera(camera)
    if rig.n_params == 0:
        raise InputError(f"the rig has no parameters to pose ({type(rig).__name__} with no shapes or deformers)")
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if correspondence not in ("reproject", "fixed"):
        raise InputError(f"correspondence must be 'reproject' or 'fixed', got {correspondence!r}")
    references, targets = _as_pairs(reference, target, rig.n_vertices)
    constraints = tuple(_check_curve(c, f"constraints[{i}]", rig.n_vertices) for i, c in enumerate(constraints))
    x_start = rig.rest.copy() if x0 is None else as_vector(x0, rig.n_params, "x0")
    x_anchor = x_start.copy() if anchor is None else as_vector(anchor, rig.n_params, "anchor")
    lo, hi = rig.bounds[:, 0], rig.bounds[:, 1]
    for name, values in (("x0", x_start), ("anchor", x_anchor)):
        if not np.all((values >= lo) & (values <= hi)):
            raise InputError(f"{name} must lie within the rig's bounds")
    l1, l2 = as_number(l1, "l1 (regularisation weight)", low=0), as_number(l2, "l2 (regularisation weight)", low=0)
    constraint_weight = as_number(constraint_weight, "constraint_weight", low=0)
    cleanup_threshold = as_number(cleanup_threshold, "cleanup_threshold", low=0)
    tol = None if tol is None else as_number(tol, "tol", low=0, low_open=True)
    max_iterations = None if max_iterations is None else as_whole(max_iterations, "max_iterations", 1)
    max_evaluations = None if max_evaluations is None else as_whole(max_evaluations, "max_evaluations", 1)
    drawn_ids = np.unique(np.concatenate([c.vertex_ids for c in (*references, *constraints)]))
    # (d,) each parameter's reach of the drawn curves; computed once, only if asked for.
    drawn_reach = functools.cache(lambda: rig.influence(drawn_ids))
    prior = _as_prior(prior, solver, lambda: searched_count(rig, drawn_reach, active))
    hold = factors = None
    if prior is not None:
        found = far_field_hold(rig, (*references, *constraints), x_anchor, prior)
        hold, factors = (None, None) if found is None else found
    held = constraints if hold is None else (*constraints, hold)
    problem = PoseProblem(rig, camera, references, targets, held, x_anchor, correspondence, constraint_weight)
    # Only what can move the drawn curves is searched: a parameter that moves only held
    # vertices could only raise the energy.
    active_ids = searched_parameters(problem, active, x_anchor, None if hold is None else drawn_reach)
    # What is not searched is at the anchor, whatever x0 held: x0 only says where the search starts.
    x_start = np.where(np.isin(np.arange(rig.n_params), active_ids), x_start, x_anchor)
    regularisation = Regularisation(l2=float(l2), l1=float(l1), rest=rig.rest)
    if prior is not None:
        apply_prior(problem, regularisation, prior, hold, factors, x_anchor)
        problem.anchor = x_anchor
        base_price = regularisation.price

    continuous = prior is not None and prior.search == "continuous" and solver == "irls"
    run = run_simplex if solver == "simplex" else run_irls
    x, objective, nit, nfev, message = run(problem, x_start, lo, hi, active_ids, tol, regularisation, callback,
                                           max_iterations, max_evaluations)
    if continuous and max_iterations is None and max_evaluations is None and callback is None:
        # Caps and callbacks see one solve, as they would without the prior.
        x, more_nit, more_nfev = _weighted(problem, regularisation, prior, hold, x_start, x, lo, hi, active_ids, tol)
        nit, nfev = nit + more_nit, nfev + more_nfev
    stopped = message.startswith("stopped")
    # The prior's stages follow the first solve unless a callback stopped it or a cap the caller set
    # ended it (caps stay caps).
    capped = message != "converged" and (max_iterations is not None or max_evaluations is not None)
    use_prior = prior is not None and solver == "irls" and not stopped and not capped
    if continuous:
        use_prior = False            # one convex problem, no stages: cleanup follows

    def stage(x, objective, factor, settle=True, solved=False):
        """One price: (re-solve,) separate opposing shapes, cleanup, fit on the support.

        At price 0 the hold is off too: eq. 2 + eq. 3 alone, all the rig can reach.
        ``settle=False`` stops after the solve and returns (x, objective, counts);
        ``solved=True`` takes x and objective as that solve's and runs the rest.
        """
        counts = [0, 0]
        plain = factor == 0
        with without_prior(problem, regularisation, hold, plain):
            if factor is not None and not solved:
                if not plain:
                    regularisation.price = base_price * factor
                x, objective, n_it, n_fev, _ = run_irls(problem, x, lo, hi, active_ids, tol, regularisation, None,
                                                        max_iterations)
                counts = [n_it, n_fev]
                if not settle:
                    return x, objective, counts
            searched = active_ids
            if use_prior and not plain:
                x, n_it, n_fev, objective, searched = separate_opposing(
                    problem, x, objective, x_anchor, lo, hi, active_ids, tol, regularisation, prior.pair_pixels)
                counts = [counts[0] + n_it, counts[1] + n_fev]
            reset = ()
            if cleanup and not stopped:
                # The continuous prior's cleanup is judged by eq. 2 + eq. 3 alone (see cleanup_and_resolve).
                x, reset, extra, n_it, n_fev = cleanup_and_resolve(
                    problem, x, objective, x_anchor, regularisation, cleanup_threshold, searched, solver, lo, hi, tol,
                    continuous, hold)
                counts = [counts[0] + n_it, counts[1] + n_fev + extra]
        if use_prior and not plain:
            x, n_it, n_fev = fit_on_support(problem, x, x_anchor, lo, hi, tol, regularisation, hold)
            counts = [counts[0] + n_it, counts[1] + n_fev]
        return x, reset, counts

    x_first, objective_first = x, objective
    x, reset, counts = stage(x, objective, None)
    nit, nfev = nit + counts[0], nfev + counts[1]
    if use_prior:
        x, reset, more_nit, more_nfev = discrepancy(problem, stage, (x, reset), x_first, objective_first)
        nit, nfev = nit + more_nit, nfev + more_nfev
    energy, targets, pixel_error = problem.summary(x)
    if hold is not None:
        energy -= float(problem.curve_energies(x)[0, -1])        # the hold is the prior's, not eq. 3's
    result = PoseResult(
        x=x, energy=energy, nit=nit, nfev=nfev, reset=reset,
        reset_names=tuple(rig.names[i] for i in reset), message=message,
        success=not message.startswith("stopped"), pixel_error=pixel_error,
        active=active_ids, target_points=targets, solver=solver, correspondence=correspondence,
    )
    result.time = time.perf_counter() - started
    return result


def _weighted(problem, regularisation, prior, hold, x_start, priced, lo, hi, active, tol):
    """The continuous prior's pose: ``priced`` (full prior) unless it costs more fit than a hand's error.

    Opposing shapes moved together are re-priced and solved once more
    (:func:`.stages.charge_opposing`). Unless the pose is then within
    ``fit_loss[0]`` of the strokes (the weight is 1 whatever eq. 2 reaches),
    eq. 2 + eq. 3 alone are solved too; :func:`.stages.prior_weight` says
    how much of the prior to keep, and below 1 the prior is scaled and the
    problem solved again from ``priced`` (strongly convex: the start does
    not change the minimiser). Returns (x, iterations, evaluations).
    """
    nit = nfev = 0
    if charge_opposing(problem, regularisation, prior, priced):
        priced, _, nit, nfev, _ = run_irls(problem, priced, lo, hi, active, tol, regularisation, None)
    if problem.summary(priced)[2] <= prior.fit_loss[0]:
        return priced, nit, nfev              # within fit_loss[0] of the stroke: the weight is 1 whatever eq. 2 reaches
    # From the anchor, not the warm start: what the rig can reach is then a function of the strokes alone.
    plain, _, more_nit, more_nfev, _ = plain_solve(problem, regularisation, hold, problem.anchor, lo, hi, active, tol)
    nit, nfev = nit + more_nit, nfev + more_nfev
    weight = prior_weight(problem, prior, plain, priced)
    if weight == 1:
        return priced, nit, nfev
    weigh_prior(problem, regularisation, hold, weight)
    if weight == 0:
        return plain, nit, nfev               # the drawing asks for what eq. 2 uses
    x, _, more_nit, more_nfev, _ = run_irls(problem, priced, lo, hi, active, tol, regularisation, None)
    return x, nit + more_nit, nfev + more_nfev


def _as_prior(prior, solver, count_searched):
    """The ArtistPrior to use, or None for eq. 2 + eq. 3 alone; ``count_searched()`` is asked only for "auto"."""
    if isinstance(prior, ArtistPrior):
        return prior
    if prior is None:
        return None
    if prior == "auto":
        return DEFAULT_PRIOR if solver == "irls" and count_searched() <= AUTO_PRIOR_MAX_SEARCHED else None
    if prior == "artist":
        return DEFAULT_PRIOR
    raise InputError(f"prior must be 'auto', 'artist', None or an ArtistPrior, got {prior!r}")


def _as_pairs(reference, target, vertex_count):
    """Validate one reference and target, or equally long sequences of them."""
    if isinstance(reference, SurfaceCurve):
        return (_check_curve(reference, "reference", vertex_count),), (as_stroke(target, "target"),)
    if not isinstance(reference, (list, tuple)) or not reference:
        raise InputTypeError(f"reference must be a SurfaceCurve (see project_stroke) or a list of them, "
                        f"got {type(reference).__name__}")
    if not isinstance(target, (list, tuple)) or len(target) != len(reference):
        raise InputError(f"give one target stroke per reference curve: {len(reference)} references, "
                         f"got {len(target) if isinstance(target, (list, tuple)) else 'a single stroke'}")
    references = tuple(_check_curve(c, f"reference[{i}]", vertex_count) for i, c in enumerate(reference))
    targets = tuple(as_stroke(t, f"target[{i}]") for i, t in enumerate(target))
    return references, targets
