"""Sketch-based posing (paper §3.1): find the rig parameters that carry a
reference curve on the mesh onto a sketched target curve.

The energy is the paper's: eq. 2, the summed distance between corresponding
reference and target points, plus eq. 3 for every constraint curve. Two
solvers minimise it:

``"simplex"``
    The paper's downhill simplex (Numerical Recipes' amoeba) with its
    fractional tolerance of 0.05, and no knowledge of the rig.
``"irls"`` (default)
    Iteratively reweighted least squares on the same sum of norms: every
    step is a box-constrained QP in d unknowns, solved exactly
    (:mod:`sketchrig_nb.posing.qp`); exact Jacobians for blend shapes, other
    rigs re-linearised over the vertices under the curves; the inner loops
    compiled (:mod:`sketchrig_nb.posing._kernels`).

``correspondence="reproject"`` (default) pairs every posed reference point
with the target at its own arc-length fraction of the posed curve's image,
because the paper's one-off pairing (``"fixed"``) leaves even the exact
optimum off the drawn curve when a pose stretches it unevenly. Among the
poses that fit, ``prior="artist"`` (:mod:`.prior`) prefers the one an
animator would set. The site's *How it works* page says more.

The order: :func:`pose` validates its input once (:class:`_Request`),
builds the problem (:class:`.problem.PoseProblem`), chooses the searched
parameters (:mod:`.selection`) and the pricing (:mod:`.pricing`), runs one
strategy (:func:`.artist.artist_pose`, or :func:`_paper_pose`: a solve and
cleanup) and reports the result. Every value is passed on, none patched:
the pose is a function of the strokes, the anchor and the options, and a
warm start (``x0``) only says where the search begins.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from .._validation import InputError, InputTypeError, as_number, as_stroke, as_strokes, as_vector, as_whole
from ..camera import Camera, as_camera
from ..rigs.base import Rig
from ..surface import SurfaceCurve
from .artist import artist_pose
from .cache import PoseCache
from .cleanup import DEFAULT_CLEANUP_THRESHOLD
from .cleanup import cleanup as cleanup_stage
from .irls import irls
from .pricing import artist_pricing, plain_pricing
from .prior import DEFAULT_PRIOR, ArtistPrior, far_field_hold
from .problem import PoseProblem
from .result import PoseResult, Solved, SolveSettings, callback_stop
from .selection import AUTO_ACTIVE_FRACTION, searched_count, searched_parameters
from .simplex import run_simplex

__all__ = ["pose", "SOLVERS", "AUTO_ACTIVE_FRACTION", "AUTO_PRIOR_MAX_SEARCHED"]

SOLVERS = ("irls", "simplex")

#: ``prior="auto"`` is the artist prior only for problems that search at most this many
#: parameters (see ``pose``'s ``prior``): beyond it, it costs 2-3x eq. 2 alone and, on the
#: scaling benchmark's dense rigs, moves as many shapes.
AUTO_PRIOR_MAX_SEARCHED = 128


def pose(rig: Rig, camera: Camera, reference: SurfaceCurve, target, constraints=(), x0=None, *,
         solver: str = "irls", cleanup: bool = True, callback=None, tol: float | None = None,
         correspondence: str = "reproject", cleanup_threshold: float = DEFAULT_CLEANUP_THRESHOLD,
         active="auto", l2: float = 0.0, l1: float = 0.0, constraint_weight: float = 1.0,
         max_iterations: int | None = None, max_evaluations: int | None = None, anchor=None,
         prior="auto", cache: PoseCache | None = None, second_core: bool = False) -> PoseResult:
    """Pose a rig so that a reference curve meets a sketched target (paper §3.1; the module docstring).

    Parameters
    ----------
    rig, camera : Rig, Camera
    reference : SurfaceCurve or list of SurfaceCurve
        The curve(s) on the mesh to move; a list poses several pairs at once.
    target : (m, 2) float, or a list of them (one per reference)
        Strokes in pixels of ``camera``, reversed if drawn the other way (§3.1), resampled (eq. 1).
    constraints : sequence of SurfaceCurve
        Curves kept where they are at the anchor (eq. 3), weighted ``constraint_weight`` (1).
    x0, anchor : (d,) float, optional
        Where the search starts (rest), only a start; the pose eq. 3 holds and the prior centres on.
    solver, correspondence : str
        ``"irls"`` or the paper's ``"simplex"``; ``"reproject"`` or the paper's ``"fixed"`` pairing.
    cleanup, cleanup_threshold : bool, float
        §3.1's cleanup (poses without the prior), its budget a fraction of the reference's length a point.
    callback : callable, optional
        ``callback(intermediate_result)`` after each iteration; raise ``StopIteration`` to stop.
    tol, max_iterations, max_evaluations : optional
        The simplex's fractional spread (0.05) or IRLS's relative gain a step (1e-3); caps.
    active : "auto", None or sequence of int
        Parameters searched: ``"auto"`` those that visibly move the curves (:mod:`.selection`), None all.
    l2, l1 : float
        Optional regularisation towards rest (world units per unit of x).
    prior : "auto", "artist", None or ArtistPrior
        None: eq. 2 + eq. 3 alone; ``"auto"``: the artist prior (:mod:`.prior`) for IRLS up to
        :data:`AUTO_PRIOR_MAX_SEARCHED` parameters.
    cache : PoseCache, optional
        Yours to keep between poses of the same curves (a drag, a video); the same pose either way.
    second_core : bool
        Start the artist prior's eq. 2 alone solve (the third step of
        :func:`.artist.artist_pose`) on a helper thread beside the priced
        solves, for blend-shape rigs: the same pose, sooner when the solves
        are long (a video frame of many shapes, which ``animate`` poses this
        way), later when they are short (a stroke's pose: the threads then
        mostly wait for each other's interpreter lock, and the step is often
        not needed).

    Returns
    -------
    PoseResult
        ``energy`` is eq. 2 + eq. 3 of the given curves, whatever the prior.

    Raises
    ------
    ValueError, TypeError
        On bad input (:class:`~sketchrig_nb.InputError`), naming what was expected.
    """
    started = time.perf_counter()
    request = _Request.validated(rig, camera, reference, target, constraints=constraints, x0=x0, anchor=anchor,
                                 solver=solver, correspondence=correspondence)
    if not isinstance(second_core, (bool, np.bool_)):
        raise InputTypeError(f"second_core must be True or False, got {second_core!r}")
    if cache is not None and not isinstance(cache, PoseCache):
        raise InputTypeError(f"cache must be a PoseCache (sketchrig_nb.posing.PoseCache) or None, got "
                             f"{type(cache).__name__}")
    numbers = _numbers(tol=tol, cleanup_threshold=cleanup_threshold, l2=l2, l1=l1, constraint_weight=constraint_weight,
                       max_iterations=max_iterations, max_evaluations=max_evaluations)
    settings = SolveSettings(numbers["tol"], numbers["max_iterations"], numbers["max_evaluations"],
                             callback_stop(callback))
    options = {"cleanup": cleanup, "active": active, "prior": prior, "second_core": bool(second_core)}
    result = _pose(request, settings, options, numbers, cache)
    result.time = time.perf_counter() - started
    return result


@dataclass(frozen=True)
class _Request:
    """What ``pose`` was asked, validated: from here on every value is trusted."""

    rig: Rig
    camera: Camera
    references: tuple
    targets: tuple
    constraints: tuple
    start: np.ndarray
    anchor: np.ndarray
    solver: str
    correspondence: str

    @classmethod
    def validated(cls, rig, camera, reference, target, *, constraints, x0, anchor, solver, correspondence):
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
        start = rig.rest.copy() if x0 is None else as_vector(x0, rig.n_params, "x0")
        anchor = start.copy() if anchor is None else as_vector(anchor, rig.n_params, "anchor")
        lo, hi = rig.bounds[:, 0], rig.bounds[:, 1]
        for name, values in (("x0", start), ("anchor", anchor)):
            if not np.all((values >= lo) & (values <= hi)):
                raise InputError(f"{name} must lie within the rig's bounds")
        return cls(rig, camera, references, targets, constraints, start, anchor, solver, correspondence)


def _numbers(*, tol, cleanup_threshold, l2, l1, constraint_weight, max_iterations, max_evaluations):
    """pose()'s numeric options, validated, by name."""
    return {
        "tol": None if tol is None else as_number(tol, "tol", low=0, low_open=True),
        "cleanup_threshold": as_number(cleanup_threshold, "cleanup_threshold", low=0),
        "l2": as_number(l2, "l2 (regularisation weight)", low=0),
        "l1": as_number(l1, "l1 (regularisation weight)", low=0),
        "constraint_weight": as_number(constraint_weight, "constraint_weight", low=0),
        "max_iterations": None if max_iterations is None else as_whole(max_iterations, "max_iterations", 1),
        "max_evaluations": None if max_evaluations is None else as_whole(max_evaluations, "max_evaluations", 1),
    }


