"""Optional regularisation of a pose towards the rest pose (``pose(l2=, l1=)``).

Added to eq. 2 + eq. 3 for sketches that leave the pose under-determined;
off by default.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Regularisation"]


@dataclass
class Regularisation:
    """``l2 * ||x - rest||^2 + l1 * ||x - rest||_1`` (world units per unit of x)."""

    l2: float = 0.0
    l1: float = 0.0
    rest: np.ndarray = None

    def penalty(self, x):
        if self.l2 == 0 and self.l1 == 0:
            return 0.0
        z = x - self.rest
        return self.l2 * float(z @ z) + self.l1 * float(np.abs(z).sum())

    def add_to(self, hessian, gradient, x, active, floor):
        """Add the majorised regularisation terms to a step's quadratic model."""
        if self.l2 == 0 and self.l1 == 0:
            return hessian, gradient
        z = x[active] - self.rest[active]
        # |z| is floored at 0.01 (parameter units) in the L1 majoriser, or a
        # parameter at rest would see an infinite weight and never leave it.
        diagonal = 2 * self.l2 + self.l1 / np.maximum(np.abs(z), 1e-2)
        return hessian + np.diag(diagonal), gradient + diagonal * z
