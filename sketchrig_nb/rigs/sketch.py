"""Sketch-based deformers and the rig they form (paper §3.2.4, eq. 7).

A :class:`SketchDeformer` is one articulation dimension α: the vertices of a
region (weights of eq. 4) follow the curve interpolated from a reference to
a target curve (§3.2.3). A :class:`SketchRig` is a list of them over one mesh
and implements the :class:`~sketchrig_nb.rigs.base.Rig` protocol, so
:func:`sketchrig_nb.posing.pose` drives it like any other rig.

Combination. Each deformer is built on the rest mesh and gives a
displacement from it; the rig adds them::

    deform(x) = rest + Σ_k D_k(x_k)

so the result does not depend on the order of the deformers, a deformer at
α = 0 contributes exactly nothing, and a vertex outside every region never
moves. (The paper does not say how it combined deformers; summing is the
natural choice for non-hierarchical face motions and is what blend shapes do.)
"""
from __future__ import annotations

import copy

import numpy as np

from .._validation import InputError, InputTypeError, as_bounds, as_camera, as_faces, as_points, as_vector
from ..camera import Camera
from ..curves import closest_parameters
from ..interpolation import AUTO_THRESHOLD_PX, METHODS, CurveInterpolation, choose_method
from ..io import register_rig
from .base import Rig
from .constraints import CONSTRAINT_KINDS, MeshConstraint, SphereConstraint, as_constraint

__all__ = ["SketchDeformer", "SketchRig", "SphereConstraint", "MeshConstraint"]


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
        Articulation weights of eq. 4 (a :class:`~sketchrig_nb.articulation.Regions`
        or its ``weights``); only vertices with weight > 0 are stored and moved.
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


