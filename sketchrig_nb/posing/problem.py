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

from ..curves import orient_like
from ..surface import SurfaceCurve
from . import _kernels
from .correspondence import CameraModel, TargetCurve, _norms, fixed_targets

__all__ = ["PoseProblem"]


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
    """

    def __init__(self, rig, camera, references, target_strokes, constraints, x_start, correspondence="reproject",
                 constraint_weight=1.0):
        if isinstance(references, SurfaceCurve):
            references, target_strokes = (references,), (target_strokes,)
        self.rig, self.camera = rig, camera
        self.references, self.constraints = tuple(references), tuple(constraints)
        self.correspondence = correspondence
        curves = (*self.references, *self.constraints)
        self.vertex_ids = np.unique(np.concatenate([c.vertex_ids for c in curves]))
        self._stacked = np.vstack([_curve_matrix(c, self.vertex_ids) for c in curves])  # (N, k)
        self._sizes = [len(c) for c in curves]
        bounds = np.cumsum([0] + self._sizes[: len(self.references)])
        self._slices = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.n_reference = int(bounds[-1])
        self.linear = bool(rig.is_linear)
        if self.linear:
            base, basis = rig.subset_basis(self.vertex_ids)
            k, d = len(self.vertex_ids), rig.n_params
            self._base = self._stacked @ base                                              # (N, 3)
            self._basis = (self._stacked @ basis.reshape(k, 3 * d)).reshape(-1, 3, d)       # (N, 3, d)
            self._flat_basis = self._basis.reshape(-1, d)
        self.model = CameraModel(camera)
        start_points = self.curve_points(x_start)
        self.reference_start = start_points[: self.n_reference]
        self.constraint_targets = start_points[self.n_reference:]
        pixels, _, depth = self.model.project(self.reference_start)
        if (depth <= 0).any():
            raise ValueError("the reference curve is behind the camera: pose with the camera that drew it")
        self.target_curves = [TargetCurve(orient_like(stroke, pixels[part]))
                              for stroke, part in zip(target_strokes, self._slices)]
        self._pairing_args = (*self.model.kernel_args, *_pack_targets(self.target_curves, self._slices),
                              np.ascontiguousarray(self.constraint_targets))
        if correspondence == "fixed":
            self.fixed = np.vstack([fixed_targets(self.model, target, self.reference_start[part])
                                    for target, part in zip(self.target_curves, self._slices)])
        #: Length of each reference curve at the start pose (world units).
        self.reference_lengths = np.array([_norms(np.diff(self.reference_start[part], axis=0)).sum()
                                           for part in self._slices])
        self.scale = max(float(self.reference_lengths.sum()), 1e-12)
        self.weights = np.concatenate(
            [np.ones(self.n_reference), np.full(len(start_points) - self.n_reference, float(constraint_weight))])
        #: True when the residual is affine in x, so one quadratic model is exact.
        self.affine = self.linear and correspondence == "fixed"
        self._reach = None

    @property
    def reach(self) -> np.ndarray:
        """(d,) how far each parameter can move any curve vertex over its range (rig.influence)."""
        if self._reach is None:
            self._reach = self.rig.influence(self.vertex_ids)
        return self._reach

    def curve_points(self, x) -> np.ndarray:
        """Reference then constraint points (N, 3) at pose x."""
        if self.linear:
            return self._base + (self._flat_basis @ x).reshape(-1, 3)
        return self._stacked @ self.rig._deform(np.asarray(x, dtype=np.float64), self.vertex_ids)

    def curve_jacobian(self, x) -> np.ndarray:
        """d(curve points)/dx: (N, 3, d)."""
        if self.linear:
            return self._basis
        return np.einsum("nk,kcd->ncd", self._stacked, self.rig.jacobian(x, self.vertex_ids))

    def _active_jacobian(self, x, active):
        """d(curve points)/dx over the active parameters (N, 3, a); cached for linear rigs."""
        if not self.linear:
            return self.curve_jacobian(x)[:, :, active]
        key = active.tobytes()
        if getattr(self, "_jacobian_key", None) != key:
            self._jacobian_key, self._jacobian = key, np.ascontiguousarray(self._basis[:, :, active])
        return self._jacobian

    def residuals(self, x, active=None):
        """Per-point residuals (N, 3) and, for ``active`` parameters, their Jacobian (N, 3, a).

        Reference rows are p_i - t_i(x) with this problem's correspondence,
        constraint rows the offset of each constraint point from where it
        was (eq. 3).
        """
        jac = None if active is None else self._active_jacobian(x, active)
        return self._residuals_at(self.curve_points(x), jac)

    def _residuals_at(self, points, jac):
        if self.correspondence == "fixed":
            return points - np.vstack([self.fixed, self.constraint_targets]), jac
        residual = np.empty_like(points)
        d_residual = np.empty((len(points), 3, 0)) if jac is None else np.empty_like(jac)
        _kernels.curve_residuals(points, d_residual if jac is None else jac, *self._pairing_args,
                                 residual, d_residual, np.empty((len(points), _kernels.WORK_COLUMNS)))
        return residual, (None if jac is None else d_residual)

    def energy(self, x) -> float:
        """Eq. 2 + eq. 3 (world units), with this problem's correspondence."""
        residual, _ = self.residuals(x)
        return float(self.weights @ _norms(residual))

    def energies(self, poses) -> np.ndarray:
        """Eq. 2 + eq. 3 for a batch of poses (m, d) -> (m,), vectorised for linear rigs."""
        return self.curve_energies(poses).sum(axis=1)

    def curve_energies(self, poses) -> np.ndarray:
        """Energy per curve for a batch of poses: (m, K + C), references then constraints."""
        poses = np.atleast_2d(poses)
        if not self.linear:
            distances = np.array([_norms(self.residuals(x)[0]) for x in poses])
            return self._group(distances * self.weights)
        points = self._base[None] + (poses @ self._flat_basis.T).reshape(len(poses), -1, 3)   # (m, N, 3)
        if self.correspondence == "fixed":
            distances = _norms(points - np.vstack([self.fixed, self.constraint_targets]))
        else:
            distances = _kernels.curve_distances(points, *self._pairing_args)
        return self._group(distances * self.weights)

    def _group(self, per_point):
        """Sum (m, N) per-point energies into (m, K + C) per-curve energies."""
        return np.add.reduceat(per_point, np.cumsum([0] + self._sizes[:-1]), axis=1)

    def cleanup_budgets(self, threshold) -> tuple[np.ndarray, np.ndarray]:
        """Per-reference energy budgets (K,) and which parameters move each reference (K, d)."""
        counts = np.array([part.stop - part.start for part in self._slices])
        budgets = threshold * np.maximum(self.reference_lengths, 1e-12) * counts
        if len(self.references) == 1 and not self.constraints:
            reach = self.reach[None]                  # the only curve: its vertices are all there are
        else:
            reach = np.stack([self.rig.influence(c.vertex_ids) for c in self.references])
        return budgets, reach > 1e-12 * self.scale

    def _pixel_distance(self, posed, targets):
        return float(_norms(self.model.project(posed)[0] - self.model.project(targets)[0]).mean())

    def summary(self, x) -> tuple[float, np.ndarray, float]:
        """Energy, target points (n, 3) and pixel error at x, from one evaluation."""
        points = self.curve_points(x)
        residual, _ = self._residuals_at(points, None)
        energy = float(self.weights @ _norms(residual))
        posed = points[: self.n_reference]
        targets = posed - residual[: self.n_reference]
        return energy, targets, self._pixel_distance(posed, targets)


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
