"""Animating a rig from live video, one frame at a time, with no look-ahead (paper §4, made causal).

:class:`LivePipeline` takes the frames of a webcam (or of a clip fed as one)
as they come and poses the rig from each, with the steps of
:func:`~sketchrig_nb.video.animate_video` and the very functions it runs:

1. the detector (:func:`~.detect.detect_frame`) places the curves and the
   stable points on the first frame with a face; its face finder runs again
   every ``detect_every`` frames and whenever tracking is lost, and between
   its runs the optical flow (:func:`~.tracking.flow_step`) carries the
   points and the face's box, in which the landmarks are fitted again (a
   seventh of the finder's cost);
2. each frame's landmarks pull the flow's estimate towards them
   (:func:`~.filters.blend_step`) at a fixed ``gain``: the offline pipeline
   estimates its gain from the whole clip, which a live one has not seen;
3. the first ``neutral_seconds`` of tracked frames (and those after
   :meth:`LivePipeline.set_neutral`) stand in for the clip-wide neutral-frame
   search: :func:`~.retargeting.neutral_frame` and
   :func:`~.retargeting.closed_mouth_frame` of them; later, a mouth more
   closed than any before it becomes the mouth's reference (the running
   form of :func:`~.retargeting.closed_mouth_frame`);
4. the head's motion (a rigid 3-D head, :func:`~.head_motion.head_pose_step`)
   is removed relative to the neutral, and eq. 8
   (:class:`~.retargeting.Eq8Curve`) carries each curve's change onto the
   mesh's curve;
5. each frame is posed from the anchor (the rest pose), warm-started from the
   previous frame (:func:`~.sequence.pose_frame`), with a free image offset
   per feature (:mod:`.offsets`).

Fed a recorded clip frame by frame with the detector on every frame, the
offline pipeline's gain and its reference frame, the live pipeline makes the
offline targets exactly (``tests/test_video_live.py``).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from .._validation import InputError, as_number, as_whole
from ..curves import resample
from ..posing.cache import PoseCache
from ..rigs.blendshape import BlendShapeRig
from .auto import MOUTH_CURVES, TRACKED_CURVES, curve_names, posing_setup, pyramid_levels, rig_landmarks
from .detect import STABLE_LANDMARKS_68, automatic_curves, detect_frame, face_box
from .filters import blend_step
from .head_motion import HEAD_POSE_LANDMARKS_68, _pinhole, head_only_pixels, head_pose_step, lift_to_head
from .landmarks import LANDMARK_LAYOUTS, fixed_blend_weights
from .offsets import feature_groups, with_offsets
from .retargeting import Eq8Curve, closed_mouth_frame, mouth_gap, neutral_frame, reference_strokes
from .sequence import frame_job, pose_frame
from .tracking import FlowFrame, FlowSettings, FlowStart, TrackedCurves, flow_step

__all__ = ["LivePipeline", "LiveStep", "LIVE_GAIN", "DETECT_EVERY"]

#: The landmarks' pull on the flow's estimate each frame (:func:`~.filters.blend_step`'s g).
#: The offline pipeline estimates g per curve from the whole clip and finds 0.7-1.0 on the
#: speakers of the site's benchmarks; a live one has not seen the clip, so it takes a value in that range.
LIVE_GAIN = 0.8

#: Frames between runs of the face finder: it costs about seven times the landmark fit in a known
#: box, and more than the fit, the flow and the pose together, so it runs on one frame in five.
DETECT_EVERY = 5

#: Fewest stable points the flow must hold for the head's pose (PnP needs 6 of its 8).
_HEAD_POINTS = 6


@dataclass(frozen=True)
class LiveStep:
    """What :meth:`LivePipeline.push` made of one frame.

    Attributes
    ----------
    index : int
        Frames pushed before this one since the pipeline started or was reset.
    x : (d,) float64
        The rig's pose: the anchor (rest) while no face is seen or the neutral is collected.
    status : str
        ``"no face"``, ``"neutral"`` (collecting the neutral frames) or ``"posed"``.
    message : str
        A sentence for a status line.
    seconds : dict
        Seconds per stage: ``"detect"``, ``"track"``, ``"head_motion"`` (with eq. 8), ``"animate"``.
    detected : bool
        Whether the face finder ran on this frame (the landmarks are fitted on every frame).
    targets : (C, n, 2) float64 or None
        Eq. 8's target pixels on the mesh view, one curve per posed curve (None unless posed).
    pixel_error : float
        Mean pixels from the posed curves to their targets (NaN unless posed).
    """

    index: int
    x: np.ndarray
    status: str
    message: str
    seconds: dict = field(default_factory=dict)
    detected: bool = False
    targets: np.ndarray | None = None
    pixel_error: float = float("nan")


@dataclass(frozen=True)
class _Tracking:
    """The tracking state after a frame: the flow's own track and the estimate the detector corrects.

    ``flow`` is the optical flow's track (OpenCV pixels), whose frame-to-frame
    steps move ``estimate`` (C, P, 2) and ``stable`` (k, 2) (package pixels);
    ``weights`` place each curve's points between its landmarks (from the
    first detection), ``box`` is the detector's last face box, ``last_detection`` the
    frame it last ran on and ``face_seen`` the last frame its face finder saw the face.
    """

    names: tuple
    origin: FlowStart
    settings: FlowSettings
    flow: FlowFrame
    estimate: np.ndarray
    stable: np.ndarray
    gray: np.ndarray
    weights: tuple
    box: object
    last_detection: int
    face_seen: int
    head: tuple | None


@dataclass(frozen=True)
class _Neutral:
    """The neutral the changes are taken from: eq. 8 per posed curve and the head lifted at its frame."""

    eq8: tuple
    on_head: tuple
    pixels: tuple
    frame: int
    mouth_frame: int
    #: The outer lips' gap (px, :func:`~.retargeting.mouth_gap`) in the mouth's reference frame.
    mouth_gap: float


class LivePipeline:
    """Pose a rig from video frames pushed one at a time (module docstring: the steps).

    Parameters
    ----------
    rig : Rig
        A face; its 68 landmark vertices: ``landmark_vertices``, else
        ``rig.landmarks``, else found on its rest face (:func:`~.auto.rig_landmarks`).
    curves : {"face", "lips"} or sequence of str
        The curves posed (:data:`~.auto.CURVE_SETS`).
    fps : float
        The frame rate the neutral's duration is counted in.
    detect_every : int
        Frames between runs of the face finder (>= 1); it also runs when tracking is lost.
    neutral_seconds : float
        Seconds of frames the neutral is chosen from (> 0).
    gain : float or (C_tracked,) float
        The landmarks' pull in [0, 1] on the flow's estimate each frame (:data:`LIVE_GAIN`); one
        per tracked curve (:data:`~.auto.TRACKED_CURVES` order, then posed
        curves not among them) to match an offline run's.
    stable_gain : float, optional
        The same for the stable points; ``gain`` when it is one number.
    reference_frame : int, optional
        Take this frame of the neutral's window (counted from the first tracked
        frame) as the neutral for every curve, instead of searching the window.
    n_points : int
        Points tracked per curve.
    camera : Camera, optional
        The mesh view (:func:`~.auto.front_camera` by default).
    landmark_vertices : (68,) int, optional
    offsets : bool
        A free image translation per feature group while posing (a blend-shape rig only).

    Raises
    ------
    InputError
        For bad settings, unknown curve names, or a rig the detector finds no face on.
    """

    def __init__(self, rig, curves="face", *, fps: float = 25.0, detect_every: int = DETECT_EVERY,
                 neutral_seconds: float = 1.0, gain=LIVE_GAIN, stable_gain=None, reference_frame: int | None = None,
                 n_points: int = 16, camera=None, landmark_vertices=None, offsets: bool = True):
        self.names = curve_names(curves)
        self.tracked = TRACKED_CURVES + tuple(n for n in self.names if n not in TRACKED_CURVES)
        self.fps = as_number(fps, "fps (frames a second)", low=0, low_open=True)
        self.detect_every = as_whole(detect_every, "detect_every (frames)", 1, 10_000)
        self.neutral_frames = max(1, round(as_number(neutral_seconds, "neutral_seconds", low=0, low_open=True)
                                           * self.fps))
        self.reference_frame = None if reference_frame is None else \
            as_whole(reference_frame, "reference_frame (a frame of the neutral's window)", 0, self.neutral_frames - 1)
        self.gain, self.stable_gain = _gains(gain, stable_gain, len(self.tracked))
        self.n_points = as_whole(n_points, "n_points (points tracked per curve)", 2, 2000)
        self.rig = rig
        self.landmark_ids = rig_landmarks(rig) if landmark_vertices is None else np.asarray(landmark_vertices)
        self.camera, references, active = posing_setup(rig, self.landmark_ids, self.names, camera)
        #: Each posed curve's column among the tracked ones.
        self._columns = tuple(self.tracked.index(n) for n in self.names)
        # The rigid head PnP fits: its stable landmarks on the rest mesh, in OpenCV's axes, and their
        # columns among the tracked stable points (head_motion.fit_head_pose's).
        self._head_columns = [STABLE_LANDMARKS_68.index(k) for k in HEAD_POSE_LANDMARKS_68]
        self._head_model = rig.rest_vertices[self.landmark_ids[list(HEAD_POSE_LANDMARKS_68)]] * [1.0, -1.0, -1.0]
        drawn = reference_strokes(rig, self.camera, references)
        self._drawn = tuple(drawn[n] for n in self.names)
        self._job, self._anchor = _posing_job(rig, self.camera, references, active, offsets)
        self.reset()

    # ------------------------------------------------------------------ public
    def reset(self) -> None:
        """Forget the face, the tracking and the neutral: the next frame starts afresh."""
        self._tracking, self._neutral, self._window = None, None, ()
        self._x, self._index, self._cache = self._anchor, 0, PoseCache()

    def set_neutral(self) -> None:
        """Choose the neutral again from the next ``neutral_seconds`` of frames (the user holds a neutral face)."""
        self._neutral, self._window = None, ()

    @property
    def rest(self) -> np.ndarray:
        """(d,) the rig's pose while nothing is posed: the anchor every frame is posed from."""
        return self._anchor[:self.rig.n_params].copy()

    def push(self, image) -> LiveStep:
        """Track, retarget and pose one frame.

        Parameters
        ----------
        image : (H, W, 3) uint8
            The frame, in OpenCV's BGR order. A frame of another size than
            the last starts afresh, as :meth:`reset` (a new camera: tracking and neutral).

        Returns
        -------
        LiveStep

        Raises
        ------
        InputError
            For an image that is not (H, W, 3) uint8 of at least 32 x 32 pixels; nothing changes.
        """
        image = _as_frame(image)
        index, clock = self._index, _Clock()
        if self._tracking is not None and self._tracking.gray.shape != image.shape[:2]:
            self.reset()
            index = 0
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        tracking, detected = self._track(image, gray, index, clock)
        self._index = index + 1
        if tracking is None:
            self._tracking = None
            return self._held(index, "no face", "No face in view: look at the camera.", clock, detected)
        self._tracking = tracking
        if self._neutral is None:
            self._collect(tracking)
            if self._neutral is None:
                left = (self.neutral_frames - len(self._window)) / self.fps
                return self._held(index, "neutral", f"Hold a neutral face: {left:.1f} s to go.", clock, detected)
        if self.reference_frame is None:
            self._neutral = self._closer_mouth(tracking, index)
        targets, lost = self._targets(tracking)
        clock.lap("head_motion")
        x_full, _, pixel_error, message = pose_frame(self._job, self._x, list(targets), lost, self._cache)
        self._x = x_full
        clock.lap("animate")
        return LiveStep(index, x_full[:self.rig.n_params].copy(), "posed", "Following the face.", clock.seconds,
                        detected, targets, float(pixel_error))

    # ------------------------------------------------------------------ steps
    def _held(self, index, status, message, clock, detected) -> LiveStep:
        self._x = self._anchor
        return LiveStep(index, self.rest, status, message, clock.seconds, detected)

    def _track(self, image, gray, index, clock) -> tuple:
        """(tracking state or None without a face, whether the detector ran)."""
        previous = self._tracking
        if previous is None:
            landmarks, box, _ = detect_frame(image[..., ::-1])
            clock.lap("detect")
            tracking = None if landmarks is None else self._started(landmarks, box, gray, index)
            clock.lap("track")
            return tracking, True
        flow = flow_step(previous.settings, previous.origin, previous.gray, gray, previous.flow)
        clock.lap("track")
        lost = (~flow.valid.any(axis=1)).any() or flow.stable_valid.sum() < _HEAD_POINTS
        find = lost or index - previous.last_detection >= self.detect_every
        # Between the finder's runs the face's box moves with the stable points' flow.
        box = _moved_box(previous.box, (flow.stable - previous.flow.stable).mean(axis=0)) if not find else previous.box
        landmarks, box, found = detect_frame(image[..., ::-1], box, find=find)
        clock.lap("detect")
        seen = index if found else previous.face_seen
        if lost and index - seen > self.fps:
            return None, find                           # a second with tracking lost and no face found
        tracking = _followed(previous, flow, landmarks, (self.gain, self.stable_gain), gray, box)
        tracking = dataclasses.replace(tracking, head=self._head_pose(tracking, previous.head), face_seen=seen,
                                       last_detection=index if find else previous.last_detection)
        clock.lap("track")
        return tracking, find

    def _started(self, landmarks, box, gray, index) -> _Tracking:
        """Tracking begun on a detection, as :func:`~.auto.animate_video` begins it on frame 0."""
        curves, stable = automatic_curves(None, 0, names=self.tracked, landmarks=landmarks)
        height, width = gray.shape
        start = np.stack([resample(curves[n], self.n_points) for n in self.tracked]) - 0.5
        start[..., 0] = np.clip(start[..., 0], 0, width - 1)
        start[..., 1] = np.clip(start[..., 1], 0, height - 1)
        settings = FlowSettings(15, pyramid_levels(curves), 1.0, (width, height), 3.0, 2.0, False, 4.0)
        origin = FlowStart(gray, start, stable - 0.5)
        spec = LANDMARK_LAYOUTS["68"]["curves"]
        weights = tuple(fixed_blend_weights(landmarks[spec[n]], self.n_points) for n in self.tracked)
        tracking = _Tracking(self.tracked, origin, settings, origin.first_frame(), start + 0.5, stable.copy(), gray,
                             weights, box, index, index, None)
        return dataclasses.replace(tracking, head=self._head_pose(tracking, None))

    def _head_pose(self, tracking, guess):
        """The head's (rvec, tvec) in this frame, from the previous (:func:`~.head_motion.head_pose_step`)."""
        columns = self._head_columns
        valid = tracking.flow.stable_valid[columns] & np.isfinite(tracking.stable[columns]).all(axis=1)
        return head_pose_step(self._head_model, tracking.stable[columns], valid, self._matrix(tracking), guess)

    def _matrix(self, tracking) -> np.ndarray:
        width, height = tracking.settings.size
        return _pinhole(width, height, 2.0 * width)

    def _collect(self, tracking) -> None:
        """Add the frame to the neutral's window; choose the neutral when the window is full."""
        if tracking.head is None:
            return
        self._window = (*self._window, tracking)
        if self.reference_frame is not None and len(self._window) <= self.reference_frame:
            return
        if self.reference_frame is None and len(self._window) < self.neutral_frames:
            return
        self._neutral = self._chosen(self._window)
        self._window = ()

    def _chosen(self, window) -> _Neutral:
        """Eq. 8 set up from the window's most neutral frame (the mouth from its most closed one)."""
        if self.reference_frame is not None:
            frame = mouth = self.reference_frame
        else:
            tracks = TrackedCurves(np.stack([t.estimate for t in window]),
                                   np.stack([t.flow.valid for t in window]), self.tracked, self.fps)
            frame, mouth = neutral_frame(tracks), closed_mouth_frame(tracks)
        spec = LANDMARK_LAYOUTS["68"]["curves"]
        reference = window[frame]
        rotation, translation = cv2.Rodrigues(reference.head[0])[0], reference.head[1].ravel()
        matrix = self._matrix(reference)
        eq8, on_head, pixels = [], [], []
        for k, (name, c) in enumerate(zip(self.names, self._columns)):
            depth = self.rig.rest_vertices[self.landmark_ids[spec[name]]]
            lifted = lift_to_head(reference.estimate[c], depth, rotation, translation, matrix)
            own = window[mouth] if name in MOUTH_CURVES else reference
            eq8.append(self._eq8(k, own, lifted, reference.estimate[c], matrix))
            on_head.append(lifted)
            pixels.append(reference.estimate[c])
        return _Neutral(tuple(eq8), tuple(on_head), tuple(pixels), frame, mouth, self._mouth_gap(window[mouth]))

    def _eq8(self, k, tracking, on_head, pixels, matrix) -> Eq8Curve:
        """Eq. 8 for posed curve k, with ``tracking``'s frame (its head motion removed) as the curve's reference."""
        steady = _stabilised(tracking, self._columns[k], on_head, pixels, matrix)
        return Eq8Curve.fitted(self.names[k], steady, self._drawn[k], np.ones(2), 1.0)

    def _mouth_gap(self, tracking) -> float:
        """The outer lips' gap (px, :func:`~.retargeting.mouth_gap`) in ``tracking``'s frame."""
        upper, lower = self.tracked.index("outer_upper_lip"), self.tracked.index("outer_lower_lip")
        return float(mouth_gap(tracking.estimate[upper], tracking.estimate[lower]))

    def _closer_mouth(self, tracking, index) -> _Neutral:
        """The neutral, with the mouth's curves taken from this frame when its mouth is the most closed yet.

        The causal :func:`~.retargeting.closed_mouth_frame`: a speaker whose
        lips were not quite together in the neutral's window would otherwise
        read every later closing as lips pressed through each other. Once the
        most closed mouth of a clip has been seen, the mapping is the offline one.
        """
        gap = self._mouth_gap(tracking)
        if gap >= self._neutral.mouth_gap:
            return self._neutral
        matrix, eq8 = self._matrix(tracking), list(self._neutral.eq8)
        for k, name in enumerate(self.names):
            if name in MOUTH_CURVES:
                eq8[k] = self._eq8(k, tracking, self._neutral.on_head[k], self._neutral.pixels[k], matrix)
        return dataclasses.replace(self._neutral, eq8=tuple(eq8), mouth_frame=index, mouth_gap=gap)

    def _targets(self, tracking) -> tuple:
        """((C, n, 2) eq. 8 targets of the posed curves, (C,) lost) for this frame."""
        matrix = self._matrix(tracking)
        strokes, lost = [], []
        for k, c in enumerate(self._columns):
            steady = _stabilised(tracking, c, self._neutral.on_head[k], self._neutral.pixels[k], matrix)
            strokes.append(self._neutral.eq8[k].strokes(steady))
            lost.append(not tracking.flow.valid[c].any())
        return np.stack(strokes), np.array(lost)


