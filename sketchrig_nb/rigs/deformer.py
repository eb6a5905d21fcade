"""One sketch-based deformer (paper §3.2): a region that follows a curve interpolated from a reference to a target.

The vertices of a region (weights of eq. 4) follow the curve interpolated
from a reference to a target curve (§3.2.3); its parameter α is one
dimension of a :class:`~sketchrig_nb.rigs.sketch.SketchRig`.
"""
from __future__ import annotations

import copy

import numpy as np

from .._validation import InputError, as_bounds, as_points, as_vector
from ..camera import Camera, as_camera
from ..curves import closest_parameters
from ..interpolation import AUTO_THRESHOLD_PX, METHODS, CurveInterpolation, choose_method
from .constraints import CONSTRAINT_KINDS, as_constraint

__all__ = ["SketchDeformer"]


# ----------------------------------------------------------------- deformer
def _segment_coordinates(pixels, reference_pixels):
    """Segment index k and fraction u (§3.2.4) of each pixel's closest point on a 2D polyline.

    The closest point is found by :func:`curves.closest_parameters` as a
    normalised 2D arc length l_i, then located on its segment.
    """
    parameters, _ = closest_parameters(pixels, reference_pixels)
    lengths = np.linalg.norm(np.diff(reference_pixels, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
    s = parameters * cumulative[-1]
    k = np.clip(np.searchsorted(cumulative, s, side="right") - 1, 0, len(lengths) - 1)
    u = np.divide(s - cumulative[k], lengths[k], out=np.zeros_like(s), where=lengths[k] > 0)
    return parameters, k.astype(np.int64), np.clip(u, 0.0, 1.0)


class _Gathered:
    """A deformer's per-vertex constants for some of its vertices (see SketchDeformer.gather)."""

    __slots__ = ("count", "rest", "weights", "segment", "next", "fraction", "offsets", "delta", "rate", "state",
                 "skew", "skew2")

    def __init__(self, deformer, local):
        self.rest = deformer.rest_points[local]
        self.count = len(self.rest)
        self.weights = deformer.weights[local][:, None]
        self.segment = deformer.segment[local]
        self.fraction = deformer.fraction[local]
        self.offsets = deformer.offsets[local]
        self.delta = deformer.deltas[local]
        self.rate = self.weights * self.delta
        self.next = self.segment + 1
        # Each vertex's segment axis as K and K² of Rodrigues' formula.
        self.skew = deformer.interpolation._skew[self.segment]
        self.skew2 = deformer.interpolation._skew2[self.segment]
        self.state = None if deformer.constraint is None else deformer._constraint_state[local]


class SketchDeformer:
    """One sketched deformation, one articulation dimension α (paper §3.2).

    Parameters
    ----------
    rest_vertices : (V, 3) float
        The rest mesh the deformer is built on, world units.
    weights : Regions or (V,) float
        Articulation weights in [0, 1] (a :class:`~sketchrig_nb.articulation.Regions`
        or its ``weights``: eq. 4, or by default its smooth falloff,
        :mod:`sketchrig_nb.weights`); only vertices with weight > 0 are stored and moved.
    reference, target : (n, 3) float
        The reference curve C_r and the target curve C_t in 3D, in
        corresponding order (see :func:`~sketchrig_nb.articulation.target_curve`).
    camera : Camera
        The view in which vertices are projected onto the reference curve
        (§3.2.4) and the endpoint rule is measured; the regions' camera.
    interpolation : {"auto", "linear", "rotation"}
        §3.2.3; ``"auto"`` is linear when both endpoint pairs are within
        ``threshold_px`` pixels, else rotation.
    sphere : (center (3,), radius) or SphereConstraint, optional
        Keep moved vertices at their rest distance from this sphere (Figure 7).
    constraint : MeshConstraint or similar, optional
        Any other surface to keep the distance from (give this or ``sphere``).
    name : str
    bounds : (2,) float
        Range of α; [0, 1] by default (α = 1 reaches the target).
    threshold_px : float
        Endpoint distance of the automatic choice, pixels.
    anchor : {"auto", "start", "end"}
        Which end of the curves the rotation chain of eq. 7 starts from.
        Vertices by that end get no rotation and the end itself slides
        linearly, so it should be the end that stays put (a trunk's base).
        ``"auto"`` takes the end whose reference and target points are
        closer in 3D; the curves are stored starting from that end.

    Raises
    ------
    ValueError, TypeError
        On bad input, with a sentence saying what to do.
    """

    def __init__(self, rest_vertices, weights, reference, target, camera, *, interpolation="auto",
                 sphere=None, constraint=None, name="deformer", bounds=(0.0, 1.0),
                 threshold_px=AUTO_THRESHOLD_PX, anchor="auto", _coordinates=None):
        rest_vertices = as_points(rest_vertices, "rest_vertices", min_count=3)
        camera = as_camera(camera)
        if interpolation not in METHODS:
            raise InputError(f"interpolation must be one of {METHODS}, got {interpolation!r}")
        weights = getattr(weights, "weights", weights)
        weights = as_vector(weights, len(rest_vertices), "weights (one per mesh vertex)")
        if weights.min() < 0 or weights.max() > 1:
            raise InputError(f"weights must lie in [0, 1], got {weights.min():.3g}..{weights.max():.3g}")
        ids = np.flatnonzero(weights > 0)
        if ids.size == 0:
            raise InputError("every weight is 0, so the deformer would move nothing: select a region first")
        reference = as_points(reference, "reference", min_count=2)
        target = as_points(target, "target", min_count=2)
        if reference.shape != target.shape:
            raise InputError(f"reference and target need the same number of points, got {len(reference)} "
                             f"and {len(target)}: build the target with articulation.target_curve")
        if np.shape(bounds) != (2,):
            raise InputError(f"bounds must be (lo, hi), the range of α, got {bounds!r}")
        lo, hi = as_bounds([bounds], 1, "bounds")[0]
        reference_px, depth = camera.project(reference)
        if np.any(depth <= camera.near):
            raise InputError("the reference curve is behind this camera: use the camera the regions were drawn in")
        target_px, _ = camera.project(target)
        method = interpolation
        if method == "auto":
            method = choose_method(reference_px, target_px, threshold_px)
        if anchor not in ("auto", "start", "end"):
            raise InputError(f"anchor must be 'auto', 'start' or 'end', got {anchor!r}")
        moves = np.linalg.norm(target[[0, -1]] - reference[[0, -1]], axis=1)
        if anchor == "end" or (anchor == "auto" and method == "rotation" and moves[1] < moves[0]):
            # The paper's chain starts at r_1: begin it from the end that stays put.
            reference, target, reference_px = reference[::-1].copy(), target[::-1].copy(), reference_px[::-1]
        self.constraint = as_constraint(sphere, constraint)
        self.interpolation = CurveInterpolation(reference, target, method)

        self.name = str(name)
        self.bounds = np.array([lo, hi])
        self.camera = camera
        self.requested_interpolation = interpolation
        self.threshold_px = float(threshold_px)
        self.vertex_count = len(rest_vertices)
        self.vertex_ids = ids
        self.weights = weights[ids]
        self.rest_points = rest_vertices[ids]
        self._prepare(reference_px, _coordinates)

    def _prepare(self, reference_px, coordinates):
        """Per-vertex constants of §3.2.4: l_i, segment k, fraction u, r(l_i), offsets."""
        if coordinates is None:
            pixels, _ = self.camera.project(self.rest_points)
            self.parameters, self.segment, self.fraction = _segment_coordinates(pixels, reference_px)
        else:
            self.parameters, self.segment, self.fraction = (np.asarray(c) for c in coordinates)
        reference = self.interpolation.reference
        edges = self.interpolation.edges
        self.reference_points = reference[self.segment] + self.fraction[:, None] * edges[self.segment]
        self.offsets = self.rest_points - self.reference_points
        self._constraint_state = None if self.constraint is None else self.constraint.prepare(self.rest_points)
        target = self.interpolation.target
        target_points = target[self.segment] + self.fraction[:, None] * np.diff(target, axis=0)[self.segment]
        # t(l_i) − r(l_i): a linear deformer moves each vertex by α times this.
        self.deltas = target_points - self.reference_points
        self._everything = None
        for array in (self.vertex_ids, self.weights, self.rest_points, self.parameters, self.segment,
                      self.fraction, self.reference_points, self.offsets, self.deltas, self.bounds):
            array.setflags(write=False)

    # ------------------------------------------------------------ queries
    @property
    def method(self) -> str:
        """The interpolation in use: ``"linear"`` or ``"rotation"``."""
        return self.interpolation.method

    @property
    def reference(self) -> np.ndarray:
        return self.interpolation.reference

    @property
    def target(self) -> np.ndarray:
        return self.interpolation.target

    @property
    def is_linear(self) -> bool:
        """True when displacements are exactly α times a fixed field (linear, no constraint)."""
        return self.method == "linear" and self.constraint is None

    def full_weights(self) -> np.ndarray:
        """(V,) weights over the whole mesh, 0 outside the region (for display)."""
        weights = np.zeros(self.vertex_count)
        weights[self.vertex_ids] = self.weights
        return weights

    def local_indices(self, vertex_ids):
        """Where mesh vertices fall in this deformer: (positions in ``vertex_ids``, local indices)."""
        vertex_ids = np.asarray(vertex_ids, dtype=np.int64)
        where = np.minimum(np.searchsorted(self.vertex_ids, vertex_ids), len(self.vertex_ids) - 1)
        inside = np.flatnonzero(self.vertex_ids[where] == vertex_ids)
        return inside, where[inside]

    # --------------------------------------------------------- deformation
    def gather(self, local=None) -> _Gathered:
        """The per-vertex constants of some of the region's vertices, gathered once.

        The rig keeps one per (request, deformer) so that repeated
        evaluations over the same vertices index nothing.
        """
        if local is None:
            if self._everything is None:
                self._everything = _Gathered(self, slice(None))
            return self._everything
        return _Gathered(self, np.asarray(local, dtype=np.int64))

    def displacement(self, alpha: float, local=None) -> np.ndarray:
        """Displacement from rest of the region's vertices at α (§3.2.4, eq. 7).

        Parameters
        ----------
        alpha : float
            The articulation parameter.
        local : (k,) int or _Gathered, optional
            Indices into :attr:`vertex_ids` (or their :meth:`gather`); all of
            the region when omitted.

        Returns
        -------
        (k, 3) float
            World units; exactly zero at α = 0.
        """
        part = local if isinstance(local, _Gathered) else self.gather(local)
        alpha = float(alpha)
        if alpha == 0.0:
            return np.zeros((part.count, 3))
        if self.is_linear:
            return alpha * part.rate
        moved = self._moved(alpha, part)
        if self.constraint is None:
            return part.weights * (moved - part.rest)
        moved = self.constraint.apply(part.state, moved)
        # Constrain the blended position too, so that partially weighted
        # vertices keep their distance as well (no eyelid sinks into the eye).
        blended = self.constraint.apply(part.state, part.rest + part.weights * (moved - part.rest))
        return blended - part.rest

    def _moved(self, alpha, part):
        """Positions before blending: translate to the target point, rotate about it (eq. 7)."""
        if self.method == "linear":
            # r_i + α (t_i − r_i) + (v_i − r_i): C(α) at l_i, plus the vertex's offset.
            return part.rest + alpha * part.delta
        curve, before, angles = self.interpolation.frames(alpha)
        k, u = part.segment, part.fraction
        start = curve[k]
        target_point = start + u[:, None] * (curve[part.next] - start)
        # φ_t = (∏_{j<k} α·φ_j) then u of α·φ_k, about the target point;
        # the partial turn by Rodrigues: w + sin·Kw + (1 − cos)·K²w.
        turned = np.einsum("kij,kj->ki", before[k], part.offsets)
        phi = u * angles[k]
        return (target_point + turned + np.sin(phi)[:, None] * np.einsum("kij,kj->ki", part.skew, turned)
                + (1.0 - np.cos(phi))[:, None] * np.einsum("kij,kj->ki", part.skew2, turned))

    def renamed(self, name: str) -> SketchDeformer:
        """A copy under another name (state arrays are shared; they are read-only)."""
        other = copy.copy(self)
        other.name = str(name)
        return other

    # --------------------------------------------------------------- files
    def to_state(self, prefix: str):
        meta = {
            "name": self.name, "bounds": self.bounds.tolist(), "camera": self.camera.to_dict(),
            "interpolation": self.method, "requested_interpolation": self.requested_interpolation,
            "threshold_px": self.threshold_px, "constraint": None,
        }
        arrays = {
            f"{prefix}ids": self.vertex_ids, f"{prefix}weights": self.weights,
            f"{prefix}reference": self.reference, f"{prefix}target": self.target,
            f"{prefix}parameters": self.parameters, f"{prefix}segment": self.segment,
            f"{prefix}fraction": self.fraction,
        }
        if self.constraint is not None:
            constraint_meta, constraint_arrays = self.constraint.to_state()
            meta["constraint"] = {"kind": self.constraint.kind, **constraint_meta}
            arrays.update({f"{prefix}constraint_{k}": v for k, v in constraint_arrays.items()})
        return meta, arrays

    @classmethod
    def from_state(cls, meta, arrays, prefix, rest_vertices) -> SketchDeformer:
        weights = np.zeros(len(rest_vertices))
        weights[arrays[f"{prefix}ids"]] = arrays[f"{prefix}weights"]
        constraint = None
        if meta["constraint"] is not None:
            kind = meta["constraint"]["kind"]
            if kind not in CONSTRAINT_KINDS:
                raise InputError(f"unknown constraint kind {kind!r}; known kinds are {sorted(CONSTRAINT_KINDS)}")
            tag = f"{prefix}constraint_"
            constraint = CONSTRAINT_KINDS[kind].from_state(
                meta["constraint"], {k[len(tag):]: v for k, v in arrays.items() if k.startswith(tag)})
        # The stored per-vertex coordinates are reused rather than recomputed
        # so that a loaded deformer is bit-for-bit the saved one.
        coordinates = tuple(arrays[f"{prefix}{k}"] for k in ("parameters", "segment", "fraction"))
        return cls(rest_vertices, weights, arrays[f"{prefix}reference"], arrays[f"{prefix}target"],
                   Camera.from_dict(meta["camera"]), interpolation=meta["interpolation"],
                   constraint=constraint, name=meta["name"], bounds=meta["bounds"],
                   threshold_px=meta["threshold_px"], anchor="start", _coordinates=coordinates)._restore(meta)

    def _restore(self, meta):
        self.requested_interpolation = meta["requested_interpolation"]
        return self

    def __repr__(self):
        extra = f", {self.constraint.kind} constraint" if self.constraint is not None else ""
        return (f"SketchDeformer({self.name!r}, {len(self.vertex_ids)} vertices, {self.method}, "
                f"{len(self.reference)}-point curves{extra})")
