"""What :func:`~sketchrig_nb.posing.pose` returns, and the scipy-style callback protocol."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["PoseResult", "Solved", "SolveSettings", "callback_stop"]


class Solved(NamedTuple):
    """One solve's outcome, with its own counts: the pose, its objective, iterations, evaluations, message."""

    x: np.ndarray
    objective: float
    nit: int
    nfev: int
    message: str

    def after(self, earlier: Solved) -> Solved:
        """This solve's outcome with ``earlier``'s iterations and evaluations counted in too."""
        return self._replace(nit=self.nit + earlier.nit, nfev=self.nfev + earlier.nfev)


@dataclass(frozen=True)
class SolveSettings:
    """When a solve stops: ``tol`` (the solver's own reading), the caps, and a ``stop(x, objective)`` test."""

    tol: float | None = None
    max_iterations: int | None = None
    max_evaluations: int | None = None
    stop: Callable | None = None

    @property
    def capped(self) -> bool:
        """Whether the caller capped the solve or watches it (the prior's later solves then do not run)."""
        return self.max_iterations is not None or self.max_evaluations is not None or self.stop is not None


class PoseResult(dict):
    """The outcome of :func:`pose`, with attribute access like scipy's OptimizeResult.

    Attributes
    ----------
    x : (d,) float
        The pose found, after cleanup.
    energy : float
        Eq. 2 + eq. 3 at ``x`` (world units), with the final correspondence.
    nit, nfev : int
        Solver iterations and energy (or linearisation) evaluations.
    reset : tuple of int
        Parameters the cleanup stage returned to their start.
    reset_names : tuple of str
    message : str
    success : bool
    pixel_error : float
        Mean image-space distance (pixels) from each posed reference point
        to its target point.
    active : (a,) int
        Parameters that were searched (those that can move the curves).
    target_points : (n, 3) float
        The 3D target points of the final correspondence.
    time : float
        Wall-clock seconds of the whole call.
    """

    def __getattr__(self, name):
        # As scipy's OptimizeResult: a misspelt field is an error, never a silent None.
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"PoseResult has no field {name!r}; it has {sorted(self)}") from None

    def __setattr__(self, key, value):
        self[key] = value

    def __delattr__(self, key):
        try:
            del self[key]
        except KeyError:
            raise AttributeError(key) from None

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self))

    def __repr__(self):
        keys = ("x", "energy", "pixel_error", "nit", "nfev", "reset_names", "message", "time")
        return "PoseResult(\n" + "\n".join(f"  {k}={self.get(k)!r}," for k in keys) + "\n)"


def intermediate_result(x, energy):
    """What a callback receives after each iteration: a PoseResult with ``x`` and ``energy`` only."""
    return PoseResult(x=x, energy=energy)


def callback_stop(callback):
    """Adapt a scipy-style callback to a ``stop(x, energy) -> bool`` test."""
    if callback is None:
        return None

    def stop(x, energy):
        try:
            callback(intermediate_result(x.copy(), energy))
        except StopIteration:
            return True
        return False
    return stop
