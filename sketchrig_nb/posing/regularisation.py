"""Regularisation of a pose: optional pulls towards rest (``pose(l2=, l1=)``) and the artist's price.

``l2`` and ``l1`` are added to eq. 2 + eq. 3 for sketches that leave the
pose under-determined; off by default. ``price`` is the per-parameter L1
price on motion away from the anchor pose that ``pose(prior="artist")``
sets (:mod:`.prior`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Regularisation"]


@dataclass
class Regularisation:
    """``l2 ||x - rest||^2 + l1 ||x - rest||_1 + sum_k (price_k |z_k| + ridge_k z_k^2)``, ``z = x - centre``.

    ``l2``, ``l1`` are world units per unit of x; ``price`` (d,, optional)
    world units per unit of each parameter, zero at ``centre`` (d,);
    ``ridge`` (d,, optional) world units per unit of x squared (the artist
    prior's, :func:`.stages.ridge_weights`).
    """

    l2: float = 0.0
    l1: float = 0.0
    rest: np.ndarray = None
    price: np.ndarray = None
    centre: np.ndarray = None
    ridge: np.ndarray = None

    @property
    def active(self) -> bool:
        return self.l2 != 0 or self.l1 != 0 or self.price is not None or self.ridge is not None

    def penalty(self, x):
        if not self.active:
            return 0.0
        value = 0.0
        if self.l2 != 0 or self.l1 != 0:
            z = x - self.rest
            value += self.l2 * float(z @ z) + self.l1 * float(np.abs(z).sum())
        if self.price is not None:
            z = x - self.centre
            value += float(self.price @ np.abs(z))
        if self.ridge is not None:
            z = x - self.centre
            value += float(self.ridge @ (z * z))
        return value

    def add_to(self, hessian, gradient, x, active, floor, lo=None, hi=None):
        """Add the regularisation terms to a step's quadratic model (in the step).

        Where the price's centre sits at a bound of the box ``lo``/``hi``,
        |x - centre| is linear on the box and enters exactly as a gradient
        term; elsewhere, and for ``l1``, it is majorised by a quadratic.
        """
        return self.over(active, lo, hi).add_to(hessian, gradient, x)

    def over(self, active, lo=None, hi=None) -> _Terms:
        """The terms over the ``active`` parameters in a box, gathered once for the steps of one solve.

        An IRLS solve adds the regularisation to every step's model with the
        same active set, box, price and centre; only x changes. Take it
        again after changing ``price``, ``centre`` or ``ridge``.
        """
        return _Terms(self, np.asarray(active), lo, hi)


class _Terms:
    """:meth:`Regularisation.add_to` over fixed active parameters and box: what does not depend on x, gathered."""

    def __init__(self, regularisation, active, lo, hi):
        self.regularisation, self.active = regularisation, active
        self.on = regularisation.active
        r = regularisation
        if r.l2 != 0 or r.l1 != 0:
            self.rest = r.rest[active]
        if r.price is not None:
            self.price, self.centre = r.price[active], r.centre[active]
            at_lo = np.zeros(len(active), bool) if lo is None else self.centre <= lo[active]
            at_hi = np.zeros(len(active), bool) if hi is None else self.centre >= hi[active]
            # Where the centre sits at a bound, |x - centre| is linear on the box: a gradient term.
            self.price_linear = np.where(at_lo, self.price, 0.0) - np.where(at_hi, self.price, 0.0)
            self.inside = ~(at_lo | at_hi)
        if r.ridge is not None:
            self.ridge, self.ridge_centre = r.ridge[active], r.centre[active]

    def add_to(self, hessian, gradient, x):
        """(hessian + diag, gradient + linear) of the terms at x, as :meth:`Regularisation.add_to`."""
        if not self.on:
            return hessian, gradient
        r, active = self.regularisation, self.active
        diagonal = np.zeros(len(active))
        linear = np.zeros(len(active))
        if r.l2 != 0 or r.l1 != 0:
            z = x[active] - self.rest
            # |z| is floored at 0.01 (parameter units) in the L1 majoriser, or a
            # parameter at rest would see an infinite weight and never leave it.
            weight = 2 * r.l2 + r.l1 / np.maximum(np.abs(z), 1e-2)
            diagonal += weight
            linear += weight * z
        if r.price is not None:
            z = x[active] - self.centre
            linear += self.price_linear
            weight = np.where(self.inside, self.price / np.maximum(np.abs(z), 1e-2), 0.0)
            diagonal += weight
            linear += weight * z
        if r.ridge is not None:
            diagonal += 2 * self.ridge
            linear += 2 * self.ridge * (x[active] - self.ridge_centre)
        return hessian + np.diag(diagonal), gradient + linear
