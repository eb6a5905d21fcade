"""Corrections that stay on top of a live pose: a gain on the motion, and holds on features.

A person puppeteering a rig from a camera wants to keep some of it as they
set it (the brows at the pose drawn with strokes, while the mouth follows
the camera) and to exaggerate or calm the rest. Both act on the rig's
parameters, frame by frame, after the live pose is solved:

``x = anchor + gain * (x_live - anchor)`` for the parameters followed, the
held value for the parameters held, then clipped to the rig's bounds.

A hold is per parameter; :func:`feature_parameters` says which parameters
make up a feature (brows, eyes, mouth) of any face rig, from which of the
face's 68 landmarks each parameter moves most.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import InputError, as_landmark_ids, as_number, as_vector

__all__ = ["FEATURE_LANDMARKS", "Correction", "correct_pose", "feature_parameters"]

#: The 68-point (Multi-PIE) landmarks of each feature a hold may keep: brows 17-26, eyes 36-47, and the
#: mouth (lips 48-67 and the chin 5-11, which the jaw carries).
FEATURE_LANDMARKS = {
    "brows": tuple(range(17, 27)),
    "eyes": tuple(range(36, 48)),
    "mouth": tuple(range(48, 68)) + tuple(range(5, 12)),
}


def correct_pose(x_live, anchor, gain=1.0, hold=None, held=None, bounds=None) -> np.ndarray:
    """The pose shown: the live pose with its motion scaled about ``anchor`` and held parameters kept.

    Parameters
    ----------
    x_live : (d,) float
        The pose solved for the frame.
    anchor : (d,) float
        What the gain scales about (the rest pose: the pose of the neutral face).
    gain : float or (d,) float
        1 follows the camera, 0 stays at the anchor, 1.5 exaggerates.
    hold : (d,) bool, optional
        Parameters to keep at ``held`` whatever the camera does.
    held : (d,) float, optional
        Their values (required with ``hold``; other entries are ignored).
    bounds : (d, 2) float, optional
        The rig's bounds; the result is clipped to them.

    Returns
    -------
    (d,) float64
    """
    x_live = as_vector(x_live, name="x_live")
    d = len(x_live)
    anchor = as_vector(anchor, d, name="anchor")
    gain = as_number(gain, "gain") if np.ndim(gain) == 0 else as_vector(gain, d, "gain")
    if hold is not None:
        hold = _as_hold(hold, d)
        if held is None:
            raise InputError("hold needs held: the values to keep the held parameters at")
        held = as_vector(held, d, name="held")
    return _corrected(x_live, anchor, gain, hold, held, None if bounds is None else _as_bounds(bounds, d))


def _corrected(x_live, anchor, gain, hold, held, bounds) -> np.ndarray:
    """:func:`correct_pose` on arguments already checked (a :class:`Correction` checks its own once)."""
    x = anchor + gain * (x_live - anchor)
    if hold is not None:
        x = np.where(hold, held, x)
    if bounds is not None:
        x = np.clip(x, bounds[:, 0], bounds[:, 1])
    return x


def _as_hold(hold, d) -> np.ndarray:
    hold = np.asarray(hold, dtype=bool)
    if hold.shape != (d,):
        raise InputError(f"hold must be ({d},) booleans, got shape {hold.shape}")
    return hold


def _as_bounds(bounds, d) -> np.ndarray:
    bounds = np.asarray(bounds, dtype=np.float64)
    if bounds.shape != (d, 2):
        raise InputError(f"bounds must be ({d}, 2), got shape {bounds.shape}")
    return bounds


@dataclass(frozen=True)
class Correction:
    """A gain and holds to apply to every live pose (:func:`correct_pose`); changes make new values.

    Attributes
    ----------
    anchor : (d,) float64
        What the gain scales about.
    gain : float
    hold : (d,) bool
    held : (d,) float64
    bounds : (d, 2) float64 or None
    """

    anchor: np.ndarray
    gain: float = 1.0
    hold: np.ndarray = field(default=None)
    held: np.ndarray = field(default=None)
    bounds: np.ndarray | None = None

    def __post_init__(self):
        anchor = as_vector(self.anchor, name="anchor")
        d = len(anchor)
        object.__setattr__(self, "anchor", anchor)
        object.__setattr__(self, "hold", np.zeros(d, bool) if self.hold is None else _as_hold(self.hold, d))
        object.__setattr__(self, "held", anchor.copy() if self.held is None else as_vector(self.held, d, "held"))
        object.__setattr__(self, "gain", as_number(self.gain, "gain"))
        if self.bounds is not None:
            object.__setattr__(self, "bounds", _as_bounds(self.bounds, d))

    @classmethod
    def for_rig(cls, rig, gain: float = 1.0) -> Correction:
        """No holds, ``gain`` about the rig's rest pose, clipped to its bounds."""
        return cls(np.asarray(rig.rest, np.float64), gain, bounds=np.asarray(rig.bounds, np.float64))

    def apply(self, x_live) -> np.ndarray:
        """The corrected (d,) pose of a live one (only ``x_live`` is checked: the rest was, when made)."""
        return _corrected(as_vector(x_live, len(self.anchor), name="x_live"), self.anchor, self.gain, self.hold,
                          self.held, self.bounds)

    def holding(self, indices, values) -> Correction:
        """A correction that also holds parameters ``indices`` at ``values`` ((k,) or a whole (d,) pose)."""
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        d = len(self.anchor)
        if indices.size and (indices.min() < 0 or indices.max() >= d):
            raise InputError(f"parameter indices must lie in 0..{d - 1}, got {indices.tolist()}")
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        values = values[indices] if values.size == d and indices.size != d else values
        if values.size != indices.size:
            raise InputError(f"values must hold one value per index ({indices.size}) or a whole pose ({d}), "
                             f"got {values.size}")
        hold, held = self.hold.copy(), self.held.copy()
        hold[indices], held[indices] = True, values
        return Correction(self.anchor, self.gain, hold, held, self.bounds)

    def released(self, indices=None) -> Correction:
        """A correction that follows parameters ``indices`` again (all of them by default)."""
        hold = self.hold.copy()
        hold[slice(None) if indices is None else np.asarray(indices, dtype=np.int64)] = False
        return Correction(self.anchor, self.gain, hold, self.held, self.bounds)

    def with_gain(self, gain: float) -> Correction:
        return Correction(self.anchor, gain, self.hold, self.held, self.bounds)


