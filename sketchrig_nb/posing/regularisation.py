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
    """``l2 ||x - rest||^2 + l1 ||x - rest||_1 + sum_k (price_k |z_k| + ridge_k z_k^2) + z^T R z``, ``z = x - centre``.

    ``l2``, ``l1`` are world units per unit of x; ``price`` (d,, optional)
    world units per unit of each parameter, zero at ``centre`` (d,);
    ``ridge`` (d,, optional) world units per unit of x squared (the artist
    prior's, :func:`.pricing.ridge_weights`); ``ridge_matrix`` (d, d,
    optional, symmetric positive semi-definite) adds ``z^T R z`` (the
    damped-SVD ridge, :func:`.pricing.damping_ridge`).
    """

    l2: float = 0.0
    l1: float = 0.0
    rest: np.ndarray = None
    price: np.ndarray = None
    centre: np.ndarray = None
    ridge: np.ndarray = None
    ridge_matrix: np.ndarray = None

    @property
    def active(self) -> bool:
        return (self.l2 != 0 or self.l1 != 0 or self.price is not None or self.ridge is not None
                or self.ridge_matrix is not None)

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
        if self.ridge_matrix is not None:
            z = x - self.centre
            value += float(z @ self.ridge_matrix @ z)
        return value

    def penalty_of(self):
        """:meth:`penalty` as a function of x alone, with what is zero left out: the same values.

        For the objective a solve evaluates at every step: the price and
        ridge alone (the artist prior) skip :meth:`penalty`'s checks of
        which terms there are, and form the same sums in the same order.
        """
        if not self.active:
            return _no_penalty
        if self.l2 != 0 or self.l1 != 0 or self.ridge_matrix is not None:
            return self.penalty
        price, ridge, centre = self.price, self.ridge, self.centre

        def penalty(x):
            z = x - centre
            value = 0.0
            if price is not None:
                value += float(price @ np.abs(z))
            if ridge is not None:
                value += float(ridge @ (z * z))
            return value
        return penalty

    def penalties(self, poses):
        """(m,) :meth:`penalty` of each of ``poses`` (m, d), value for value (the cleanup stage's batches).

        With the price alone (the staged artist prior) each value is
        :meth:`penalty`'s product ``price @ |x - centre|``, one row at a time as
        there, without its per-call checks; otherwise :meth:`penalty` itself.
        """
        if not self.active:
            return np.zeros(len(poses))
        if self.l2 != 0 or self.l1 != 0 or self.ridge is not None or self.ridge_matrix is not None:
            return np.array([self.penalty(p) for p in poses])
        price, away = self.price, np.abs(poses - self.centre)
        return np.array([float(price @ row) for row in away])

    def add_to(self, hessian, gradient, x, active, *, lo=None, hi=None):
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
        hessian = hessian + np.diag(diagonal)
        if self.ridge_matrix is not None:
            hessian = hessian + 2 * self.ridge_matrix[np.ix_(active, active)]
            linear += 2 * (self.ridge_matrix[active] @ (x - self.centre))
        return hessian, gradient + linear

    def step_model(self, active, lo=None, hi=None):
        """``add_to`` for the steps of one solve: what does not change between its steps, gathered once.

        A solve's regularisation, active set and box stay fixed over its
        steps, so the price's gathered weights, which centres sit at a
        bound and the ridge's diagonal are the same at every step. Returns
        ``add(hessian, gradient, x)``, which adds the terms to the step's
        model (the hessian in place) with the arithmetic of :meth:`add_to`,
        in the same order (tests/test_posing.py checks it to the bit). The
        price and ridge (the artist prior's) have their own path; ``l1``,
        ``l2`` or a ridge matrix take :meth:`add_to` itself.
        """
        if not self.active:
            return _unchanged
        if self.l2 != 0 or self.l1 != 0 or self.ridge_matrix is not None:
            def add(hessian, gradient, x):
                return self.add_to(hessian, gradient, x, active, lo=lo, hi=hi)
            return add
        return _prior_step_model(self.price, self.ridge, self.centre, active, lo, hi)


def _prior_step_model(price, ridge, centre, active, lo, hi):
    """:meth:`Regularisation.step_model` for a price and/or a ridge alone, with :meth:`add_to`'s arithmetic."""
    centre = centre[active]
    size = len(active)
    if price is not None:
        price = price[active]
        at_lo = np.zeros(size, bool) if lo is None else centre <= lo[active]
        at_hi = np.zeros(size, bool) if hi is None else centre >= hi[active]
        # add_to's linear term starts at 0 and gains this first: 0 + v is v.
        bound = np.where(at_lo, price, 0.0) - np.where(at_hi, price, 0.0)
        inside = ~(at_lo | at_hi)
    doubled = None if ridge is None else 2 * ridge[active]
    if price is not None and doubled is not None and not inside.any():
        # Every centre at a bound (blend shapes at rest): the price is linear, its weights all 0, and
        # add_to's sums reduce exactly to these (0 + v is v, v + 0 * z is v).
        def add_at_bounds(hessian, gradient, x):
            hessian.reshape(-1)[:: len(hessian) + 1] += doubled
            return hessian, gradient + (bound + doubled * (x[active] - centre))
        return add_at_bounds

    def add(hessian, gradient, x):
        z = x[active] - centre
        diagonal = np.zeros(size)
        linear = np.zeros(size)
        if price is not None:
            linear += bound
            weight = np.where(inside, price / np.maximum(np.abs(z), 1e-2), 0.0)
            diagonal += weight
            linear += weight * z
        if doubled is not None:
            diagonal += doubled
            linear += doubled * z
        # add_to adds diag(diagonal) to the whole matrix: off the diagonal that adds zeros.
        hessian.reshape(-1)[:: len(hessian) + 1] += diagonal
        return hessian, gradient + linear
    return add


def _no_penalty(x):
    """The penalty of a regularisation that adds nothing."""
    return 0.0


def _unchanged(hessian, gradient, x):
    """The step model of a regularisation that adds nothing."""
    return hessian, gradient
