"""Which parameters a pose searches (``pose(active=)``): those that can visibly move the drawn curves.

One rule for every caller (a stroke, a live preview, a video frame): a
parameter is searched when it can move the drawn curves at all (paper §6's
remedy for large rigs: at least :data:`AUTO_ACTIVE_FRACTION` of the
strongest parameter's reach) and when half a unit of it moves some
reference point by at least :data:`VISIBLE_PIXELS` on screen. A shape that
moves the curves by less cannot be told from a hand's tremor or a tracker's
noise: searched, it would buy fractions of a pixel and sit at a bound (ICT's
browInnerUp moves the lips by 0.05 px at 1.0).
"""
from __future__ import annotations

import numpy as np

from .._validation import InputError, as_index_array, as_int_array

__all__ = ["AUTO_ACTIVE_FRACTION", "VISIBLE_PIXELS", "searched_parameters", "searched_count", "visible_motion"]

#: ``active="auto"`` searches the parameters that can move the curves by at
#: least this fraction of the strongest parameter's reach (paper §6).
AUTO_ACTIVE_FRACTION = 1e-3

#: ... and that, moved half a unit from the anchor (either way, within their bounds), move some
#: reference point by at least this many pixels: a shape at 0.5 or more then moves its curves
#: by 0.5 px or more.
VISIBLE_PIXELS = 0.5


def reaching(reach, floor=0.0):
    """Ids of the parameters whose reach (d,) is above ``floor`` and at least AUTO_ACTIVE_FRACTION of the largest.

    The fraction keeps ICT's brow and blink shapes, which reach the lips at
    1e-4 of what the mouth shapes do, out of a lip pose.
    """
    return np.flatnonzero((reach > floor) & (reach >= AUTO_ACTIVE_FRACTION * reach.max(initial=0.0)))


def visible_motion(problem, anchor) -> np.ndarray:
    """(d,) px: the most any reference point's image moves when a parameter moves half a unit from ``anchor``.

    Each way within the parameter's bounds; through the curve Jacobian at
    the anchor (exact for blend shapes, whose points are affine in x; a
    linearisation for other rigs), then projected exactly.
    """
    n = problem.n_reference
    bounds = problem.rig.bounds
    jacobian = problem.curve_jacobian(anchor)[:n]                                  # (n, 3, d)
    points = problem.curve_points(anchor)[:n]
    steps = np.stack([np.minimum(anchor + 0.5, bounds[:, 1]) - anchor,
                      np.maximum(anchor - 0.5, bounds[:, 0]) - anchor])             # (2, d)
    moved = points[None, None] + jacobian.transpose(2, 0, 1)[None] * steps[:, :, None, None]   # (2, d, n, 3)
    pixels = problem.model.project(moved.reshape(-1, 3))[0].reshape(2, len(anchor), n, 2)
    start = problem.model.project(points)[0]
    return np.sqrt(((pixels - start) ** 2).sum(axis=-1)).max(axis=(0, 2))


def searched_count(rig, drawn_reach, active):
    """How many parameters ``active`` would search by the reach rule alone (``drawn_reach()``: (d,))."""
    if active is None:
        return rig.n_params
    if not isinstance(active, str):
        return len(np.unique(np.atleast_1d(as_int_array(active, "active (parameter indices)"))))
    return len(reaching(drawn_reach()))


def searched_parameters(problem, active, anchor, reach=None):
    """The searched parameter ids for ``pose(active=)``: all (None), the given ones, or "auto"'s (module docstring).

    ``reach()`` (optional) gives the (d,) reach "auto" judges by (the drawn
    curves' when the problem also holds the far field); an explicit list (a
    video's measurable shapes) is taken as given.
    """
    rig = problem.rig
    if active is None:
        return np.arange(rig.n_params)
    if isinstance(active, str):
        if active != "auto":
            raise InputError(f"active must be 'auto', None or parameter indices, got {active!r}")
        ids = reaching(problem.reach if reach is None else reach(), 1e-12 * problem.scale)
        if ids.size == 0:
            raise InputError(
                "no rig parameter moves the curves: draw the reference curve over a part of the mesh the rig deforms"
            )
        # The problem is built at the anchor: for a linear rig this is a constant of its layout.
        motion = problem.constant("visible motion", lambda: visible_motion(problem, anchor))
        visible = ids[motion[ids] >= VISIBLE_PIXELS]
        if visible.size == 0:
            raise InputError(f"no rig parameter moves the curves by {VISIBLE_PIXELS} px at half its range in this "
                             f"view: zoom in, or draw over a part of the mesh the rig deforms")
        return visible
    name = "active (parameter indices)"
    ids = np.unique(as_index_array(np.atleast_1d(as_int_array(active, name)), rig.n_params, name))
    if ids.size == 0:
        raise InputError(f"active must index at least one parameter of 0..{rig.n_params - 1}, got none")
    return ids