def feature_parameters(rig, landmark_ids, features=None, share: float = 0.02) -> dict:
    """The rig's parameters that make up each feature: name -> (k,) int64 indices, in rig order.

    Each parameter is stepped from rest to the end of its range that moves
    the face most; it belongs to the feature whose landmarks it moves
    furthest on average, provided it moves them by at least ``share`` of the
    largest such motion of any parameter (a shape that barely touches the
    landmarks belongs to none).

    Parameters
    ----------
    rig : Rig
    landmark_ids : (68,) int
        The rig's landmark vertex ids (:func:`~sketchrig_nb.video.rig_landmarks`).
    features : dict, optional
        Name -> landmark indices (0..67); :data:`FEATURE_LANDMARKS` by default.
    share : float
    """
    features = FEATURE_LANDMARKS if features is None else features
    landmark_ids = as_landmark_ids(landmark_ids, len(rig.rest_vertices))
    rest = np.asarray(rig.rest, np.float64)
    bounds = np.asarray(rig.bounds, np.float64)
    ids = {name: landmark_ids[list(marks)] for name, marks in features.items()}
    every = np.unique(np.concatenate(list(ids.values())))
    start = rig.deform(rest, every)
    motion = np.zeros((len(rest), len(ids)))
    for k in range(len(rest)):
        moved = 0.0
        for end in bounds[k]:
            x = rest.copy()
            x[k] = end
            step = np.linalg.norm(rig.deform(x, every) - start, axis=1)
            per_feature = [step[np.searchsorted(every, feature_ids)].mean() for feature_ids in ids.values()]
            if max(per_feature) > moved:
                moved, motion[k] = max(per_feature), per_feature
    strongest = motion.max(axis=1)
    owner = motion.argmax(axis=1)
    keep = strongest > share * max(strongest.max(), 1e-300)
    names = list(ids)
    return {name: np.flatnonzero(keep & (owner == j)) for j, name in enumerate(names)}
