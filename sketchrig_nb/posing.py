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
    exactly by block principal pivoting (:mod:`sketchrig_nb.solvers`).
    For blend shapes the curve points and their Jacobian are exact; other
    rigs are re-linearised each step (Levenberg-Marquardt damped) over only
    the vertices under the curves. The residuals, their Jacobian, the
    normal equations and the QP are compiled (:mod:`sketchrig_nb._kernels`):
    a 15-shape pose takes about 2 ms, the paper's took seconds.

Correspondence. The paper pairs the points once, by arc length, and puts the
target at the reference's depths (``correspondence="fixed"``). When a pose
stretches the curve unevenly or moves it in depth, even the exact optimum of
that problem leaves the posed curve off what was drawn. The default,
``"reproject"``, pairs every posed reference point with the target point at
its own arc-length fraction of the posed curve's image, at its own posed
distance from the camera, at every evaluation, and differentiates that
pairing in closed form (:mod:`sketchrig_nb.correspondence`). The energy is
still eq. 2 + eq. 3; its zero set is "the posed curve lies on the drawn one".

Large rigs (paper §6): ``active="auto"`` searches only the parameters that
can move the curves; ``l2``/``l1`` add optional regularisation towards rest.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import _kernels
from ._validation import as_stroke, as_vector
from .camera import Camera
from .correspondence import _norms
from .pose_problem import PoseProblem
from .rigs.base import Rig
from .solvers import downhill_simplex, solve_box_qp
from .surface import SurfaceCurve

__all__ = ["pose", "PoseResult", "PoseProblem", "SOLVERS", "DEFAULT_CLEANUP_THRESHOLD"]

SOLVERS = ("irls", "simplex")

#: Cleanup (§3.1) resets a parameter when returning it to its start raises the
#: energy by less than this fraction of the reference curve's length per
#: curve point. 2e-3 of a 5 cm lip is 0.1 mm a point: invisible, and ten
#: times more than the ~1e-4 cm leaks of ICT's brow and blink shapes into the
#: lips could ever buy.
DEFAULT_CLEANUP_THRESHOLD = 2e-3

#: ``active="auto"`` searches the parameters that can move the curves by at
#: least this fraction of the strongest parameter's reach (paper §6).
AUTO_ACTIVE_FRACTION = 1e-3


class PoseResult(dict):
    """The outcome of :func:`pose`, with attribute access like scipy's OptimizeResult.

    Attributes
    ----------
    x : (d,) float
        The pose found, after cleanup.
    energy : float
        Eq. 2 + eq. 3 at ``x`` (world units), with the final correspondence.
    nit, nfev : int
        Solver iterations and energy (or linearisation) evaluations.
    reset : tuple of int
        Parameters the cleanup stage returned to their start.
    reset_names : tuple of str
    message : str
    success : bool
    pixel_error : float
        Mean image-space distance (pixels) from each posed reference point
        to its target point.
    active : (a,) int
        Parameters that were searched (those that can move the curves).
    target_points : (n, 3) float
        The 3D target points of the final correspondence.
    time : float
        Wall-clock seconds of the whole call.
    """

    __getattr__ = dict.get

    def __setattr__(self, key, value):
        self[key] = value

    def __repr__(self):
        keys = ("x", "energy", "pixel_error", "nit", "nfev", "reset_names", "message", "time")
        return "PoseResult(\n" + "\n".join(f"  {k}={self.get(k)!r}," for k in keys) + "\n)"


def _check_curve(curve, name, vertex_count):
    if not isinstance(curve, SurfaceCurve):
        raise TypeError(f"{name} must be a SurfaceCurve (see project_stroke), got {type(curve).__name__}")
    if curve.corners.max() >= vertex_count:
        raise ValueError(f"{name} refers to vertex {curve.corners.max()} but the rig has {vertex_count} vertices")
    return curve