# ---------------------------------------------------------------------- helpers
class _Clock:
    """Seconds per stage of one frame, added up when a stage runs twice."""

    def __init__(self):
        self.seconds, self._last = {}, time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._last
        self._last = now


def _as_frame(image) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8 or min(image.shape[:2]) < 32:
        raise InputError(f"a frame must be (H, W, 3) uint8 BGR of at least 32 x 32 pixels, got {image.dtype} of "
                         f"shape {image.shape}")
    return np.ascontiguousarray(image)


def _gains(gain, stable_gain, tracked: int) -> tuple:
    """((C,) curve gains, stable gain), each in [0, 1]."""
    values = np.atleast_1d(np.asarray(gain, dtype=np.float64))
    if values.ndim != 1 or len(values) not in (1, tracked) or not np.all((values >= 0) & (values <= 1)):
        raise InputError(f"gain must be a number in [0, 1] or {tracked} of them (one per tracked curve), got {gain!r}")
    if stable_gain is None:
        if len(values) != 1:
            raise InputError("give stable_gain with one gain per curve")
        stable_gain = float(values[0])
    stable_gain = as_number(stable_gain, "stable_gain", low=0, high=1)
    return np.broadcast_to(values, (tracked,)).copy(), stable_gain


def _posing_job(rig, camera, references, active, offsets) -> tuple:
    """(the frame job, its anchor (d',)): the rig with a free offset per feature group, or the rig alone."""
    names = list(references)
    if offsets and isinstance(rig, BlendShapeRig):
        posed, moved = with_offsets(rig, references, feature_groups(names), camera)
        added = np.arange(rig.n_params, posed.n_params)
        searched = None if active is None else np.concatenate([np.asarray(active, np.int64), added])
        job = frame_job(posed, camera, [moved[n] for n in names], active=searched)
        return job, posed.rest.copy()
    job = frame_job(rig, camera, [references[n] for n in names], **({} if active is None else {"active": active}))
    return job, rig.rest.copy()


