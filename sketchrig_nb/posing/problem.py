"""The posing energy, eq. 2 + eq. 3, prepared once for a rig, camera and curves (paper §3.1).

:class:`PoseProblem` gathers what every evaluation needs: the vertices under
the reference and constraint curves, their barycentric matrix and (for
linear rigs) the curve points' basis, the target strokes with their
arc-length parameterisation, and where the constraint curves start. The
solvers in :mod:`sketchrig_nb.posing` only ask it for residuals, Jacobians
and energies; the inner loops run compiled (:mod:`sketchrig_nb.posing._kernels`).
"""
from __future__ import annotations

import numpy as np

from .._validation import InputError, as_strokes
from ..curves import _reversed_rule
from ..surface import SurfaceCurve
from . import _kernels
from .correspondence import CameraModel, _norms, fixed_targets, target_curves

__all__ = ["PoseProblem"]


def _from_layout(name, doc):
    """A read-only attribute of :class:`PoseProblem` that is its layout's ``name``."""
    return property(lambda problem: getattr(problem._layout, name), doc=doc)


class PoseProblem:
    """Eq. 2 + eq. 3 for reference/target pairs and constraints, prepared once.

    Several reference/target pairs are allowed (a frame of video poses lips,
    brows and lids together); their eq. 2 terms add up. Only the vertices
    under the curves are ever evaluated. For linear rigs the curve points
    are ``P0 + A @ x`` with ``A`` precomputed here.

    Parameters
    ----------
    rig, camera, constraints
        As for :func:`pose`.
    references : sequence of SurfaceCurve
    target_strokes : sequence of (m, 2) float, one per reference
    x_start : (d,) float
        The start pose; constraint curves stay where they are in it.
    correspondence : {"reproject", "fixed"}
    constraint_weight : float
    cache : PoseCache, optional
        Where the layout (what does not depend on the targets) is kept for
        problems of the same objects and start (:mod:`.cache`).
    """

    def __init__(self, rig, camera, references, target_strokes, constraints, x_start, *, correspondence="reproject",
                 constraint_weight=1.0, cache=None):
        if isinstance(references, SurfaceCurve):
            references, target_strokes = (references,), (target_strokes,)
        self.rig, self.camera = rig, camera
        #: The kernels every evaluation of this problem uses, chosen now (:func:`._kernels.current`).
        self.kernels = _kernels.current()
        self.references, self.constraints = tuple(references), tuple(constraints)
        self.correspondence = correspondence
        #: What does not depend on the targets (:class:`_Layout`); the problem reads it through the names below.
        self._layout = _Layout.of(rig, camera, self.references, self.constraints, x_start, cache)
        pixels = self._layout.pixels
        strokes = as_strokes(target_strokes, "target", indexed=False)
        self.target_curves = target_curves([_oriented(stroke, pixels[part])
                                            for stroke, part in zip(strokes, self._slices)])
        # (camera, targets, constraint targets): what every kernel pass of this problem reads.
        self._pairing_args = (self.model.kernel_args, _pack_targets(self.target_curves, self._slices),
                              np.ascontiguousarray(self.constraint_targets))
        if correspondence == "fixed":
            self.fixed = np.vstack([fixed_targets(self.model, target, self.reference_start[part])
                                    for target, part in zip(self.target_curves, self._slices)])
        self.weights = np.concatenate([np.ones(self.n_reference),
                                       np.full(len(self.constraint_targets), float(constraint_weight))])
        #: True when the residual is affine in x, so one quadratic model is exact.
        self.affine = self.linear and correspondence == "fixed"

    # The layout's values, by the names the problem's methods and its callers use (read-only).
    vertex_ids = _from_layout("vertex_ids", "(k,) the vertices under the curves, sorted.")
    n_reference = _from_layout("n_reference", "n: how many reference points (the first n rows).")
    linear = _from_layout("linear", "Whether the rig is linear (blend shapes): points P0 + A x.")
    model = _from_layout("model", "The camera as the kernels use it (correspondence.CameraModel).")
    reference_start = _from_layout("reference_start", "(n, 3) the reference points at the start pose.")
    constraint_targets = _from_layout("constraint_targets", "(N - n, 3) where eq. 3 holds the constraint points.")
    reference_lengths = _from_layout("reference_lengths", "(K,) each reference curve's length at the start (world).")
    image_lengths = _from_layout("image_lengths", "Each reference curve's image length at the start (px).")
    scale = _from_layout("scale", "The curves' summed length (world units), the energy's scale.")
    _stacked = _from_layout("stacked", "(N, k) barycentric matrix of the curve points on vertex_ids.")
    _sizes = _from_layout("sizes", "Points per curve, references then constraints.")
    _slices = _from_layout("slices", "Each reference curve's rows.")
    _base = _from_layout("base", "(N, 3) a linear rig's curve points at rest.")
    _basis = _from_layout("basis", "(N, 3, d) a linear rig's curve Jacobian.")
    _flat_basis = _from_layout("flat_basis", "(3N, d) the same, flat.")
    _flat_base = _from_layout("flat_base", "(3N,) the rest points, flat (for linear_points).")
    _by_parameter = _from_layout("by_parameter", "(d, 3N) A^T by parameter (for linear_points).")

    @property
    def reach(self) -> np.ndarray:
        """(d,) how far each parameter can move any curve vertex over its range (rig.influence)."""
        return self._layout.reach()

    def reference_reach(self) -> np.ndarray:
        """(K, d) how far each parameter can move each reference curve's vertices (rig.influence)."""
        return self._layout.reference_reach()

    def constant(self, key, compute):
        """``compute()``, made once per layout when the rig is linear (its curve Jacobian is the same at any x).

        For what depends only on the curves and that Jacobian, such as which
        parameters oppose each other (:func:`.prior.opposing_pairs`): a video's
        frames then find it once (a shared :class:`.cache.PoseCache`). ``key`` names it
        and everything else it depends on; the value must not be modified.
        """
        if not self.linear:
            return compute()
        memo = self._layout.memo
        if key not in memo:
            memo[key] = compute()
        return memo[key]

    def curve_points(self, x) -> np.ndarray:
        """Reference then constraint points (N, 3) at pose x."""
        if self.linear:
            return self._linear_points(np.asarray(x, dtype=np.float64)[None]).reshape(-1, 3)
        return self._stacked @ self.rig._deform(np.asarray(x, dtype=np.float64), self.vertex_ids)

    def _linear_points(self, poses):
        """A linear rig's curve points P0 + A x, flat (m, 3N), for poses (m, d); the shape checked first.

        The compiled kernel indexes without bounds checks, so a pose of the
        wrong length would read past its arrays rather than fail.
        """
        if poses.ndim != 2 or poses.shape[1] != self.rig.n_params:
            raise InputError(f"poses must be (m, {self.rig.n_params}) parameters, got shape {poses.shape}")
        return self.kernels.linear_points(self._flat_base, self._by_parameter, np.ascontiguousarray(poses))

    def curve_jacobian(self, x) -> np.ndarray:
        """d(curve points)/dx: (N, 3, d)."""
        if self.linear:
            return self._basis
        return np.einsum("nk,kcd->ncd", self._stacked, self.rig.jacobian(x, self.vertex_ids))

    def _active_jacobian(self, x, active):
        """d(curve points)/dx over the active parameters (N, 3, a); for linear rigs made once per layout (a video's
        frames search the same few sets)."""
        if not self.linear:
            # C order, as the compiled kernels were warmed up with: a column pick of a
            # non-linear rig's Jacobian is strided, and a strided array is another
            # signature, which numba would compile on the spot (8 s) at its first pose.
            return np.ascontiguousarray(self.curve_jacobian(x)[:, :, active])
        return self.constant(("active jacobian", active.tobytes()),
                             lambda: np.ascontiguousarray(self._basis[:, :, active]))

    def negated_columns(self, active) -> np.ndarray:
        """(a,) int64: for each active parameter, its own place, or the place of the one whose column it is minus.

        For the normal equations (:func:`._kernels.normal_equations`): a
        linear rig's parameter that moves every curve point exactly opposite
        to the parameter before it (a one-sided offset's -x after its +x,
        :func:`sketchrig_nb.video.offsets.with_offsets`) has a residual
        Jacobian column exactly minus that one's, at every x and with either
        correspondence (the pairing's derivative is linear in the column, in
        IEEE arithmetic, which negates exactly). It is given the place of
        that parameter among ``active`` when that one is active too. Other
        rigs: every parameter its own place.
        """
        active = np.asarray(active)
        own = np.arange(len(active), dtype=np.int64)
        if not self.linear:
            return own
        partner = self.constant("negated columns", self._negated_parameters)[active]
        place = np.full(self.rig.n_params, -1, dtype=np.int64)
        place[active] = own
        paired = (partner != active) & (place[partner] >= 0)
        return np.where(paired, place[partner], own)

    def _negated_parameters(self):
        """(d,) int64: each parameter, or the one just before it when its curve motion is exactly minus that one's."""
        basis = self._basis
        found = np.arange(basis.shape[2], dtype=np.int64)
        for p in range(1, len(found)):
            if found[p - 1] == p - 1 and np.array_equal(basis[:, :, p], -basis[:, :, p - 1]):
                found[p] = p - 1
        return found

    def residuals(self, x, active=None):
        """Per-point residuals (N, 3) and, for ``active`` parameters, their Jacobian (N, 3, a).

        Reference rows are p_i - t_i(x) with this problem's correspondence,
        constraint rows the offset of each constraint point from where it
        was (eq. 3).
        """
        jac = None if active is None else self._active_jacobian(x, active)
        return self._residuals_at(self.curve_points(x), jac)

    def start_residuals(self, x, active):
        """:meth:`residuals` ``(x, active)``, remembered: where a solve starts (the arrays must not be modified).

        The stages of one pose start several solves from the same x (the
        staged artist prior solves at each price from the search's start),
        and the residuals do not depend on the prices or weights, only on x,
        the active parameters and the constraint targets (the key), so they
        are evaluated once. The last few starts are kept.
        """
        key = (np.asarray(x).tobytes(), np.asarray(active).tobytes())
        return self._remembered("_starts", key, lambda: self.residuals(x, active))

    def _remembered(self, store, key, compute):
        """``compute()``, kept under ``key`` in this problem's ``store``: the last few (_STARTS_KEPT) stay."""
        kept = self.__dict__.setdefault(store, {})
        found = kept.get(key)
        if found is None:
            if len(kept) >= _STARTS_KEPT:
                kept.clear()
            found = kept[key] = compute()
        return found

    def _residuals_at(self, points, jac):
        if self.correspondence == "fixed":
            return points - np.vstack([self.fixed, self.constraint_targets]), jac
        residual = np.empty_like(points)
        d_residual = np.empty((len(points), 3, 0)) if jac is None else np.empty_like(jac)
        work = np.empty((len(points), _kernels.WORK_COLUMNS))
        self.kernels.curve_residuals(points, d_residual if jac is None else jac, *self._pairing_args,
                                     (residual, d_residual, work))
        return residual, (None if jac is None else d_residual)

    def evaluate(self, x):
        """Per-point residuals (N, 3) at x without their Jacobian, and what :meth:`jacobian_from` needs for it.

        ``residuals(x, active)`` in two halves: an IRLS step is evaluated,
        and only a step that is taken and gone on from is differentiated.
        The residuals are those of :meth:`residuals`, and :meth:`jacobian_from`
        gives its Jacobian, to the last bit.
        """
        points = self.curve_points(x)
        if self.correspondence == "fixed":
            return self._residuals_at(points, None)[0], (x, None)
        residual, none = np.empty_like(points), np.empty((len(points), 3, 0))
        work = np.empty((len(points), _kernels.WORK_COLUMNS))
        self.kernels.curve_residuals(points, none, *self._pairing_args, (residual, none, work))
        return residual, (x, (points, work))

    def jacobian_from(self, state, active) -> np.ndarray:
        """(N, 3, a) the Jacobian over ``active`` parameters of the residuals :meth:`evaluate` gave with ``state``."""
        x, pairing = state
        jac = self._active_jacobian(x, active)
        if pairing is None:
            return jac
        points, work = pairing
        d_residual = np.empty_like(jac)
        # The compiled Jacobian reads what the compiled pass left in ``work``; the problem's one set does both.
        self.kernels.curve_jacobian(points, jac, *self._pairing_args, (work, d_residual))
        return d_residual

    @property
    def n_points(self) -> int:
        """N: reference then constraint points, the rows of every residual."""
        return len(self.weights)

    def energy(self, x, weights=None) -> float:
        """Eq. 2 + eq. 3 (world units) with this problem's correspondence; ``weights`` (N,): its own by default."""
        residual, _ = self.residuals(x)
        return float((self.weights if weights is None else weights) @ _norms(residual))

    def energies(self, poses, weights=None) -> np.ndarray:
        """Eq. 2 + eq. 3 for a batch of poses (m, d) -> (m,), vectorised for linear rigs."""
        return self.curve_energies(poses, weights).sum(axis=1)

    def curve_energies(self, poses, weights=None) -> np.ndarray:
        """Energy per curve for a batch of poses: (m, K + C), references then constraints."""
        weights = self.weights if weights is None else weights
        poses = np.atleast_2d(poses)
        if not self.linear:
            distances = np.array([_norms(self.residuals(x)[0]) for x in poses])
            return self._group(distances * weights)
        points = self._linear_points(np.asarray(poses, dtype=np.float64)).reshape(len(poses), -1, 3)
        if self.correspondence == "fixed":
            distances = _norms(points - np.vstack([self.fixed, self.constraint_targets]))
        else:
            distances = self.kernels.curve_distances(points, *self._pairing_args)
        return self._group(distances * weights)

    def _group(self, per_point):
        """Sum (m, N) per-point energies into (m, K + C) per-curve energies."""
        return np.add.reduceat(per_point, self._layout.starts, axis=1)

    def cleanup_budgets(self, threshold) -> tuple[np.ndarray, np.ndarray]:
        """Per-reference energy budgets (K,) and which parameters move each reference (K, d)."""
        counts = np.array([part.stop - part.start for part in self._slices])
        budgets = threshold * np.maximum(self.reference_lengths, 1e-12) * counts
        reach = self.reference_reach()
        return budgets, reach > 1e-12 * self.scale

    def summary(self, x, weights=None) -> tuple[float, np.ndarray, float]:
        """Energy (with ``weights``, the problem's by default), target points (n, 3) and pixel error at x.

        From one evaluation, remembered (do not modify): the prior asks
        again about poses it has summarised; the last few are kept, by x
        and the weights, everything the answer depends on.
        """
        return self._summarised(x, weights)[0]

    def curve_misses(self, x) -> np.ndarray:
        """(K,) px: each reference curve's mean image distance of its points from their targets at x.

        From the same remembered evaluation as :meth:`summary` (whose pixel
        error is the mean over every point).
        """
        return self._summarised(x, None)[1]

    def _summarised(self, x, weights):
        weights = self.weights if weights is None else weights
        key = (np.asarray(x).tobytes(), weights.tobytes())
        return self._remembered("_summaries", key, lambda: self._summary(x, weights))

    def _summary(self, x, weights):
        """((energy, targets (n, 3), pixel error), per-curve misses (K,) px) at x."""
        points = self.curve_points(x)
        residual, _ = self._residuals_at(points, None)
        energy = float(weights @ _norms(residual))
        posed = points[: self.n_reference]
        targets = posed - residual[: self.n_reference]
        misses = _norms(self.model.project(posed)[0] - self.model.project(targets)[0])
        # Each curve's mean as ndarray.mean forms it (its sum over the count), without mean's per-call overhead.
        per_curve = np.array([misses[part].sum() for part in self._slices]) / self._layout.reference_sizes
        return (energy, targets, float(misses.mean())), per_curve