# ------------------------------------------------------------------- IRLS
@dataclass
class _Regularisation:
    l2: float = 0.0
    l1: float = 0.0
    rest: np.ndarray = None

    def penalty(self, x):
        if self.l2 == 0 and self.l1 == 0:
            return 0.0
        z = x - self.rest
        return self.l2 * float(z @ z) + self.l1 * float(np.abs(z).sum())

    def add_to(self, hessian, gradient, x, active, floor):
        """Add the majorised regularisation terms to a step's quadratic model."""
        if self.l2 == 0 and self.l1 == 0:
            return hessian, gradient
        z = x[active] - self.rest[active]
        # |z| is floored at 0.01 (parameter units) in the L1 majoriser, or a
        # parameter at rest would see an infinite weight and never leave it.
        diagonal = 2 * self.l2 + self.l1 / np.maximum(np.abs(z), 1e-2)
        return hessian + np.diag(diagonal), gradient + diagonal * z


def _irls(problem: PoseProblem, x, lo, hi, active, tol, max_iterations, regularisation, stop):
    """Minimise eq. 2 + eq. 3 (+ optional regularisation) over the active parameters.

    Each iteration majorises every norm ||f_i|| at the current residual by
    ||f_i||^2 / (2 ||f_i0||) + const and linearises f (exact for blend
    shapes with fixed pairing), giving a box-constrained QP for the step;
    Levenberg-Marquardt damping keeps steps that do not lower the energy
    from being taken.

    Returns (x, objective, iterations, evaluations, stopped).
    """
    weights = problem.weights
    floor = 1e-9 * problem.scale
    # Done at an exact fit: the mean point within 1e-13 of the curve's length of its target
    # (Gauss-Newton gets there in one more step, and no converged simplex is then lower).
    done = 1e-13 * problem.scale * len(weights)
    # Or when a step gains less than tol / 1e4 of the curve's length per point: where
    # the best fit is not exact, IRLS converges linearly and its tail is invisible.
    negligible = 1e-4 * tol * problem.scale * len(weights)
    x = x.copy()
    residual, jac = problem.residuals(x, active)
    norms = _norms(residual)
    objective = float(weights @ norms) + regularisation.penalty(x)
    nfev, damping, iterations = 1, 0.0, 0
    for iterations in range(1, max_iterations + 1):
        # A tiny ridge on the step (Levenberg): shapes that move the curve alike make
        # H singular. It must stay tiny: at 1e-6 of the mean diagonal it halved every
        # step along the valley of mouthLeft/mouthRight and IRLS crept for 100 steps.
        hessian, gradient = _kernels.normal_equations(residual, jac, weights / np.maximum(norms, floor), 1e-10)
        hessian, gradient = regularisation.add_to(hessian, gradient, x, active, floor)
        diagonal = hessian.reshape(-1)[:: len(hessian) + 1]       # a view, for the damping below
        step_lo, step_hi = lo[active] - x[active], hi[active] - x[active]
        while True:
            damped = hessian if damping == 0 else hessian + np.diag(damping * diagonal)
            step = solve_box_qp(damped, gradient, step_lo, step_hi)
            candidate = x.copy()
            candidate[active] = np.minimum(np.maximum(x[active] + step, lo[active]), hi[active])  # round-off
            new_residual, new_jac = problem.residuals(candidate, active)
            new_norms = _norms(new_residual)
            value = float(weights @ new_norms) + regularisation.penalty(candidate)
            nfev += 1
            # The majoriser guarantees descent when the residual is affine.
            if problem.affine or value <= objective or damping > 1e6:
                damping = damping / 4 if damping > 1e-6 else 0.0
                break
            damping = max(damping * 8, 1e-3)
        improvement = objective - value
        if value <= objective:
            x, objective, residual, jac, norms = candidate, value, new_residual, new_jac, new_norms
        if stop is not None and stop(x, objective):
            return x, objective, iterations, nfev, True
        if objective <= done or improvement <= max(tol * objective, negligible):
            break
    return x, objective, iterations, nfev, False


