"""Whether a pose reached its stroke: which shapes sit at their limits, which stroke samples were not followed.

A person's stroke may ask for more than a rig can do (a lip pulled far
below where the jaw opens). The solver then returns the closest pose it can,
with some shapes at their bounds, and the posed curve stops short of the
stroke. :func:`assess_reach` tells that case apart from an ordinary few-pixel
fit, so that a tool can say so in plain words and show the part of the
stroke that was not followed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_number, as_stroke, as_vector
from ..strokes import distance_to_polyline

__all__ = ["Reach", "assess_reach", "at_limits", "missed_runs", "MISS_PIXELS"]

#: Stroke samples farther than this from the posed curve (pixels) count as not followed.
MISS_PIXELS = 8.0


@dataclass(frozen=True)
class Reach:
    """How far a pose got towards its stroke.

    Attributes
    ----------
    distance : (n,) float64
        Pixels from each stroke sample to the posed reference curve's projection.
    missed : (n,) bool
        Samples farther than the tolerance.
    at_limits : tuple of str
        Names of the parameters at a bound other than their rest value, largest
        departure from rest first.
    segments : tuple of (k, 2) float64 arrays
        The runs of missed samples, in stroke order (pixels), each at least two
        points long: the part of the stroke not followed.
    """

    distance: np.ndarray
    missed: np.ndarray
    at_limits: tuple
    segments: tuple

    @property
    def beyond(self) -> bool:
        """True when part of the stroke was not followed and shapes sit at their limits."""
        return bool(self.missed.any()) and bool(self.at_limits)

    def sentence(self) -> str:
        """A plain sentence for a status line ('' when the stroke was reached)."""
        if not self.beyond:
            return ""
        names = self.at_limits
        if len(names) == 1:
            listed = f"{names[0]} is at its limit"
        else:
            listed = f"{', '.join(names[:-1])} and {names[-1]} are at their limits"
        return (f"This stroke is beyond what this rig can do: {listed}, and the pose stops up to "
                f"{self.distance.max():.0f} px short of the stroke. The pose is kept; draw a smaller change, "
                "or set other shapes by hand.")


def at_limits(x, bounds, rest, names, tolerance: float = 1e-3) -> tuple:
    """Names of the parameters of ``x`` within ``tolerance`` of a bound that is not their rest value.

    A shape at rest on its lower bound (a blend shape at 0) is not at a limit
    in any sense a person cares about; one pushed to its far bound is.

    Parameters
    ----------
    x, rest : (d,) float
    bounds : (d, 2) float
    names : sequence of str, length d
    tolerance : float
        In parameter units, relative to the bound's range.

    Returns
    -------
    tuple of str, the largest departure from rest first.
    """
    x, rest = as_vector(x), as_vector(rest, len(x), "rest")
    bounds = np.asarray(bounds, dtype=np.float64).reshape(len(x), 2)
    span = np.maximum(bounds[:, 1] - bounds[:, 0], 1e-12)
    slack = tolerance * span
    low = (x <= bounds[:, 0] + slack) & (np.abs(bounds[:, 0] - rest) > slack)
    high = (x >= bounds[:, 1] - slack) & (np.abs(bounds[:, 1] - rest) > slack)
    found = np.flatnonzero(low | high)
    order = found[np.argsort(-np.abs(x[found] - rest[found]) / span[found], kind="stable")]
    return tuple(names[k] for k in order)


def missed_runs(stroke, missed) -> tuple:
    """The runs of consecutive missed samples of ``stroke`` (n, 2), each widened by one neighbour.

    The neighbour joins a run to the followed part, so a drawn run starts
    where the followed stroke ends; a lone missed end sample still gives a
    two-point segment.
    """
    stroke = as_stroke(stroke)
    missed = np.asarray(missed, dtype=bool)
    runs, k, n = [], 0, len(stroke)
    while k < n:
        if not missed[k]:
            k += 1
            continue
        end = k
        while end + 1 < n and missed[end + 1]:
            end += 1
        start, stop = max(k - 1, 0), min(end + 2, n)
        if stop - start >= 2:
            runs.append(stroke[start:stop].copy())
        k = end + 1
    return tuple(runs)


def assess_reach(stroke, curve_pixels, x, bounds, rest, names, *, tolerance: float = MISS_PIXELS) -> Reach:
    """Judge a pose against its stroke.

    Parameters
    ----------
    stroke : (n, 2) float
        The target stroke, pixels.
    curve_pixels : (m, 2) float
        The posed reference curve projected through the same camera, pixels.
    x, rest : (d,) float
        The pose and the rig's rest pose.
    bounds : (d, 2) float
        The rig's bounds.
    names : sequence of str
        The rig's parameter names.
    tolerance : float
        Pixels beyond which a stroke sample counts as not followed.

    Returns
    -------
    Reach
    """
    stroke = as_stroke(stroke)
    tolerance = as_number(tolerance, "tolerance (pixels)", low=0, low_open=True)
    distance = distance_to_polyline(stroke, as_stroke(curve_pixels, "curve_pixels"))
    missed = distance > tolerance
    return Reach(distance=distance, missed=missed, at_limits=at_limits(x, bounds, rest, names),
                 segments=missed_runs(stroke, missed))