def _followed(previous: _Tracking, flow: FlowFrame, landmarks, gains, gray, box) -> _Tracking:
    """The estimate moved by the flow's step and pulled to the detection (when there is one).

    A curve the flow has lost is started again where the detection puts it,
    so the flow follows it once more (offline, a curve lost for good is left
    to the detector alone); lost stable points come back by themselves
    (:func:`~.tracking.flow_step` re-tracks them from the first frame).
    """
    curve_gain, stable_gain = gains
    detected = stable = None
    if landmarks is not None:
        spec = LANDMARK_LAYOUTS["68"]["curves"]
        chains = [landmarks[spec[n]] for n in previous.names]
        detected = np.stack([(1 - w) * chain[s] + w * chain[s + 1] for chain, (s, w) in zip(chains, previous.weights)])
        stable = landmarks[list(STABLE_LANDMARKS_68)]
    seen = landmarks is not None
    estimate = blend_step(previous.estimate, flow.points - previous.flow.points,
                          detected if seen else previous.estimate, seen, curve_gain[:, None, None])
    stable_estimate = blend_step(previous.stable, flow.stable - previous.flow.stable,
                                 stable if seen else previous.stable, seen, stable_gain)
    if seen:
        flow = _reseeded(flow, detected)
    return dataclasses.replace(previous, flow=flow, estimate=estimate, stable=stable_estimate, gray=gray, box=box)


def _moved_box(box, shift):
    """The detector's face box moved by ``shift`` (2,) pixels."""
    return face_box(box.left() + shift[0], box.top() + shift[1], box.right() + shift[0], box.bottom() + shift[1])


def _reseeded(flow: FlowFrame, detected) -> FlowFrame:
    """The flow's track with its lost curves started again at the detection ((C, P, 2) package pixels)."""
    lost = ~flow.valid.any(axis=1)
    if not lost.any():
        return flow
    points = np.where(lost[:, None, None], detected - 0.5, flow.points)
    return dataclasses.replace(flow, points=points, valid=flow.valid | lost[:, None])


def _stabilised(tracking: _Tracking, c: int, on_head, reference_pixels, matrix) -> np.ndarray:
    """(P, 2) curve c's pixels with the head's motion since the neutral removed (eq. 8's input)."""
    rvec, tvec = tracking.head
    rotation = cv2.Rodrigues(rvec)[0]
    return tracking.estimate[c] - head_only_pixels(on_head, rotation, tvec.ravel(), matrix) + reference_pixels
