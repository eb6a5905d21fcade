"""The articulation-space protocol every rig implements (paper §3: the space M^d)."""
from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from .._typing import ArrayLike, Params, Points, VertexIds
from .._validation import as_index_array, as_vector

__all__ = ["Rig"]


class Rig(ABC):
    """A d-dimensional articulation space over one triangle mesh.

    Subclasses provide ``names`` (d,), ``rest`` (d,), ``bounds`` (d, 2),
    ``faces`` (f, 3) int64, ``rest_vertices`` (V, 3) float64 and
    ``_deform(x, vertex_ids)``. Posing only ever calls ``deform`` with the few
    vertices under the curves, so subclasses make that path fast.
    """

    names: tuple
    rest: np.ndarray
    bounds: np.ndarray
    faces: np.ndarray
    rest_vertices: np.ndarray

    @property
    def n_params(self) -> int:
        """d, the number of articulation parameters."""
        return len(self.names)

    @property
    def n_vertices(self) -> int:
        return len(self.rest_vertices)

    #: True when ``deform`` is affine in x (blend shapes): posing then uses
    #: :meth:`subset_basis` and solves exactly.
    is_linear: bool = False

    def check_x(self, x: ArrayLike) -> Params:
        """Validate a parameter vector: (d,) finite floats."""
        return as_vector(x, self.n_params, "x (one value per rig parameter)")

    def check_vertex_ids(self, vertex_ids: ArrayLike) -> VertexIds:
        return as_index_array(vertex_ids, self.n_vertices, "vertex_ids")

    def deform(self, x: ArrayLike, vertex_ids: ArrayLike | None = None) -> Points:
        """Posed vertex positions.

        Parameters
        ----------
        x : (d,) float
            Articulation parameters.
        vertex_ids : (k,) int, optional
            Only these vertices are evaluated; all when omitted.

        Returns
        -------
        (V, 3) or (k, 3) float64, world units.
        """
        x = self.check_x(x)
        ids = None if vertex_ids is None else self.check_vertex_ids(vertex_ids)
        return self._deform(x, ids)

    @abstractmethod
    def _deform(self, x: np.ndarray, vertex_ids: np.ndarray | None) -> np.ndarray:
        """Validated-input core of :meth:`deform`."""

    def jacobian(self, x, vertex_ids) -> np.ndarray:
        """d(vertices)/dx at x for the given vertices: (k, 3, d).

        The default is central finite differences over the subset, step 1e-4 of
        each parameter's range; subclasses with analytic derivatives override it.
        """
        x = self.check_x(x)
        ids = self.check_vertex_ids(vertex_ids)
        span = np.maximum(self.bounds[:, 1] - self.bounds[:, 0], 1e-6)
        steps = 1e-4 * np.where(np.isfinite(span), span, 1.0)
        columns = []
        for k, step in enumerate(steps):
            up, down = x.copy(), x.copy()
            up[k] += step
            down[k] -= step
            columns.append((self._deform(up, ids) - self._deform(down, ids)) / (2 * step))
        return np.stack(columns, axis=-1)

    def subset_basis(self, vertex_ids):
        """For linear rigs: ``(base (k, 3), basis (k, 3, d))`` with deform = base + basis @ x."""
        raise NotImplementedError(f"{type(self).__name__} is not linear in its parameters")

    def influence(self, vertex_ids) -> np.ndarray:
        """How far each parameter can move the given vertices: (d,) world units.

        Used to restrict posing to the parameters that affect the curves
        (paper §6). The default probes each parameter at both bounds.
        """
        ids = self.check_vertex_ids(vertex_ids)
        base = self._deform(self.rest.copy(), ids)
        reach = np.zeros(self.n_params)
        for k in range(self.n_params):
            for value in self.bounds[k]:
                if not np.isfinite(value):
                    continue
                x = self.rest.copy()
                x[k] = value
                reach[k] = max(reach[k], float(np.abs(self._deform(x, ids) - base).max(initial=0.0)))
        return reach