#: How many solve starts :meth:`PoseProblem.start_residuals` (and summaries, :meth:`PoseProblem.summary`) keeps.
_STARTS_KEPT = 8

class _Layout:
    """What a :class:`PoseProblem` needs that does not depend on the target strokes.

    The vertices under the curves, their barycentric matrix and (linear
    rigs) the curve points' basis, the camera model, where the curves are
    at the start pose and their lengths in the world and in the image, and,
    asked for lazily, how far each parameter reaches the curves.
    """

    def __init__(self, rig, camera, references, constraints, x_start):
        curves = (*references, *constraints)
        self.vertex_ids = np.unique(np.concatenate([c.vertex_ids for c in curves]))
        self.stacked = np.vstack([_curve_matrix(c, self.vertex_ids) for c in curves])  # (N, k)
        self.sizes = [len(c) for c in curves]
        #: Where each curve's points start (K + C,), for per-curve sums.
        self.starts = np.cumsum([0] + self.sizes[:-1])
        bounds = np.cumsum([0] + self.sizes[: len(references)])
        self.slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.n_reference = int(bounds[-1])
        #: (K,) float: each reference curve's point count.
        self.reference_sizes = np.diff(bounds).astype(np.float64)
        self.linear = bool(rig.is_linear)
        self.rig, self.references = rig, references
        if self.linear:
            base, basis = rig.subset_basis(self.vertex_ids)
            # Each point blends three vertices: gather them rather than multiply by the (N, k)
            # matrix, whose BLAS call costs milliseconds on a busy machine once N and k pass ~100.
            local = np.vstack([np.searchsorted(self.vertex_ids, c.corners) for c in curves])      # (N, 3)
            weights = np.vstack([c.barycentric for c in curves])                                    # (N, 3)
            self.base = np.einsum("nj,njc->nc", weights, base[local])                               # (N, 3)
            self.basis = np.einsum("nj,njcd->ncd", weights, basis[local])                           # (N, 3, d)
            self.flat_basis = self.basis.reshape(-1, rig.n_params)
            # The same numbers laid out for _kernels.linear_points: P0 flat, A^T by parameter.
            self.flat_base, self.by_parameter = self.base.ravel(), np.ascontiguousarray(self.flat_basis.T)
            # The kernel posing evaluates with, so the start's residuals are those of curve_points(x_start).
            start = np.asarray(x_start, dtype=np.float64)[None]
            if start.shape != (1, rig.n_params):
                raise InputError(f"x_start must be ({rig.n_params},) parameters, got shape {start.shape[1:]}")
            start_points = _kernels.current().linear_points(self.flat_base, self.by_parameter, start).reshape(-1, 3)
        else:
            start_points = self.stacked @ rig._deform(np.asarray(x_start, dtype=np.float64), self.vertex_ids)
        self.model = CameraModel(camera)
        self.reference_start = start_points[: self.n_reference]
        self.constraint_targets = start_points[self.n_reference:]
        self.pixels, _, depth = self.model.project(self.reference_start)
        if (depth <= 0).any():
            raise InputError("the reference curve is behind the camera: pose with the camera that drew it")
        self.reference_lengths = np.array([_norms(np.diff(self.reference_start[part], axis=0)).sum()
                                           for part in self.slices])
        self.image_lengths = [float(np.linalg.norm(np.diff(self.pixels[part], axis=0), axis=1).sum())
                              for part in self.slices]
        self.scale = max(float(self.reference_lengths.sum()), 1e-12)
        self._reach = self._reference_reach = None
        #: What callers computed once from this layout (:meth:`PoseProblem.constant`).
        self.memo = {}

    @classmethod
    def of(cls, rig, camera, references, constraints, x_start, cache=None):
        """The layout, from ``cache`` (a :class:`.cache.PoseCache`) when given and it has one of the same objects."""
        start = np.asarray(x_start, dtype=np.float64)
        if cache is None:
            return cls(rig, camera, references, constraints, start)
        objects = (rig, camera, *references, None, *constraints)
        return cache.get("layout", objects, (start,), lambda: cls(rig, camera, references, constraints, start))

    def reach(self):
        """(d,) rig.influence of every curve vertex."""
        if self._reach is None:
            self._reach = self.rig.influence(self.vertex_ids)
        return self._reach

    def reference_reach(self):
        """(K, d) rig.influence of each reference curve's vertices."""
        if self._reference_reach is None:
            if len(self.references) == 1 and len(self.sizes) == 1:
                self._reference_reach = self.reach()[None]     # the only curve: its vertices are all there are
            else:
                self._reference_reach = np.stack([self.rig.influence(c.vertex_ids) for c in self.references])
        return self._reference_reach