# ---------------------------------------------------------------------- rig
@register_rig("sketch")
class SketchRig(Rig):
    """A rig of sketched deformers over one mesh; parameter k is deformer k's α.

    Parameters
    ----------
    rest_vertices : (V, 3) float
        The rest mesh, world units.
    faces : (f, 3) int
        Triangles.
    deformers : sequence of SketchDeformer
        Built on this rest mesh.
    names : sequence of str, optional
        New names for the deformers (their own names by default).

    Notes
    -----
    Displacements are added (see the module docstring). Subset evaluation,
    the path posing uses, touches only the requested vertices: for each
    request the rig finds, once, which requested vertices each deformer
    holds and caches that plan, so repeated evaluations over the same curve
    vertices skip every deformer that cannot move them.
    """

    _PLAN_CACHE = 16

    def __init__(self, rest_vertices, faces, deformers=(), names=None):
        self.rest_vertices = as_points(rest_vertices, "rest_vertices", min_count=3)
        self.faces = as_faces(faces, len(self.rest_vertices))
        self.rest_vertices.setflags(write=False)
        self.faces.setflags(write=False)
        self._deformers: list[SketchDeformer] = []
        self._plans: dict = {}
        deformers = list(deformers)
        if names is not None:
            names = [str(n) for n in names]
            if len(names) != len(deformers):
                raise InputError(f"need one name per deformer: {len(deformers)} deformers, got {len(names)} names")
            deformers = [d.renamed(n) for d, n in zip(deformers, names)]
        for deformer in deformers:
            self.add(deformer)

    # ---------------------------------------------------------- protocol
    @property
    def deformers(self) -> tuple:
        return tuple(self._deformers)

    @property
    def names(self) -> tuple:
        return tuple(d.name for d in self._deformers)

    @property
    def bounds(self) -> np.ndarray:
        bounds = np.array([d.bounds for d in self._deformers]).reshape(-1, 2)
        bounds.setflags(write=False)  # read-only like every rig's arrays: edit the deformers instead
        return bounds

    @property
    def rest(self) -> np.ndarray:
        bounds = self.bounds
        rest = np.clip(np.zeros(len(bounds)), bounds[:, 0], bounds[:, 1])
        rest.setflags(write=False)
        return rest

    @property
    def is_linear(self) -> bool:
        return all(d.is_linear for d in self._deformers)

    # ----------------------------------------------------------- editing
    def _check_new(self, deformer, name):
        if not isinstance(deformer, SketchDeformer):
            raise InputTypeError(f"expected a SketchDeformer, got {type(deformer).__name__}")
        if deformer.vertex_count != self.n_vertices or not np.array_equal(
                deformer.rest_points, self.rest_vertices[deformer.vertex_ids]):
            raise InputError("this deformer was built on another mesh (or another rest pose): build it on "
                             "this rig's rest_vertices")
        if name in self.names:
            raise InputError(f"a deformer named {name!r} already exists: give the new one another name")

    def add(self, deformer: SketchDeformer, name: str | None = None) -> int:
        """Append a deformer (optionally renamed); returns its parameter index."""
        name = deformer.name if name is None else str(name)
        self._check_new(deformer, name)
        self._deformers.append(deformer if name == deformer.name else deformer.renamed(name))
        self._plans.clear()
        return len(self._deformers) - 1

    def index(self, key) -> int:
        """Parameter index of a deformer given by index or name."""
        if isinstance(key, str):
            if key not in self.names:
                raise InputError(f"no deformer named {key!r}; this rig has {list(self.names)}")
            return self.names.index(key)
        if isinstance(key, (int, np.integer)) and -len(self._deformers) <= key < len(self._deformers):
            return int(key) % len(self._deformers)
        raise InputError(f"no deformer {key!r}: give a name or an index in 0..{len(self._deformers) - 1}")

    def remove(self, key) -> SketchDeformer:
        """Remove a deformer by index or name and return it."""
        deformer = self._deformers.pop(self.index(key))
        self._plans.clear()
        return deformer

    def rename(self, key, name: str) -> None:
        """Give a deformer (by index or name) a new, unique name."""
        index, name = self.index(key), str(name)
        if name in self.names and self.names.index(name) != index:
            raise InputError(f"a deformer named {name!r} already exists: choose another name")
        self._deformers[index] = self._deformers[index].renamed(name)

    def weights(self) -> list:
        """Each deformer's (V,) weights, for :func:`sketchrig_nb.render.region_colors`."""
        return [d.full_weights() for d in self._deformers]

    # -------------------------------------------------------- evaluation
    def _plan(self, vertex_ids):
        """For a request, [(k, positions in the request, deformer k's gathered constants)], cached."""
        key = vertex_ids.tobytes()
        plan = self._plans.get(key)
        if plan is None:
            plan = []
            for k, deformer in enumerate(self._deformers):
                positions, local = deformer.local_indices(vertex_ids)
                if positions.size:
                    plan.append((k, positions, deformer.gather(local)))
            if len(self._plans) >= self._PLAN_CACHE:
                self._plans.pop(next(iter(self._plans)))
            self._plans[key] = plan
        return plan

    def _deform(self, x, vertex_ids):
        if vertex_ids is None:
            result = self.rest_vertices.copy()
            for alpha, deformer in zip(x, self._deformers):
                if alpha != 0.0:
                    result[deformer.vertex_ids] += deformer.displacement(alpha)
            return result
        result = self.rest_vertices[vertex_ids]
        for k, positions, local in self._plan(vertex_ids):
            if x[k] != 0.0:
                result[positions] += self._deformers[k].displacement(x[k], local)
        return result

    def jacobian(self, x, vertex_ids) -> np.ndarray:
        """d(vertices)/dx (k, 3, d): exact for linear deformers, else central differences per deformer.

        Deformer k's displacement depends on x_k alone, so each column costs
        two evaluations of one deformer over the requested vertices it holds.
        """
        x = self.check_x(x)
        ids = self.check_vertex_ids(vertex_ids)
        result = np.zeros((len(ids), 3, self.n_params))
        for k, positions, local in self._plan(ids):
            deformer = self._deformers[k]
            if deformer.is_linear:
                result[positions, :, k] = local.rate
                continue
            lo, hi = deformer.bounds
            step = 1e-5 * (hi - lo if hi > lo else 1.0)
            up, down = deformer.displacement(x[k] + step, local), deformer.displacement(x[k] - step, local)
            result[positions, :, k] = (up - down) / (2 * step)
        return result

    def subset_basis(self, vertex_ids):
        if not self.is_linear:
            raise NotImplementedError("this SketchRig has rotation or constrained deformers, so it is not linear")
        ids = self.check_vertex_ids(vertex_ids)
        return self.rest_vertices[ids].copy(), self.jacobian(self.rest, ids)

    def influence(self, vertex_ids) -> np.ndarray:
        ids = self.check_vertex_ids(vertex_ids)
        reach = np.zeros(self.n_params)
        for k, _, local in self._plan(ids):
            deformer = self._deformers[k]
            for alpha in deformer.bounds:
                moved = np.abs(deformer.displacement(alpha, local)).max(initial=0.0)
                reach[k] = max(reach[k], float(moved))
        return reach

    # ------------------------------------------------------------- files
    def to_state(self):
        """(meta, arrays) for :func:`sketchrig_nb.io.save_rig`."""
        meta = {"deformers": []}
        arrays = {"rest_vertices": self.rest_vertices, "faces": self.faces}
        for k, deformer in enumerate(self._deformers):
            deformer_meta, deformer_arrays = deformer.to_state(f"d{k}_")
            meta["deformers"].append(deformer_meta)
            arrays.update(deformer_arrays)
        meta["names"] = list(self.names)
        return meta, arrays

    @classmethod
    def from_state(cls, meta, arrays):
        rest = arrays["rest_vertices"]
        deformers = [SketchDeformer.from_state(m, arrays, f"d{k}_", rest) for k, m in enumerate(meta["deformers"])]
        return cls(rest, arrays["faces"], deformers)

    def __repr__(self):
        return f"SketchRig({self.n_params} deformers, {self.n_vertices} vertices, {len(self.faces)} faces)"
