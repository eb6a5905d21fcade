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

**How the pose is found: one convex problem** (:mod:`.artist`). Eq. 2 +
eq. 3 are sums of norms; with the price (linear on the box when the anchor
sits at a bound, as blend shapes at rest do), a small ridge towards the
anchor (:func:`.pricing.ridge_weights`) and the hold, the problem at a
fixed correspondence is strongly convex, so its minimiser is unique and
moves continuously with the stroke. Opposing shapes pay twice for motion
they cancel, and two the rig says undo each other (:func:`opposing_pairs`)
that the solve still moves together are solved once more with each priced
up by its partner's share of their motion. How strongly the prior speaks
is set once per stroke, continuously, by what it costs in fit
(:func:`.artist.prior_weight`): whole while its pose misses the strokes by
at most 0.5 px more than eq. 2 + eq. 3 alone or eq. 2 itself misses them by
0.3 px (a hand's stroke), none from 1.5 px more for a stroke eq. 2 reaches
within 0.1 px (a known pose is then eq. 2's), linear in between. Every term
is centred at the anchor, never at where the search starts, so a warm
start (a live drag, the previous video frame) changes the path of the
search, not the problem.

**Half a pixel, and why 0.05 is not the default's.** The solution's
sensitivity to the stroke on the free set is (J^T W J + R)^-1 J^T W:
the L1 price only decides which shapes are free, so a free shape follows
the stroke at its own pixels per unit. A rigid 0.5 px shift of a stroke
cannot be followed with every |dx| <= 0.05 where no shape moves the curve
10 px a unit that way: the demo face's upper lip moves sideways only with
mouthLeft/Right (7.1 px a unit, 0.07 for half a pixel; with jawLeft,
mouthSmile_L and mouthFrown_L too, 0.05 each buys 0.47 px) and up by at
most 3.6 px a unit (mouthFunnel, 0.18 px for 0.05). A pose that moves no
slider more than 0.05 for half a pixel must therefore leave part of such a
shift unfollowed, or spread it over shapes the stroke did not ask for; and,
since eq. 2's gradient is bounded (a sum of norms), every quadratic
damping strong enough for that also caps how far the shapes it damps can go
(a 30x ridge: jitter max 0.12 to 0.11 for 2.8 px of fit at the 90th
percentile). The best trade measured is ``damping`` (off by default,
:func:`.pricing.damping_ridge`): a damped-SVD ridge that raises only the
directions moving the curves less than ``damping_pixels`` (10) px a unit,
the weak shapes and the near-collinear trades (ICT's eyeWide_R/eyeLookUp_R,
jawOpen/mouthLowerDown) behind the largest jitter, leaving strong shapes'
reach alone. It is asked for stability, not simplicity, so it stays whole
when the fit weight lowers the price (:meth:`.pricing.Pricing.plain`
keeps it): a stroke that drops the prior stays damped. Measured
(``benchmarks/bench_jitter_tradeoff.py``, 35 person-like strokes a rig;
jitter max, fit median / 90th percentile px, far features max px):

======  =======================  ========================  ========================  ========================
rig     damping 0 (default)      damping 0.1               damping 0.11              damping 0.2
======  =======================  ========================  ========================  ========================
demo    0.12, 0.86 / 1.24, 0     0.048, 1.26 / 3.65, 0     0.046, 1.46 / 3.69, 0     0.044, 2.02 / 4.13, 0
ICT-15  0.24, 0.74 / 1.15, 0.68  0.068, 1.15 / 2.38, 0.66  0.067, 1.21 / 2.44, 0.66  0.067, 1.61 / 2.96, 0.65
ICT-53  0.27, 0.68 / 1.10, 1.18  0.044, 1.12 / 2.39, 2.03  0.042, 1.20 / 2.46, 1.97  0.030, 1.48 / 2.93, 1.65
======  =======================  ========================  ========================  ========================

Shapes (median 1-3), opposing pairs (none) and time (2-3.4 ms) hardly
change. Every figure issue 12 sets (median fit <= 1.5 px, far <= 2 px,
jitter <= 0.05) holds on the demo face and ICT-53 together only near
damping 0.11 (demo fit 1.46, ICT-53 far 1.97 there), at about three
times today's 90th-percentile fit: a stabler pose stops short of
the stroke, so the default keeps the fit.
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
    """Weights of the artist's prior (see the module docstring).

    Attributes
    ----------
    price : float
        ``lam``: the L1 price of a unit of curve motion (dimensionless).
    hold : float
        Weight of the far-field hold relative to eq. 2's point count.
    radius : float
        Vertices this fraction of the longest drawn curve (world length)
        from every curve vertex are held fully, those nearer than a fifth
        of it not at all.
    samples : int
        Most held vertices.
    hold_pixels : float
        Below this motion (px, at the curves' image scale) a held point's
        term is quadratic (Huber), so the hold is weak for sub-pixel motion.
    price_pixels : float
        Floor (px) of the curve motion a unit of a parameter is priced at:
        a shape that moves the curves less than this per unit pays as if it
        moved them this far, so it is not a cheap way to buy a fraction of
        a pixel (the demo face's mouthSmile/mouthFrown move a lip ~2 px).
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
        ``damping_pixels`` px (RMS over the points) a unit, a weak shape or
        a near-collinear pair's trade, pays ``damping`` x the curvature eq. 2
        has at 1 px of residual for the shortfall, so half a pixel of stroke
        cannot swing it. Stabler, at a cost in fit (measured in the module
        docstring): a known pose of a weak shape is no longer recovered
        (the demo's mouthClose 0.8 drawn on the lower lip comes back as
        0.21, 1.6 px off, at 0.1; jawOpen 0.4 is still found); not the
        default. Not lowered by the fit weight.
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
        # strided reduction took 0.5 s on a 100-shape rig of 27k vertices (this takes 40 ms).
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
    similarity = unit.T @ unit
    i, j = np.nonzero(np.triu(similarity < cosine, k=1))
    return [(int(a), int(b)) for a, b in zip(i, j)]
