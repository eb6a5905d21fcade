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
"""
from __future__ import annotations

import time

import numpy as np

from .._validation import as_stroke, as_vector
from ..camera import Camera
from ..rigs.base import Rig
from ..surface import SurfaceCurve
from .cleanup import DEFAULT_CLEANUP_THRESHOLD
from .cleanup import cleanup as _cleanup
from .irls import run_irls
from .problem import PoseProblem
from .regularisation import Regularisation
from .result import PoseResult
from .simplex import run_simplex

__all__ = ["pose", "SOLVERS", "AUTO_ACTIVE_FRACTION"]

SOLVERS = ("irls", "simplex")

#: ``active="auto"`` searches the parameters that can move the curves by at
#: least this fraction of the strongest parameter's reach (paper §6).
AUTO_ACTIVE_FRACTION = 1e-3


def _check_curve(curve, name, vertex_count):
    if not isinstance(curve, SurfaceCurve):
        raise TypeError(f"{name} must be a SurfaceCurve (see project_stroke), got {type(curve).__name__}")
    if curve.corners.max() >= vertex_count:
        raise ValueError(f"{name} refers to vertex {curve.corners.max()} but the rig has {vertex_count} vertices")
    return curve


def pose(rig: Rig, camera: Camera, reference: SurfaceCurve, target, constraints=(), x0=None,
         solver: str = "irls", cleanup: bool = True, callback=None, *, tol: float | None = None,
         correspondence: str = "reproject", cleanup_threshold: float = DEFAULT_CLEANUP_THRESHOLD,
         active="auto", l2: float = 0.0, l1: float = 0.0, constraint_weight: float = 1.0,
         max_iterations: int | None = None, max_evaluations: int | None = None, anchor=None) -> PoseResult:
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
        strongest parameter can (paper §6's remedy for large rigs); ``None``
        searches all.
    l2, l1 : float
        Optional regularisation towards the rest pose, added to the energy
        as ``l2 * ||x - rest||^2 + l1 * ||x - rest||_1`` (world units per
        unit of x); off by default. Use for sketches that leave the pose
        under-determined; l1 prefers sparse poses.
    constraint_weight : float
        Weight of eq. 3 relative to eq. 2 (the paper's 1).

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
        raise TypeError(f"rig must be a Rig (e.g. BlendShapeRig), got {type(rig).__name__}")
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if correspondence not in ("reproject", "fixed"):
        raise ValueError(f"correspondence must be 'reproject' or 'fixed', got {correspondence!r}")
    references, targets = _as_pairs(reference, target, rig.n_vertices)
    constraints = tuple(_check_curve(c, f"constraints[{i}]", rig.n_vertices) for i, c in enumerate(constraints))
    x_start = rig.rest.copy() if x0 is None else as_vector(x0, rig.n_params, "x0")
    x_anchor = x_start.copy() if anchor is None else as_vector(anchor, rig.n_params, "anchor")
    lo, hi = rig.bounds[:, 0], rig.bounds[:, 1]
    for name, values in (("x0", x_start), ("anchor", x_anchor)):
        if not np.all((values >= lo) & (values <= hi)):
            raise ValueError(f"{name} must lie within the rig's bounds")
    if l1 < 0 or l2 < 0:
        raise ValueError(f"regularisation weights must be >= 0, got l1={l1}, l2={l2}")
    problem = PoseProblem(rig, camera, references, targets, constraints, x_anchor, correspondence, constraint_weight)
    active_ids = _active_parameters(problem, active)
    regularisation = Regularisation(l2=float(l2), l1=float(l1), rest=rig.rest)

    run = run_simplex if solver == "simplex" else run_irls
    x, objective, nit, nfev, message = run(problem, x_start, lo, hi, active_ids, tol, regularisation, callback,
                                           max_iterations, max_evaluations)
    reset = ()
    if cleanup and not message.startswith("stopped"):
        x, reset, extra = _cleanup(problem, x, objective, x_anchor, regularisation, cleanup_threshold)
        nfev += extra
        returned = np.zeros(rig.n_params, dtype=bool)
        returned[list(reset)] = True
        searched_and_reset = returned[active_ids]
        kept = active_ids[~searched_and_reset]
        # Returning a parameter that was never searched (it moves no curve) needs no re-solve.
        if solver == "irls" and kept.size and searched_and_reset.any():
            # Let the parameters that stay make up for the ones returned.
            x, _, more_nit, more_nfev, _ = run_irls(problem, x, lo, hi, kept, tol, regularisation, None,
                                                          max_iterations=5)
            nit, nfev = nit + more_nit, nfev + more_nfev
    energy, targets, pixel_error = problem.summary(x)
    result = PoseResult(
        x=x, energy=energy, nit=nit, nfev=nfev, reset=reset,
        reset_names=tuple(rig.names[i] for i in reset), message=message,
        success=not message.startswith("stopped"), pixel_error=pixel_error,
        active=active_ids, target_points=targets, solver=solver, correspondence=correspondence,
    )
    result.time = time.perf_counter() - started
    return result


def _as_pairs(reference, target, vertex_count):
    """Validate one reference and target, or equally long sequences of them."""
    if isinstance(reference, SurfaceCurve):
        return (_check_curve(reference, "reference", vertex_count),), (as_stroke(target, "target"),)
    if not isinstance(reference, (list, tuple)) or not reference:
        raise TypeError(f"reference must be a SurfaceCurve (see project_stroke) or a list of them, "
                        f"got {type(reference).__name__}")
    if not isinstance(target, (list, tuple)) or len(target) != len(reference):
        raise ValueError(f"give one target stroke per reference curve: {len(reference)} references, "
                         f"got {len(target) if isinstance(target, (list, tuple)) else 'a single stroke'}")
    references = tuple(_check_curve(c, f"reference[{i}]", vertex_count) for i, c in enumerate(reference))
    targets = tuple(as_stroke(t, f"target[{i}]") for i, t in enumerate(target))
    return references, targets


def _active_parameters(problem, active):
    rig = problem.rig
    if active is None:
        return np.arange(rig.n_params)
    if isinstance(active, str):
        if active != "auto":
            raise ValueError(f"active must be 'auto', None or parameter indices, got {active!r}")
        reach, scale = problem.reach, problem.scale
        # Keep the parameters that can move the curves by at least 1e-3 of what the
        # strongest one can: ICT's brow and blink shapes reach the lips at 1e-4.
        ids = np.flatnonzero((reach > 1e-12 * scale) & (reach >= AUTO_ACTIVE_FRACTION * reach.max(initial=0.0)))
        if ids.size == 0:
            raise ValueError(
                "no rig parameter moves the curves: draw the reference curve over a part of the mesh the rig deforms"
            )
        return ids
    ids = np.unique(np.asarray(active, dtype=np.int64))
    if ids.size == 0 or ids.min() < 0 or ids.max() >= rig.n_params:
        raise ValueError(f"active must index parameters 0..{rig.n_params - 1}, got {ids.tolist()}")
    return ids