# ------------------------------------------------------------------ public
def pose(rig: Rig, camera: Camera, reference: SurfaceCurve, target, constraints=(), x0=None,
         solver: str = "irls", cleanup: bool = True, callback=None, *, tol: float | None = None,
         correspondence: str = "reproject", cleanup_threshold: float = DEFAULT_CLEANUP_THRESHOLD,
         active="auto", l2: float = 0.0, l1: float = 0.0, constraint_weight: float = 1.0,
         max_evaluations: int | None = None, anchor=None) -> PoseResult:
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
        per point of the curves they move go back (see ``_cleanup``); the
        others are then re-solved.
    callback : callable, optional
        ``callback(intermediate_result)`` with ``x`` and ``energy``
        attributes after each iteration; raise ``StopIteration`` to stop.
    tol : float, optional
        Simplex: the fractional tolerance (0.05, the paper's, by default).
        IRLS: it stops when a step lowers the energy by less than ``tol``
        (1e-3 by default) of itself and by less than ``tol`` / 1e4 of the
        reference's length per point, or at an exact fit (the mean point
        within 1e-13 of the reference's length of its target).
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
    regularisation = _Regularisation(l2=float(l2), l1=float(l1), rest=rig.rest)

    run = _run_simplex if solver == "simplex" else _run_irls
    x, objective, nit, nfev, message = run(problem, x_start, lo, hi, active_ids, tol, regularisation, callback,
                                           max_evaluations)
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
            x, _, more_nit, more_nfev, _ = _run_irls(problem, x, lo, hi, kept, tol, regularisation, None, 5)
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


def _intermediate(x, energy):
    return PoseResult(x=x, energy=energy)


def _callback_stop(callback):
    """Adapt a scipy-style callback to a ``stop(x, energy) -> bool`` test."""
    if callback is None:
        return None

    def stop(x, energy):
        try:
            callback(_intermediate(x.copy(), energy))
        except StopIteration:
            return True
        return False
    return stop


def _run_irls(problem, x_start, lo, hi, active, tol, regularisation, callback, max_evaluations):
    tol = 1e-3 if tol is None else float(tol)
    max_iterations = 100 if max_evaluations is None else max(1, int(max_evaluations))
    x, objective, nit, nfev, stopped = _irls(problem, x_start, lo, hi, active, tol, max_iterations, regularisation,
                                             _callback_stop(callback))
    return x, objective, nit, nfev, "stopped by the callback" if stopped else "converged"


def _run_simplex(problem, x_start, lo, hi, active, tol, regularisation, callback, max_evaluations):
    tol = 0.05 if tol is None else float(tol)
    stop = _callback_stop(callback)

    def full(sub_x):
        values = x_start.copy()
        values[active] = sub_x
        return values

    def objective(sub_x):
        values = full(sub_x)
        return problem.energy(values) + regularisation.penalty(values)

    def wrapped(sub_x, value):
        if stop is not None and stop(full(sub_x), value):
            raise StopIteration

    sub, value, nit, nfev, message = downhill_simplex(objective, x_start[active], lo[active], hi[active], tol,
                                                      max_evaluations, wrapped)
    return full(sub), value, nit, nfev, message


def _cleanup(problem, x, objective, anchor, regularisation, threshold):
    """The cleanup stage of §3.1: return to the anchor every parameter that barely matters.

    Each reference curve has a budget of ``threshold`` x its length x its
    point count; returning a set of parameters may raise the energy by at
    most the summed budgets of the curves they move (a brow parameter is
    judged by the brow curve's budget, not by every curve's). A parameter is
    a candidate when returning it alone stays within budget; candidates are
    taken cheapest first and the longest run of them whose returns
    *together* stay within the run's budget goes back, so many tiny changes
    cannot add up to a visible one. All trials are evaluated in two batches.

    ``objective`` is the energy (plus any regularisation) at x.

    Returns (x, returned parameter ids, evaluations).
    """
    budgets, moves = problem.cleanup_budgets(threshold)

    def objectives(poses):
        return problem.energies(poses) + np.array([regularisation.penalty(p) for p in poses])

    solved = float(objective)
    changed = np.flatnonzero(x != anchor)
    if changed.size == 0:
        return x, (), 0
    singles = np.repeat(x[None], len(changed), axis=0)
    singles[np.arange(len(changed)), changed] = anchor[changed]
    # A parameter that moves no curve costs nothing to return: it always goes.
    tiny = 1e-12 * problem.scale
    slack = objectives(singles) - solved - moves[:, changed].T @ budgets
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