def _pose(request, settings, options, numbers, cache) -> PoseResult:
    """The pose of a validated request: the problem, the searched set, one strategy, the result."""
    rig, anchor = request.rig, request.anchor
    cleanup, active, prior = options["cleanup"], options["active"], options["prior"]
    # (d,) each parameter's reach of the drawn curves; computed once, only if asked for.
    drawn_reach = functools.cache(lambda: rig.influence(
        np.unique(np.concatenate([c.vertex_ids for c in (*request.references, *request.constraints)]))))
    prior = _as_prior(prior, request.solver, lambda: searched_count(rig, drawn_reach, active))
    curves = (*request.references, *request.constraints)
    found = None if prior is None else far_field_hold(rig, curves, anchor, prior, cache)
    hold, factors = (None, None) if found is None else found
    held = request.constraints if hold is None else (*request.constraints, hold)
    problem = PoseProblem(rig, request.camera, request.references, request.targets, held, anchor,
                          correspondence=request.correspondence, constraint_weight=numbers["constraint_weight"],
                          cache=cache)
    # Only what can move the drawn curves is searched: a parameter that moves only held
    # vertices could only raise the energy.
    searched = searched_parameters(problem, active, anchor, None if hold is None else drawn_reach)
    # What is not searched is at the anchor, whatever x0 held: x0 only says where the search starts.
    is_searched = np.zeros(rig.n_params, dtype=bool)
    is_searched[searched] = True
    start = np.where(is_searched, request.start, anchor)
    if prior is not None:
        pricing = artist_pricing(problem, prior, factors, anchor, numbers["l2"], numbers["l1"])
        solved = artist_pose(problem, pricing, prior, start, searched, settings, options["second_core"])
        reset = ()
    else:
        pricing = plain_pricing(problem, numbers["l2"], numbers["l1"])
        solved, reset = _paper_pose(problem, pricing, start, searched, settings, solver=request.solver,
                                    anchor=anchor, threshold=numbers["cleanup_threshold"] if cleanup else None)
    return _result(problem, pricing, request, solved, reset, searched)


