"""Sketch-based deformers and the rig they form (paper §3.2.4, eq. 7).

A :class:`~sketchrig_nb.rigs.deformer.SketchDeformer` is one articulation dimension α: the vertices of a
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

import numpy as np

from .._validation import InputError, InputTypeError, as_faces, as_points
from ..normals import folded_faces
from .base import Rig
from .constraints import MeshConstraint, SphereConstraint
from .deformer import SketchDeformer
from .registry import register_rig

__all__ = ["SketchDeformer", "SketchRig", "SphereConstraint", "MeshConstraint"]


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

    def morph_targets(self) -> np.ndarray:
        """Each deformer's full stroke as a blend-shape delta (d, V, 3), world units: D_k(α = 1).

        A morph target moves each vertex along the straight line from rest to
        this place; :meth:`linear_gap` says how far that is from the deformer
        at the α in between.
        """
        deltas = np.zeros((self.n_params, self.n_vertices, 3))
        for k, deformer in enumerate(self._deformers):
            deltas[k, deformer.vertex_ids] = deformer.displacement(1.0)
        return deltas

    def linear_gap(self, samples: int = 9) -> np.ndarray:
        """Per deformer, the largest distance (d,) world units between D_k(α) and α·D_k(1) over α in [0, 1].

        Zero for a linear deformer; a rotating one (or one following a
        sphere) moves its vertices on arcs, which a morph target cuts as chords.
        """
        alphas = np.linspace(0.0, 1.0, samples)[1:-1]
        gaps = np.zeros(self.n_params)
        for k, deformer in enumerate(self._deformers):
            if deformer.is_linear:
                continue
            full = deformer.displacement(1.0)
            gaps[k] = max(float(np.linalg.norm(deformer.displacement(a) - a * full, axis=1).max(initial=0.0))
                          for a in alphas)
        return gaps

    def folds(self, key, alpha: float | None = None) -> np.ndarray:
        """Triangles (k,) int64 that one deformer alone, at ``alpha``, folds over (:func:`.normals.folded_faces`).

        A deformer folds the surface where it moves its specific region
        across the gap between its lassos by more than the gap is wide: the
        skin between is squeezed past nothing. No shape of weight falloff
        avoids it (w must fall by 1 across the gap, so somewhere its slope
        times the motion reaches 1); a wider general lasso or a shorter
        target does. ``alpha`` is the deformer's upper bound by default.
        """
        k = self.index(key)
        deformer = self._deformers[k]
        x = np.zeros(self.n_params)
        x[k] = deformer.bounds[1] if alpha is None else float(alpha)
        inside = np.zeros(self.n_vertices, dtype=bool)
        inside[deformer.vertex_ids] = True
        near = np.flatnonzero(inside[self.faces].any(axis=1))
        return near[folded_faces(self.rest_vertices, self.deform(x), self.faces[near])]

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
