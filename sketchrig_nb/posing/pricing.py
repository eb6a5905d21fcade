"""What a solve minimises besides the curves' distances: the :class:`Pricing` value, and the artist prior's.

A :class:`~.problem.PoseProblem` is eq. 2 + eq. 3 for its curves; a
:class:`Pricing` says how each of its curve points is weighted (eq. 2's 1,
eq. 3's constraint weight, the far-field hold's), below what distance a
point's term is quadratic (Huber), and the regularisation (``l1``/``l2``,
the prior's price and ridges). It is a value: each solve is handed one, and
the prior's variants (:meth:`Pricing.plain`, :meth:`Pricing.scaled`,
:meth:`Pricing.with_price`) are new values, never the problem changed.

:func:`artist_pricing` builds the artist prior's (:mod:`.prior` says why),
everything centred at the anchor: the price is zero and the hold holds
there, whatever pose the search starts from.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from .prior import curve_motion
from .regularisation import Regularisation

__all__ = ["Pricing", "plain_pricing", "artist_pricing", "world_per_pixel", "ridge_weights", "damping_ridge"]


@dataclass(frozen=True)
class Pricing:
    """Row weights, Huber floors and regularisation of one solve (the arrays are not modified).

    Attributes
    ----------
    weights : (N,) float
        Each curve point's weight: references, then constraints, then the
        far-field hold's points (if any) last.
    floors : (N,) float or None
        World distance below which a point's term is Huber-quadratic; None:
        every term is a plain norm.
    regularisation : Regularisation
    hold : int
        How many of the last rows are the far-field hold's (0: none).
    """

    weights: np.ndarray
    floors: np.ndarray | None
    regularisation: Regularisation
    hold: int = 0

    def plain(self) -> Pricing:
        """Eq. 2 + eq. 3 alone: no hold, price or ridge (the damping ridge stays: it is asked for stability)."""
        return replace(self, weights=self._hold_weighted(0.0), floors=None,
                       regularisation=replace(self.regularisation, price=None, ridge=None))

    def scaled(self, weight: float) -> Pricing:
        """The price and the hold's rows times ``weight``; the ridges whole."""
        regularisation = self.regularisation
        if regularisation.price is not None:
            regularisation = replace(regularisation, price=regularisation.price * weight)
        return replace(self, weights=self._hold_weighted(weight), regularisation=regularisation)

    def with_price(self, price) -> Pricing:
        """The same pricing with the price (d,) replaced."""
        return replace(self, regularisation=replace(self.regularisation, price=price))

    def _hold_weighted(self, factor):
        if not self.hold:
            return self.weights
        weights = self.weights.copy()
        weights[-self.hold:] *= factor
        return weights


def plain_pricing(problem, l2=0.0, l1=0.0) -> Pricing:
    """The pricing of eq. 2 + eq. 3 with the problem's own weights and optional ``l2``/``l1`` towards rest."""
    return Pricing(problem.weights, None, Regularisation(l2=float(l2), l1=float(l1), rest=problem.rig.rest))


def artist_pricing(problem, prior, hold_factors, anchor, l2=0.0, l1=0.0) -> Pricing:
    """The artist prior's pricing (:mod:`.prior`), centred at ``anchor``.

    Parameters
    ----------
    problem : PoseProblem
        Its last ``len(hold_factors)`` constraint rows are the far-field
        hold's (:func:`.prior.far_field_hold`), held where they are at the
        anchor (the problem's constraint targets).
    prior : ArtistPrior
    hold_factors : (h,) float or None
        Each held point's factor in (0, 1]; None when nothing is held.
    anchor : (d,) float
    l2, l1 : float
        The caller's own regularisation towards rest, kept beside the prior's.
    """
    n = problem.n_reference
    pixel = world_per_pixel(problem)
    weights, floors, hold = problem.weights, None, 0
    if hold_factors is not None:
        hold = len(hold_factors)
        weights = weights.copy()
        weights[-hold:] = prior.hold * n * hold_factors / hold_factors.sum()
        # Huber below a pixel: at the anchor the hold's residuals are 0, and a plain norm's IRLS
        # weight 1/||r|| would freeze everything it touches (see irls).
        floors = np.zeros(len(weights))
        floors[-hold:] = prior.hold_pixels * pixel
    # Made once per layout for a linear rig, whose Jacobian is the same at every x (artist.charge_opposing's too).
    motion = problem.constant("reference motion", lambda: curve_motion(problem.curve_jacobian(anchor), n))
    price = None
    if prior.price > 0:
        # A floor of price_pixels (px a unit): a shape that barely moves the curves is not cheap to set.
        price = prior.price * n * np.maximum(motion, prior.price_pixels * pixel)
    regularisation = Regularisation(
        l2=float(l2), l1=float(l1), rest=problem.rig.rest, price=price, centre=np.array(anchor, dtype=np.float64),
        ridge=ridge_weights(problem, prior, motion, pixel) if prior.ridge > 0 else None,
        ridge_matrix=damping_ridge(problem, prior, anchor, pixel) if prior.damping > 0 else None)
    return Pricing(weights, floors, regularisation, hold)


def world_per_pixel(problem) -> float:
    """World units per pixel at the reference curves' depth (their length over their image length)."""
    return float(problem.reference_lengths.sum()) / max(sum(problem.image_lengths), 1e-12)


def ridge_weights(problem, prior, motion, pixel) -> np.ndarray:
    """(d,) the prior's ridge towards the anchor: parameter k pays ``ridge_k * (x_k - anchor_k)^2``.

    In eq. 2's units (world distance summed over the n reference points),
    ``ridge_k = ridge * n * w * M_k^2 / 2``, where M_k is the mean distance
    (px) one unit of parameter k moves the reference points and w the world
    size of a pixel: ``ridge`` x the curvature eq. 2 has at 1 px of
    residual. It makes the problem strongly convex (one minimiser) without
    shrinking what was drawn.
    """
    pixels = motion / max(pixel, 1e-300)
    return 0.5 * prior.ridge * problem.n_reference * pixel * pixels ** 2


def damping_ridge(problem, prior, anchor, pixel) -> np.ndarray:
    """(d, d) the damped-SVD ridge R (``z^T R z``, z = x - anchor): no direction of x is cheap to swing.

    G = J^T J / n is the mean squared motion of the n reference points per
    unit of x, in pixels (J their 3D Jacobian at the anchor over w, the
    world size of a pixel), G = V diag(g) V^T, and
    ``R = damping * n * w / 2 * V diag(max(F^2 - g, 0)) V^T`` with F =
    ``damping_pixels``: a direction that moves the curves F px a unit or
    more gets nothing, one that moves them s < F px is curved as if it
    moved them F px, at ``damping`` x eq. 2's curvature at 1 px of residual.
    """
    n = problem.n_reference
    jacobian = problem.curve_jacobian(anchor)[:n].reshape(3 * n, -1) / max(pixel, 1e-300)
    # scipy's divide-and-conquer driver: numpy's eigh was far slower on a busy machine.
    motion, basis = scipy.linalg.eigh(jacobian.T @ jacobian / n, driver="evd")
    shortfall = np.maximum(prior.damping_pixels ** 2 - motion, 0.0)
    return 0.5 * prior.damping * n * pixel * (basis * shortfall) @ basis.T