def _paper_pose(problem, pricing, start, searched, settings, *, solver, anchor, threshold):
    """Eq. 2 + eq. 3 (and ``l1``/``l2``) minimised, then §3.1's cleanup (``threshold`` None: none).

    Returns (Solved, reset ids). After cleanup the parameters that stay
    make up for those returned (IRLS only, at most 5 steps).
    """
    solved = (run_simplex if solver == "simplex" else irls)(problem, pricing, start, searched, settings)
    if threshold is None or solved.message.startswith("stopped"):
        return solved, ()
    x, reset, evaluations = cleanup_stage(problem, pricing, solved.x, solved.objective, anchor, threshold=threshold)
    solved = solved._replace(x=x, nfev=solved.nfev + evaluations)
    returned = np.isin(searched, reset)
    kept = searched[~returned]
    # Returning a parameter that was never searched (it moves no curve) needs no re-solve.
    if solver == "irls" and kept.size and returned.any():
        again = irls(problem, pricing, x, kept, SolveSettings(settings.tol, max_iterations=5))
        solved = solved._replace(x=again.x, nit=solved.nit + again.nit, nfev=solved.nfev + again.nfev)
    return solved, reset


def _result(problem, pricing, request, solved: Solved, reset, searched) -> PoseResult:
    """The PoseResult of a solve: eq. 2 + eq. 3 of the given curves (the hold's rows weigh nothing)."""
    weights = pricing.plain().weights if pricing.hold else None
    energy, targets, pixel_error = problem.summary(solved.x, weights)
    return PoseResult(
        x=solved.x, energy=energy, nit=solved.nit, nfev=solved.nfev, reset=reset,
        reset_names=tuple(request.rig.names[i] for i in reset), message=solved.message,
        success=not solved.message.startswith("stopped"), pixel_error=pixel_error, active=searched,
        target_points=targets, solver=request.solver, correspondence=request.correspondence,
    )


def _as_prior(prior, solver, count_searched):
    """The ArtistPrior to use, or None for eq. 2 + eq. 3 alone; ``count_searched()`` is asked only for "auto"."""
    if isinstance(prior, ArtistPrior):
        return None if solver == "simplex" else prior
    if prior is None:
        return None
    if prior == "auto":
        return DEFAULT_PRIOR if solver == "irls" and count_searched() <= AUTO_PRIOR_MAX_SEARCHED else None
    if prior == "artist":
        return DEFAULT_PRIOR if solver == "irls" else None
    raise InputError(f"prior must be 'auto', 'artist', None or an ArtistPrior, got {prior!r}")


def _check_curve(curve, name, vertex_count):
    if not isinstance(curve, SurfaceCurve):
        raise InputTypeError(f"{name} must be a SurfaceCurve (see project_stroke), got {type(curve).__name__}")
    if curve.corners.max() >= vertex_count:
        raise InputError(f"{name} refers to vertex {curve.corners.max()} but the rig has {vertex_count} vertices")
    return curve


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
    targets = as_strokes(target, "target")
    return references, targets
