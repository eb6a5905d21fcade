"""The artist's prior: the simplest pose that fits what was drawn (``pose(prior="artist")``).

A stroke a person draws is never exactly reachable, so eq. 2 alone has many
near-optimal poses, and the one a least-squares search lands on uses every
shape that buys a little fit: pairs that undo each other, shapes that move
the eyes for a lip stroke. An animator sets the opposite: few shapes, none
fighting, nothing moving that was not drawn. Two terms, added to eq. 2 +
eq. 3, say that, and both are in the energy's own units (world distance
summed over curve points), so no weight depends on the rig's scale:

**A price on curve motion** (weighted L1 towards the search's start, the
anchor unless ``x0`` differs: a live drag's current pose). Parameter
k pays ``lam * n * max(m_k, P) * |x_k - start_k|``, where ``n`` is the number of
reference points, ``m_k`` the mean distance one unit of x_k moves them and
``P`` the world size of ``price_pixels`` px.
A shape then enters only where it moves the curves towards the stroke with
an efficiency (cosine of its motion with the residual, averaged over the
points) above ``lam``: a shape whose motion another shape undoes pays twice
for no motion, so two opposing shapes rarely buy enough together; the search
for exact zeros is exact when the anchor sits at a bound (blend shapes at
rest), because |x - anchor| is then linear on the box.

**An implicit hold on the far field** (the paper's eq. 3 constraint
curves, drawn automatically). The rig's moving vertices away from every
drawn curve are sampled (at most ``samples`` of them, evenly) and held
where they are at the anchor, each point's eq. 3 term weighted by a factor
that ramps from 0 beside the curves to 1 at ``radius`` x the longest
curve's length, the weights totalling ``hold`` x (reference points): a
shape that moves the held vertices as much as the curves pays ``hold``
times its gain. Below ``hold_pixels`` of motion a held point's term is
quadratic (Huber), so sub-pixel motion is almost free and the solver's
reweighting is not frozen at the anchor, where every held residual is 0.
What the rig ties to the curves (the chin with the jaw) still moves, at a
price. Evaluated on a sample, it stays fast.

How the pose is found (one strongly convex problem, solved by
:mod:`.artist`), and why the default does not damp half a pixel of stroke
to 0.05 (the ``damping`` ridge's trade, measured): the site's page *The
artist prior* (``docs/prior.md``).
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from .._validation import InputError
from ..surface import SurfaceCurve

__all__ = ["ArtistPrior", "DEFAULT_PRIOR", "opposing_pairs", "far_field_hold", "curve_motion"]


@dataclass(frozen=True)
class ArtistPrior:
    """Weights of the artist's prior (see the module docstring and the site's *The artist prior*).

    Attributes
    ----------
    price : float
        ``lam``: the L1 price of a unit of curve motion (dimensionless).
    hold : float
        Weight of the far-field hold relative to eq. 2's point count.
    radius : float
        Vertices this fraction of the longest drawn curve's length from every
        curve vertex are held fully, those nearer than a fifth of it not at all.
    samples : int
        Most held vertices.
    hold_pixels : float
        Below this motion (px, at the curves' image scale) a held point's
        term is quadratic (Huber), so the hold is weak for sub-pixel motion.
    price_pixels : float
        Floor (px) of the curve motion a unit of a parameter is priced at:
        a shape that moves the curves less than this per unit pays as if it
        moved them this far, so it is not a cheap way to buy a fraction of a pixel.
    ridge : float
        A ridge towards the start, ``ridge`` x eq. 2's curvature at 1 px of
        residual: strongly convex, so the minimiser is unique.
    fit_loss, reach : (float, float)
        Mean px a point (:func:`.artist.prior_weight`): the prior is whole
        while its pose misses the strokes by at most ``fit_loss[0]`` more
        than eq. 2 + eq. 3 alone, or eq. 2 itself misses them by
        ``reach[1]``; it is off from ``fit_loss[1]`` more for strokes eq. 2
        reaches within ``reach[0]``.
    opposing : float
        Two opposing shapes moved together: each one's price is multiplied
        by ``1 + opposing`` x its partner's share of their curve motion.
    damping, damping_pixels : float
        A damped-SVD ridge (off at 0, :func:`.pricing.damping_ridge`): every
        direction of parameter space that moves the drawn curves less than
        ``damping_pixels`` px (RMS over the points) a unit pays ``damping`` x
        eq. 2's curvature at 1 px for the shortfall, so half a pixel of
        stroke cannot swing it. Stabler, at a cost in fit: a known pose of a
        weak shape is no longer recovered, so not the default. Not lowered
        by the fit weight.
    """

    price: float = 0.1
    hold: float = 1.0
    radius: float = 0.5
    samples: int = 48
    hold_pixels: float = 1.0
    price_pixels: float = 6.0
    ridge: float = 0.001
    fit_loss: tuple = (0.5, 1.5)
    reach: tuple = (0.1, 0.3)
    opposing: float = 4.0
    damping: float = 0.0
    damping_pixels: float = 10.0

    def __post_init__(self):
        for name in ("price", "hold", "radius", "hold_pixels", "price_pixels", "ridge", "damping", "damping_pixels",
                     "opposing"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InputError(f"ArtistPrior.{name} must be a finite number >= 0, got {value!r}")
        for name in ("fit_loss", "reach"):
            low, high = getattr(self, name)
            if not 0 <= low < high:
                raise InputError(f"ArtistPrior.{name} must be (low, high) with 0 <= low < high, got "
                                 f"{getattr(self, name)!r}")
        if int(self.samples) < 1:
            raise InputError(f"ArtistPrior.samples must be >= 1, got {self.samples!r}")


DEFAULT_PRIOR = ArtistPrior()

# Per rig, the vertices it moves (build once, query often): a weak cache, so rigs are not kept alive.
_POOLS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_POOL_SIZE = 600


def _moving_pool(rig) -> np.ndarray:
    """Up to 600 vertex ids, evenly through the vertices some parameter moves by >= 1 % of the most."""
    try:
        return _POOLS[rig]
    except (KeyError, TypeError):
        pass
    if rig.is_linear and hasattr(rig, "_by_vertex"):
        # (V,) per unit of any parameter. einsum rather than linalg.norm over the middle axis, whose
        # strided reduction is over ten times slower on a rig of a hundred shapes.
        by_vertex = rig._by_vertex
        motion = np.sqrt(np.einsum("vcd,vcd->vd", by_vertex, by_vertex).max(axis=1, initial=0.0))
        motion = motion * float(np.abs(rig.bounds).max(initial=1.0))
    else:
        lo = np.where(np.isfinite(rig.bounds[:, 0]), rig.bounds[:, 0], rig.rest - 1)
        hi = np.where(np.isfinite(rig.bounds[:, 1]), rig.bounds[:, 1], rig.rest + 1)
        rest = rig.deform(rig.rest)
        motion = np.zeros(rig.n_vertices)
        for k in range(rig.n_params):
            for value in (lo[k], hi[k]):
                x = rig.rest.copy()
                x[k] = value
                motion = np.maximum(motion, np.linalg.norm(rig.deform(x) - rest, axis=1))
    most = motion.max(initial=0.0)
    moving = np.flatnonzero(motion >= 1e-2 * most) if most > 0 else np.empty(0, np.int64)
    pool = moving[np.linspace(0, len(moving) - 1, min(_POOL_SIZE, len(moving))).astype(np.int64)]
    try:
        _POOLS[rig] = pool
    except TypeError:
        pass
    return pool


def far_field_hold(rig, curves, anchor, prior: ArtistPrior = DEFAULT_PRIOR, cache=None):
    """The implicit hold: a :class:`SurfaceCurve` through sampled moving vertices, with their weights.

    A vertex of the rig's moving pool is held with a factor that ramps from
    0 at a fifth of ``radius`` x the longest drawn curve from the nearest
    curve vertex to 1 at ``radius`` x that length and beyond, so what lies
    on and right beside a curve is free and what lies far from all of them
    is held fully.

    Parameters
    ----------
    rig : Rig
    curves : sequence of SurfaceCurve
        Every drawn curve (references and constraints).
    anchor : (d,) float
        The pose the vertices are held at.
    prior : ArtistPrior
    cache : PoseCache, optional
        Keeps the hold for later poses of the same rig, curves and anchor.

    Returns
    -------
    (SurfaceCurve, (h,) float) or None
        Anchors exactly on vertices (barycentric (1, 0, 0)) and each one's
        factor in (0, 1]; None when no moving vertex is far enough.
    """
    anchor = np.asarray(anchor, dtype=np.float64)
    if cache is None:
        return _far_field_hold(rig, curves, anchor, prior)
    return cache.get(("hold", prior), (rig, *curves), (anchor,), lambda: _far_field_hold(rig, curves, anchor, prior))


def _far_field_hold(rig, curves, anchor, prior):
    pool = _moving_pool(rig)
    if pool.size == 0:
        return None
    near_ids = np.unique(np.concatenate([c.vertex_ids for c in curves]))
    # Only the pool and the curves' vertices are deformed, not the mesh.
    ids = np.concatenate([pool, near_ids])
    positions = rig.deform(np.asarray(anchor, dtype=np.float64), ids)
    candidates, near = positions[: len(pool)], positions[len(pool):]
    lengths = []
    for c in curves:
        points = c.points_from_subset(near[np.searchsorted(near_ids, c.vertex_ids)])
        lengths.append(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    radius = prior.radius * max(max(lengths), 1e-12)
    # (pool, near) squared distances through the dot-product form: one matrix product.
    d2 = (candidates ** 2).sum(1)[:, None] - 2 * candidates @ near.T + (near ** 2).sum(1)[None]
    distance = np.sqrt(np.maximum(d2.min(axis=1), 0.0))
    factor = np.clip((distance - 0.2 * radius) / (0.8 * radius), 0.0, 1.0)
    kept = np.flatnonzero(factor > 0)
    if kept.size < 2:
        return None
    kept = kept[np.linspace(0, len(kept) - 1, min(int(prior.samples), len(kept))).astype(np.int64)]
    corners = np.repeat(pool[kept][:, None], 3, axis=1)
    barycentric = np.zeros((len(kept), 3))
    barycentric[:, 0] = 1.0
    return SurfaceCurve(corners, barycentric), factor[kept]


def curve_motion(jacobian, n_reference) -> np.ndarray:
    """(d,) mean distance one unit of each parameter moves the reference points.

    ``jacobian`` is d(curve points)/dx, (N, 3, d), references first.
    """
    return np.linalg.norm(jacobian[:n_reference], axis=1).mean(axis=0)


def opposing_pairs(jacobian, cosine: float = -0.5) -> list[tuple[int, int]]:
    """Parameter pairs whose motions of the given points undo each other.

    Found from the rig, not from names: the columns of ``jacobian``
    ((N, 3, d), d(points)/dx) are compared and pairs with a cosine below
    ``cosine`` (strongly opposite motions over the same points) returned.

    Returns
    -------
    list of (i, j), i < j
    """
    columns = np.asarray(jacobian, dtype=np.float64).reshape(-1, np.shape(jacobian)[-1])
    norms = np.linalg.norm(columns, axis=0)
    live = norms > 1e-12 * max(float(norms.max(initial=0.0)), 1e-300)
    unit = np.where(live, columns / np.where(live, norms, 1.0), 0.0)
    # einsum, not BLAS: OpenBLAS splits this product (3N x d by d) over threads, and on a busy machine
    # waiting for the other core costs a hundred times the product itself (a video's layout finds it once).
    similarity = np.einsum("ri,rj->ij", unit, unit)
    i, j = np.nonzero(np.triu(similarity < cosine, k=1))
    return [(int(a), int(b)) for a, b in zip(i, j)]
