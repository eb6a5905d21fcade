"""Retargeting tracked curves onto curves drawn on the mesh (paper §4, eq. 8).

The subject's features do not match the mesh's, so the paper applies the
*changes* of a tracked curve, not its positions: for a tracked curve C_v
(frame 0: C_v0) and a curve C_u the user drew on the mesh view,
reparameterised to the tracked curve's n points d_1..d_n,

    d'_i = d_i + c_i |C_u| / |C_v0|                                   (8)

where c_i is the change of tracked point i from frame 0 and |.| is a
polyline's length in pixels. The ratio scales the motion for the size
difference between the subject in the video and the mesh on screen.

Orientation. A frontal, unmirrored video and a mesh seen from the front
show the subject's left on the image's right alike, so changes apply as
they are (``mirror=False``). A mirrored video (a webcam preview, a selfie)
shows the subject's left on the left: pass ``mirror=True`` to negate the
horizontal component of every change. Point order: C_u is reversed when it
runs against its tracked curve (their end-to-end directions, after the
mirror, point opposite ways), so that d_1 pairs with the tracked curve's
first point whichever way the user drew it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import InputError, InputTypeError, as_number, as_stroke, as_whole
from ..camera import Camera, as_camera
from ..curves import polyline_length, resample
from ..rigs.base import Rig
from ..surface import SurfaceCurve
from .head_motion import HEAD_MODELS, fit_head_motion, remove_head_motion
from .tracking import TrackedCurves

__all__ = ["retarget", "RetargetedCurves", "reference_strokes", "neutral_frame", "closed_mouth_frame", "mouth_gap",
           "Eq8Curve"]


@dataclass
class RetargetedCurves:
    """Target strokes per curve per frame (eq. 8), ready for :func:`~sketchrig_nb.video.animate`.

    Behaves as a read-only mapping ``name -> (F, n, 2)`` pixels.

    Attributes
    ----------
    strokes : (F, C, n, 2) float64
        Target pixels on the mesh view, frame by frame.
    names : tuple of C str
    lost : (F, C) bool
        Frames in which the tracked curve was lost entirely (its target is
        then the last one before it).
    fps : float
    scale : (C,) float
        The eq. 8 factor |C_u| / |C_v0| applied to each curve.
    reversed : (C,) bool
        Whether C_u was reversed to run like its tracked curve.
    """

    strokes: np.ndarray
    names: tuple
    lost: np.ndarray
    fps: float = 25.0
    scale: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reversed: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    @property
    def n_frames(self) -> int:
        return self.strokes.shape[0]

    def __getitem__(self, name) -> np.ndarray:
        index = self.names.index(name) if isinstance(name, str) else int(name)
        return self.strokes[:, index]

    def __iter__(self):
        return iter(self.names)

    def __len__(self):
        return len(self.names)

    def keys(self):
        return self.names

    def items(self):
        return [(name, self[name]) for name in self.names]

    def values(self):
        return [self[name] for name in self.names]


def reference_strokes(rig, camera: Camera, references, x=None) -> dict | list:
    """Project reference curves on the mesh to pixel polylines: natural C_u for eq. 8.

    Parameters
    ----------
    rig : Rig
    camera : Camera
    references : SurfaceCurve, list or dict of SurfaceCurve
    x : (d,) float, optional
        The pose to project at; the rig's rest pose by default.

    Returns
    -------
    (n, 2) pixels for one curve, or a list / dict of them, matching ``references``.
    """
    camera = as_camera(camera)
    if not isinstance(rig, Rig):
        raise InputTypeError(f"rig must be a Rig, got {type(rig).__name__}")
    x = rig.rest if x is None else x
    vertices = rig.deform(x)

    def project(curve):
        if not isinstance(curve, SurfaceCurve):
            raise InputTypeError(f"references must be SurfaceCurves, got {type(curve).__name__}")
        return camera.project(curve.points(vertices))[0]

    if isinstance(references, SurfaceCurve):
        return project(references)
    if isinstance(references, dict):
        return {name: project(curve) for name, curve in references.items()}
    return [project(curve) for curve in references]


def _pair(tracks: TrackedCurves, curves) -> list:
    """(track index, name, C_u) triples, by name for a dict, by position for a list."""
    if isinstance(curves, dict):
        unknown = [name for name in curves if name not in tracks.names]
        if unknown:
            raise InputError(f"no tracked curve named {unknown}; the tracks have {list(tracks.names)}")
        return [(tracks.names.index(name), str(name), as_stroke(c, f"curves[{name!r}]")) for name, c in curves.items()]
    curves = list(curves)
    if len(curves) != len(tracks.names):
        raise InputError(f"give one drawn curve per tracked curve: {len(tracks.names)} tracked, got {len(curves)}; "
                         "or pass a dict name -> curve to use some of them")
    return [(i, tracks.names[i], as_stroke(c, f"curves[{i}]")) for i, c in enumerate(curves)]


def retarget(tracks: TrackedCurves, curves, mirror: bool = False, gain: float = 1.0,
             reference_frame: int = 0, head_motion: str | None = "auto", curve_frames=None) -> RetargetedCurves:
    """Apply tracked curves' changes from frame 0 to curves drawn on the mesh (eq. 8).

    Parameters
    ----------
    tracks : TrackedCurves
        From :func:`~sketchrig_nb.video.track_curves` or
        :func:`~sketchrig_nb.video.curves_from_landmarks`; ``points`` (F, C, n, 2).
    curves : list or dict of (m, 2) float
        C_u, pixel polylines on the mesh view (:func:`reference_strokes`): one per tracked curve in
        order, or a dict matching tracked names (then only those, in the dict's order).
    mirror : bool
        Negate the changes' horizontal component, for a mirrored video (module docstring).
    gain : float
        Extra factor on every change (1 is eq. 8 as written).
    reference_frame : int
        The frame whose curves match C_u as drawn (the paper's frame 0), giving the changes c_i and
        the length |C_v0|: choose one in which the face is as neutral as the mesh's.
    head_motion : {"auto", "similarity", "affine", "homography", None}
        Remove the head's motion first: a transform a frame fitted to ``tracks.stable`` (points that
        do not move with expression) is undone on every curve point
        (:mod:`~sketchrig_nb.video.head_motion`). ``"auto"``: a similarity when the tracks carry
        stable points, raw changes when not. None is the paper's raw eq. 8.
    curve_frames : dict name -> int, optional
        A reference frame of their own for the named curves (a mouth is most closed where the eyes
        may be mid-blink, :func:`closed_mouth_frame`); head motion stays relative to ``reference_frame``.

    Returns
    -------
    RetargetedCurves
        ``strokes`` (F, C, n, 2): d'_i per frame, in C_u's pixels; at
        ``reference_frame`` it is C_u itself, reparameterised (eq. 1).

    Raises
    ------
    ValueError, TypeError
        For unknown names, a count mismatch, a curve of fewer than 2 points,
        or a tracked curve of zero length at frame 0.
    """
    if not isinstance(tracks, TrackedCurves):
        raise InputTypeError(f"tracks must be TrackedCurves (from track_curves), got {type(tracks).__name__}")
    gain = as_number(gain, "gain")
    r = as_whole(reference_frame, "reference_frame (a frame index)", 0, tracks.n_frames - 1)
    pairs = _pair(tracks, curves)
    frames = _curve_frames(tracks, curve_frames, r)
    points = _without_head_motion(tracks, head_motion, r)
    flip = np.array([-1.0, 1.0]) if mirror else np.ones(2)
    strokes, scales, flipped, names = [], [], [], []
    for index, name, drawn in pairs:
        r = frames.get(name, reference_frame)
        track = points[:, index]                                              # (F, n, 2)
        mapping = Eq8Curve.fitted(name, track[r], drawn, flip, gain, r)
        strokes.append(mapping.strokes(track))
        scales.append(mapping.scale)
        flipped.append(mapping.backwards)
        names.append(name)
    lost = tracks.lost[:, [index for index, _, _ in pairs]]
    return RetargetedCurves(np.stack(strokes, axis=1), tuple(names), lost, tracks.fps, np.array(scales),
                            np.array(flipped))


@dataclass(frozen=True)
class Eq8Curve:
    """Eq. 8 for one curve: d'_i = d_i + gain |C_u| / |C_v0| c_i, set up from its reference frame.

    ``reference`` (n, 2) are the tracked curve's pixels in the frame that
    matches the mesh, ``drawn`` (n, 2) is C_u resampled to n points (and
    reversed when it runs against the tracked curve), ``scale`` is
    |C_u| / |C_v0|. :func:`retarget` and the live pipeline share it.
    """

    reference: np.ndarray
    drawn: np.ndarray
    scale: float
    backwards: bool
    flip: np.ndarray
    gain: float

    @classmethod
    def fitted(cls, name, reference, drawn, flip, gain, frame=None) -> Eq8Curve:
        """Set up from the tracked curve's reference pixels (n, 2) and C_u (m, 2); raises for a zero length."""
        length = polyline_length(reference)
        if length <= 0:
            where = "in its reference frame" if frame is None else f"at frame {frame}"
            raise InputError(f"tracked curve {name!r} has zero length {where}; it cannot set a scale")
        d = resample(drawn, len(reference))
        run_tracked = (reference[-1] - reference[0]) * flip
        backwards = float(np.dot(d[-1] - d[0], run_tracked)) < 0
        if backwards:
            d = d[::-1].copy()
        return cls(reference, d, polyline_length(d) / length, backwards, flip, gain)

    def strokes(self, track) -> np.ndarray:
        """(..., n, 2) target pixels for tracked pixels (..., n, 2) of any frames."""
        # c_i: change of point i from the reference frame, in the mesh view's orientation.
        change = (track - self.reference) * self.flip
        return self.drawn + self.gain * self.scale * change


def _curve_frames(tracks, curve_frames, reference) -> dict:
    """``retarget``'s ``curve_frames`` checked: tracked names to frame indices (empty when None)."""
    if curve_frames is None:
        return {}
    if not isinstance(curve_frames, dict):
        raise InputTypeError(f"curve_frames must be a dict of curve name -> frame, got {type(curve_frames).__name__}")
    unknown = [n for n in curve_frames if n not in tracks.names]
    if unknown:
        raise InputError(f"curve_frames names {unknown} are not tracked; the tracks hold {list(tracks.names)}")
    return {n: as_whole(f, f"curve_frames[{n!r}] (a frame index)", 0, tracks.n_frames - 1)
            for n, f in curve_frames.items()}


def _without_head_motion(tracks, head_motion, reference):
    """Tracked points (F, C, n, 2) with the head's motion from the reference frame removed (or as they are)."""
    if head_motion is None or (head_motion == "auto" and tracks.stable is None):
        return tracks.points
    model = "similarity" if head_motion == "auto" else head_motion
    if model not in HEAD_MODELS:
        raise InputError(f"head_motion must be 'auto', None or one of {HEAD_MODELS}, got {head_motion!r}")
    if tracks.stable is None:
        raise InputError(f"head_motion={head_motion!r} needs stable points in the tracks: give track_curves(stable=) "
                         "(automatic_curves returns them), or pass head_motion=None for the raw eq. 8")
    transforms = fit_head_motion(tracks.stable, tracks.stable_valid, model, reference)
    return remove_head_motion(tracks.points, transforms)


def closed_mouth_frame(tracks: TrackedCurves) -> int:
    """The frame whose mouth is most closed (outer lips, mean gap of their middle points), blinks or not.

    The mouth's own reference for eq. 8 (``retarget(curve_frames=)``): a
    mesh at rest has its lips together, and a speaker whose most closed
    mouth comes mid-blink would otherwise be mapped from a half-open one,
    so closing the lips further than that reads as lips pressing through
    each other (mouthClose, mouthPress). Needs ``outer_upper_lip`` and
    ``outer_lower_lip``.
    """
    return int(np.argmin(_mouth_gap(tracks)))


def _mouth_gap(tracks) -> np.ndarray:
    """(F,) px: the mean gap between the outer lips' middle points."""
    return mouth_gap(tracks["outer_upper_lip"], tracks["outer_lower_lip"])


def mouth_gap(upper, lower) -> np.ndarray:
    """(...,) px: the mean gap between the middle points (5 to 10 of 16) of outer lips (..., 16, 2).

    What :func:`closed_mouth_frame` minimises, and the live pipeline's running minimum.
    """
    return np.linalg.norm(np.asarray(lower)[..., 5:11, :] - np.asarray(upper)[..., 5:11, :], axis=-1).mean(-1)


def neutral_frame(tracks: TrackedCurves) -> int:
    """The frame most like a face at rest, for ``retarget(..., reference_frame=)``.

    The mouth most closed (outer lips, mean gap of their middle points) among
    frames with the eyes open. Needs the curves ``upper_lid_L``,
    ``upper_lid_R``, ``outer_upper_lip`` and ``outer_lower_lip`` (pixels).

    Eyes open: both upper lids within 1 px of their frame-0 height (the
    speaker's eyes are open on frame 0), two frames clear of any blink. The
    closed-mouth frames at the end of the GRID clip are mid-blink; a blink as
    the reference would make every open-eyed frame ask for wider than open lids.
    """
    def drop(name):
        return tracks[name][:, :, 1].mean(axis=1) - tracks[name][0, :, 1].mean()
    blink = (drop("upper_lid_L") > 1.0) | (drop("upper_lid_R") > 1.0)
    # 2 frames clear of a blink ("same" convolution, written so that it keeps fewer than 5 frames' length)
    open_eyes = np.convolve(blink, np.ones(5))[2:2 + len(blink)] == 0
    return int(np.argmin(np.where(open_eyes, _mouth_gap(tracks), np.inf)))