def _oriented(target, reference_pixels):
    """The validated target stroke (a float64 copy), reversed when §3.1's rule says so.

    As :func:`~sketchrig_nb.curves.orient_like`, but the reference's pixels are the layout's own
    projection, and the strokes are checked together (``as_strokes``) before.
    """
    return target[::-1].copy() if _reversed_rule(target, reference_pixels) else target


def _pack_targets(target_curves, slices):
    """The target curves as the flat arrays :func:`sketchrig_nb.posing._kernels.curve_residuals` takes.

    Returns curve bounds (K+1,), knot bounds (K+1,), knots (M,), knot
    pixels (M, 2) and tangents (M, 2) (each curve's padded with a zero row,
    so they share the knots' bounds).
    """
    curve_bounds = np.array([0] + [part.stop for part in slices], dtype=np.int64)
    knot_bounds = np.cumsum([0] + [len(t.s) for t in target_curves], dtype=np.int64)
    if len(target_curves) == 1:
        return (curve_bounds, knot_bounds, *target_curves[0].kernel_args)
    knots, pixels, tangents = (np.concatenate(arrays) for arrays in zip(*(t.kernel_args for t in target_curves)))
    return curve_bounds, knot_bounds, knots, pixels, tangents


def _curve_matrix(curve, vertex_ids):
    """(n, k) barycentric matrix of a curve onto the shared vertex subset."""
    n, k = len(curve), len(vertex_ids)
    flat = np.arange(n)[:, None] * k + np.searchsorted(vertex_ids, curve.corners)
    return np.bincount(flat.ravel(), weights=curve.barycentric.ravel(), minlength=n * k).reshape(n, k)
