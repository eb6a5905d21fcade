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
        if not self.active:
            return hessian, gradient
        diagonal = np.zeros(len(active))
        linear = np.zeros(len(active))
        if self.l2 != 0 or self.l1 != 0:
            z = x[active] - self.rest[active]
            # |z| is floored at 0.01 (parameter units) in the L1 majoriser, or a
            # parameter at rest would see an infinite weight and never leave it.
            weight = 2 * self.l2 + self.l1 / np.maximum(np.abs(z), 1e-2)
            diagonal += weight
            linear += weight * z
        if self.price is not None:
            price, z = self.price[active], x[active] - self.centre[active]
            at_lo = np.zeros(len(active), bool) if lo is None else self.centre[active] <= lo[active]
            at_hi = np.zeros(len(active), bool) if hi is None else self.centre[active] >= hi[active]
            linear += np.where(at_lo, price, 0.0) - np.where(at_hi, price, 0.0)
            inside = ~(at_lo | at_hi)
            weight = np.where(inside, price / np.maximum(np.abs(z), 1e-2), 0.0)
            diagonal += weight
            linear += weight * z
        if self.ridge is not None:
            ridge = self.ridge[active]
            diagonal += 2 * ridge
            linear += 2 * ridge * (x[active] - self.centre[active])
        return hessian + np.diag(diagonal), gradient + linear
