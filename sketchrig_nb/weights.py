"""Articulation weights (paper §3.2.1, eq. 4) and the smooth falloff between the two regions.

Eq. 4 gives every vertex of the general region V_g a weight from two image
distances, g_i to the general lasso and c_i to the specific one::

    w_i = 1                  on V_s
    w_i = g_i / (g_i + c_i)  elsewhere in V_g

(:func:`articulation_weights`). The paper means the weights to "smoothly
blend off from 1.0 to 0.0", but the ratio is only continuous, and the mesh
shows each place where its slope jumps as a crease once a deformer moves
the region (issue 25):

* at the specific lasso the weight stops being flat (slope 0 inside V_s,
  −1/(g + c) just outside), and at the general lasso it meets the still
  mesh with a slope: a crease along both outlines;
* g_i and c_i are unsigned distances to polygons, which fold along the
  polygons' medial axes (the ridge of a roof over a floor plan): inside the
  general lasso g_i peaks along a ridge that runs from every corner of the
  drawn loop towards its middle, so the weights, and the surface they move,
  rise to a tent there;
* where V_g ends at something other than its lasso (the candidate mask, the
  edge of the connected piece) g_i is not small, so the weight drops to 0 in
  one edge.

:func:`smooth_weights` keeps what eq. 4 fixes (1 on V_s, 0 outside V_g, a
fall in between) and replaces the ratio by the smoothest function with those
values: the minimiser over the mesh of the biharmonic energy ∫ (Δw)², with
w = 1 on V_s and w = 0 on every vertex outside V_g. Holding two rings of
vertices on each side makes the slope vanish at both borders, and the
biharmonic equation has no ridges inside; in one dimension the answer is the
cubic smoothstep 3t² − 2t³ across the gap. It depends only on the mesh
between the regions, so it needs the mesh, not the image distances.
:data:`FALLOFFS` names the two; ``"paper"`` is eq. 4 as published.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve

from ._validation import InputError

__all__ = ["FALLOFFS", "articulation_weights", "smooth_weights", "cotangent_laplacian"]

#: The weight falloffs :func:`sketchrig_nb.articulation.select_specific` offers.
FALLOFFS = ("smooth", "paper")


def articulation_weights(g, c, in_specific) -> np.ndarray:
    """Eq. 4: w_i = 1 on V_s, g_i / (g_i + c_i) elsewhere in V_g; shape (g,).

    Parameters
    ----------
    g, c : (g,) float
        Each V_g vertex's image distance to the general and to the specific lasso, pixels.
    in_specific : (g,) bool
        Membership of V_s.
    """
    g, c = np.asarray(g, dtype=np.float64), np.asarray(c, dtype=np.float64)
    total = g + c
    ratio = np.divide(g, total, out=np.zeros_like(g), where=total > 0)
    return np.where(in_specific, 1.0, ratio)


def cotangent_laplacian(vertices, faces, vertex_count=None):
    """The cotangent Laplacian L (V, V) (negative semi-definite) and the lumped vertex areas (V,).

    Parameters
    ----------
    vertices : (V, 3) float
        World units.
    faces : (f, 3) int
    vertex_count : int, optional
        V, when larger than the vertices the faces use.

    Returns
    -------
    laplacian : (V, V) sparse csr, 1 / world units²·area
    areas : (V,) float
        A third of the area of the faces around each vertex, world units².
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    count = len(vertices) if vertex_count is None else int(vertex_count)
    rows, cols, values = [], [], []
    double_area = np.linalg.norm(np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                                          vertices[faces[:, 2]] - vertices[faces[:, 0]]), axis=1)
    # A sliver's cotangents are unbounded; one a millionth of the mean size is still kept finite.
    floor = 1e-6 * max(float(double_area.mean()) if len(double_area) else 1.0, 1e-300)
    for corner in range(3):
        a, b, c = faces[:, corner], faces[:, (corner + 1) % 3], faces[:, (corner + 2) % 3]
        u, v = vertices[b] - vertices[a], vertices[c] - vertices[a]
        cotangent = np.einsum("ij,ij->i", u, v) / np.maximum(double_area, floor)
        rows += [b, c]
        cols += [c, b]
        values += [0.5 * cotangent, 0.5 * cotangent]
    off = sparse.coo_matrix((np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))),
                            shape=(count, count)).tocsr()
    laplacian = off - sparse.diags(np.asarray(off.sum(axis=1)).ravel())
    areas = np.bincount(faces.ravel(), weights=np.repeat(double_area / 6.0, 3), minlength=count)
    return laplacian.tocsr(), areas


def smooth_weights(vertices, faces, general, specific) -> np.ndarray:
    """The smooth falloff (V,): 1 on V_s, 0 outside V_g, biharmonic in between (see the module notes).

    Parameters
    ----------
    vertices : (V, 3) float
        The rest mesh, world units.
    faces : (f, 3) int
    general, specific : (g,) and (s,) int
        V_g and V_s ⊆ V_g vertex ids.

    Returns
    -------
    (V,) float
        Weights in [0, 1]: exactly 1 on V_s and 0 off V_g (and on any V_g
        vertex that lies on no triangle).

    Raises
    ------
    ValueError
        When V_s is empty or not inside V_g.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    count = len(vertices)
    in_general = np.zeros(count, dtype=bool)
    in_general[np.asarray(general, dtype=np.int64)] = True
    in_specific = np.zeros(count, dtype=bool)
    in_specific[np.asarray(specific, dtype=np.int64)] = True
    if not in_specific.any() or np.any(in_specific & ~in_general):
        raise InputError("the specific region must be a non-empty part of the general region")
    weights = in_specific.astype(np.float64)
    # Only the faces within two rings of V_g enter L M⁻¹ L on V_g's rows.
    near = in_general.copy()
    for _ in range(2):
        touching = near[faces].any(axis=1)
        near[faces[touching].ravel()] = True
    local = faces[near[faces].any(axis=1)]
    laplacian, areas = cotangent_laplacian(vertices, local, count)
    free = np.flatnonzero(in_general & ~in_specific & (areas > 0))
    if free.size == 0:
        return weights
    inverse_area = sparse.diags(1.0 / np.where(areas > 0, areas, 1.0))
    bilaplacian = (laplacian @ inverse_area @ laplacian).tocsr()
    fixed = np.flatnonzero(in_specific)
    system = bilaplacian[free][:, free].tocsc()
    rhs = -(bilaplacian[free][:, fixed] @ np.ones(len(fixed)))
    solution = spsolve(system, rhs)
    if not np.all(np.isfinite(solution)):
        raise InputError("the mesh between the two regions is degenerate, so no smooth falloff exists: "
                         "use falloff='paper'")
    weights[free] = np.clip(solution, 0.0, 1.0)
    return weights
