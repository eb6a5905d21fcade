"""Video to animation with no coordinates given: detect, track, remove head motion, retarget, pose (paper §4).

:func:`animate_video` chains the steps for a rig that knows where the 68
Multi-PIE landmarks sit on its mesh (``rig.landmarks``, as
:func:`~sketchrig_nb.datasets.load_ict_facekit` sets, or ``landmark_vertices=``):

1. the detector places the feature curves and stable points on frame 0
   (:func:`~sketchrig_nb.video.automatic_curves`, the ``video`` extra);
2. optical flow follows them (:func:`~sketchrig_nb.video.track_curves`),
   and the detector's landmarks on every frame hold the flow's drift
   (:func:`~sketchrig_nb.video.filters.blend_landmarks`);
3. the neutral frame is chosen (:func:`~sketchrig_nb.video.neutral_frame`)
   when lids and lips are tracked;
4. the head's motion (a rigid 3-D head fitted to the stable points, seen in
   perspective) is removed and eq. 8
   carries the changes onto the mesh's curves, drawn through the same
   landmarks (:func:`~sketchrig_nb.video.retarget`);
5. every frame is posed (:func:`~sketchrig_nb.video.animate`), each
   feature with a free image offset (:mod:`~sketchrig_nb.video.offsets`).
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field

import numpy as np

from .._validation import InputError, as_float_array, as_landmark_ids, as_number, as_whole
from ..camera import Camera
from ..rigs.blendshape import BlendShapeRig
from ..surface import Surface, project_stroke
from .detect import automatic_curves, detect_landmarks
from .filters import DETECTOR_GAIN, blend_landmarks, filter_tracks, fuse_landmarks
from .head_motion import stabilise_perspective
from .landmarks import FEATURE_NAMES, LANDMARK_LAYOUTS, curves_from_landmarks
from .mesh_landmarks import find_landmarks
from .offsets import animate_with_offsets, feature_groups
from .reading import read_video
from .retargeting import RetargetedCurves, closed_mouth_frame, neutral_frame, reference_strokes, retarget
from .sequence import animate
from .tracking import TrackedCurves, track_curves

__all__ = ["rig_landmarks", "lip_crossing_shapes", "posing_setup", "curve_names",
           "ICT_VIDEO_FIFTEEN", "measurable_shapes", "pyramid_levels", "CURVE_SETS", "TRACKED_CURVES",
           "REFERENCE_ANCHORS", "VideoAnimation", "animate_video", "front_camera", "landmark_references"]

#: ICT-FaceKit's shapes for video: the mouth's seven, brows' six, two blinks
#: (the issue's "ICT with 15 shapes"; ``sketchrig animate --rig ict``).
ICT_VIDEO_FIFTEEN = ("jawOpen", "mouthSmile_L", "mouthSmile_R", "mouthFunnel", "mouthPucker", "mouthStretch_L",
                     "mouthStretch_R", "browInnerUp_L", "browInnerUp_R", "browDown_L", "browDown_R", "browOuterUp_L",
                     "browOuterUp_R", "eyeBlink_L", "eyeBlink_R")

#: The curves :func:`animate_video` always tracks (the lids and lips choose the neutral frame); a
#: curve posed that is not among them (the chin) is tracked as well.
TRACKED_CURVES = ("brow_R", "brow_L", "upper_lid_R", "lower_lid_R", "upper_lid_L", "lower_lid_L",
                  "outer_upper_lip", "outer_lower_lip", "inner_upper_lip", "inner_lower_lip")

#: The curves that take the mouth's own reference frame (:func:`~sketchrig_nb.video.retargeting.closed_mouth_frame`).
MOUTH_CURVES = ("outer_upper_lip", "outer_lower_lip", "inner_upper_lip", "inner_lower_lip", "chin")

#: Named groups of curves for ``curves=``. The face's include the chin: the lips alone cannot tell
#: the jaw from the lips' own motion (a 53-shape face opens the mouth with mouthLowerDown_L/R and
#: mouthFunnel as well), the chin can (at the same lower-lip motion jawOpen moves it 0.64 as far,
#: mouthLowerDown 0.35, mouthFunnel 0.17). It is posed with an offset of its own
#: (:func:`~sketchrig_nb.video.offsets.feature_groups`).
CURVE_SETS = {
    "lips": ("outer_upper_lip", "outer_lower_lip"),
    "face": ("brow_R", "brow_L", "upper_lid_R", "lower_lid_R", "upper_lid_L", "lower_lid_L",
             "outer_upper_lip", "outer_lower_lip", "chin"),
}


@dataclass
class VideoAnimation:
    """What :func:`animate_video` made: the animation and every intermediate, for inspection."""

    animation: object
    tracks: TrackedCurves
    targets: RetargetedCurves
    references: dict
    camera: Camera
    reference_frame: int
    #: The frame the mouth's curves (:data:`MOUTH_CURVES`) take as the mesh's rest (eq. 8).
    mouth_frame: int
    #: Seconds per stage: "detect" (frame 0, or every frame with ``drift``), "track", "head_motion"
    #: (with eq. 8), "animate".
    seconds: dict = field(default_factory=dict)
    #: (F, G, 2) world units: each feature group's free translation (``offsets=True``; None otherwise),
    #: groups in :func:`~sketchrig_nb.video.offsets.feature_groups` order, along the camera's right and up.
    offsets: np.ndarray | None = None
    #: CPU seconds per stage, as ``seconds`` (``time.process_time``: every thread of the process,
    #: so OpenCV's multi-threaded optical flow counts once per core it used).
    cpu_seconds: dict = field(default_factory=dict)


def front_camera(rig, landmark_vertices, width: int = 640, height: int = 480, distance: float = 60.0,
                 fov: float = 20.0) -> Camera:
    """A camera on the mesh's +z axis looking at its landmarks' centre (ICT's units: cm)."""
    centre = rig.rest_vertices[np.asarray(landmark_vertices)].mean(axis=0)
    return Camera.look_at(centre + [0.0, 0.0, distance], centre, fov=fov, width=width, height=height)


def rig_landmarks(rig) -> np.ndarray:
    """(68,) the rig's landmark vertex ids: ``rig.landmarks`` when it ships them, else found on its rest face.

    Found by the detector on renders (:func:`.mesh_landmarks.find_landmarks`,
    a few seconds), once for each rest mesh in a process: the result is a
    function of the mesh alone, kept by a digest of its vertices and faces.
    Set ``rig.landmarks`` to the result and :func:`~sketchrig_nb.io.save_rig`
    keeps them with the rig.

    Raises
    ------
    InputError
        For a rig with no rest mesh, or one the detector finds no face on.
    ImportError
        Without the ``video`` extra, for a rig with no landmarks of its own.
    """
    shipped = getattr(rig, "landmarks", None)
    if shipped is not None:
        return np.asarray(shipped, dtype=np.int64)
    if not hasattr(rig, "rest_vertices") or not hasattr(rig, "faces"):
        raise InputError(f"{type(rig).__name__} has no rest mesh to find landmark vertices on: pass "
                         "landmark_vertices= (68 vertex ids in the Multi-PIE markup)")
    vertices, faces = np.ascontiguousarray(rig.rest_vertices), np.ascontiguousarray(rig.faces)
    key = hashlib.sha256(vertices.tobytes() + faces.tobytes()).hexdigest()
    if key not in _FOUND_LANDMARKS:
        _FOUND_LANDMARKS[key] = find_landmarks(vertices, faces).ids
    return _FOUND_LANDMARKS[key]


#: Landmark vertices found on rest meshes this process, by the digest of the mesh (:func:`rig_landmarks`).
_FOUND_LANDMARKS: dict = {}


def landmark_references(rig, camera, landmark_vertices, names) -> dict:
    """Reference curves on the mesh through its 68 landmark vertices, as eq. 8's C_u.

    Returns a dict name -> SurfaceCurve, each drawn through the same
    landmarks (:data:`LANDMARK_LAYOUTS` ``"68"``) as the detector's curve of
    that name, so the video's and the mesh's curves match point for point.
    """
    ids = as_landmark_ids(landmark_vertices, len(rig.rest_vertices))
    vertices = rig.deform(rig.rest)
    surface = Surface.shared(vertices, rig.faces)        # clip after clip on one rig: one ray-casting structure
    spec = LANDMARK_LAYOUTS["68"]["curves"]
    return {n: project_stroke(surface, camera, camera.project(vertices[ids[spec[n]]])[0], REFERENCE_ANCHORS.get(n))
            for n in names}


#: Anchors of a reference curve that :func:`landmark_references` does not place one per ~4 px. The chin
#: (~250 px on ICT's front view) would get 53, as many as both lips together, so its misfit would weigh
#: like theirs, yet dlib's jaw line is its least sure landmarks and the chin is only asked to tell the
#: jaw from the lips' own motion. 16 kept the jaw best of the counts measured (the site's "what we
#: tried": the chin tells the jaw).
REFERENCE_ANCHORS = {"chin": 16}


#: The largest motion a frame, as a fraction of the face's width (the frame-0 curves' horizontal extent),
#: that the optical flow's pyramid is chosen to follow: twice the most any landmark of the GRID
#: speakers measured moves between frames (the site's design notes give the figures).
FLOW_REACH = 0.18


def pyramid_levels(curves, win_size: int = 15, reach: float = FLOW_REACH) -> int:
    """Pyramid levels (OpenCV's ``maxLevel``) for :func:`~sketchrig_nb.video.track_curves` on a face.

    Lucas-Kanade follows a motion at the top level of its pyramid, 2^L
    times smaller, within half its window: the fewest levels (at least 2,
    at most 8) with ``(win_size // 2) * 2**L >= reach * width`` follow
    ``reach`` of the face's width a frame. A level more costs time and
    follows nothing a talking face does: a face 100 px wide gets 2 levels,
    one 300 px wide 3, one 600 px wide 4.

    Parameters
    ----------
    curves : dict name -> (k, 2) float, or sequence of (k, 2) float
        The frame-0 curves in pixels; the face's width is their horizontal extent.
    win_size : int
        The flow's window (pixels), as ``track_curves``'.
    reach : float
        The motion a frame to follow, as a fraction of that width (> 0).

    Returns
    -------
    int

    Raises
    ------
    ValueError
        For no points, non-finite pixels, a window under 3 px or a reach <= 0.
    """
    arrays = list(curves.values()) if hasattr(curves, "values") else list(curves)
    points = [as_float_array(c, "curves").reshape(-1, 2) for c in arrays]
    points = np.concatenate(points) if points else np.zeros((0, 2))
    if len(points) == 0 or not np.isfinite(points).all():
        raise InputError(f"curves must hold finite (k, 2) pixels, got {len(points)} point(s)"
                         + ("" if len(points) == 0 else " with NaN or infinite values"))
    win_size = as_whole(win_size, "win_size (pixels)", 3, 1000)
    reach = as_number(reach, "reach (fraction of the face's width)", low=0, low_open=True)
    width = float(np.ptp(points[:, 0]))
    levels = 2
    while (win_size // 2) * 2 ** levels < reach * width and levels < 8:
        levels += 1
    return levels


#: A shape is posed from the tracked curves only when it moves their vertices
#: by at least this fraction of what the strongest shape does.
MEASURABLE_FRACTION = 0.02


def measurable_shapes(rig, references, fraction: float = MEASURABLE_FRACTION) -> np.ndarray:
    """Indices of the blend shapes the reference curves can measure.

    A shape whose largest displacement of the curves' vertices (at its upper
    bound) is below ``fraction`` of the strongest shape's cannot be told from
    noise by those curves: ICT's brow shapes move the lips by 0.003 cm against
    the jaw's 4 cm. Left in the search they soak up tracking error and head
    motion and reach 1.0 (the issue's "untracked shapes"); left out they stay
    at rest. (d,) int64, sorted.
    """
    ids = np.unique(np.concatenate([np.asarray(c.corners).ravel() for c in references]))
    upper = np.abs(rig.bounds[:, 1] - rig.bounds[:, 0])
    reach = np.linalg.norm(rig.deltas[:, ids], axis=-1).max(axis=1) * upper
    return np.flatnonzero(reach >= fraction * reach.max())


#: How far (a fraction of the outer lips' height) the inner lips may pass through each other under one
#: shape before :func:`lip_crossing_shapes` calls it a corrective: mouthClose crosses by 0.83 on the demo
#: face and 2.1 on ICT, ICT's mouthShrugLower by 0.36; the next shapes by 0.06 or less.
LIP_CROSSING = 0.1


def lip_crossing_shapes(rig, landmark_vertices, tolerance: float = LIP_CROSSING) -> np.ndarray:
    """Indices of the blend shapes that, alone at their upper bound, push the lips through each other.

    Such a shape is a corrective, made to be used with another (ARKit's
    mouthClose closes the lips over an open jaw): alone, the inner upper
    lip (landmarks 61-63) passes below the inner lower lip (67-65) by more
    than ``tolerance`` of the outer lips' height at rest (51 to 57), a
    face no animator keeps. From the lips' outer curves alone, the pose
    cannot tell such a shape from lips pressed together, so
    :func:`animate_video` leaves them out of its search. (k,) int64, sorted.
    """
    if not hasattr(rig, "deltas"):
        raise InputError(f"lip_crossing_shapes needs a blend-shape rig, got {type(rig).__name__}")
    ids = as_landmark_ids(landmark_vertices, len(rig.rest_vertices))
    rest = rig.rest_vertices
    across = rest[ids[51]] - rest[ids[57]]
    height = float(np.linalg.norm(across))
    if height == 0:
        return np.zeros(0, dtype=np.int64)
    upper, lower = ids[[61, 62, 63]], ids[[67, 66, 65]]
    # A blend shape's motion is linear in its weight: its delta at the upper bound, per inner-lip pair.
    reach = rig.deltas[:, upper] * rig.bounds[:, 1, None, None] - rig.deltas[:, lower] * rig.bounds[:, 1, None, None]
    gaps = ((rest[upper] - rest[lower])[None] + reach) @ (across / height)
    return np.flatnonzero(gaps.min(axis=1) < -tolerance * height).astype(np.int64)


def posing_setup(rig, landmark_vertices, names, camera: Camera | None = None) -> tuple:
    """What posing a rig from video needs, fixed before the first frame (offline and live alike).

    Returns (camera, references, active): the mesh view (:func:`front_camera`
    unless given), the reference curves through the landmarks
    (:func:`landmark_references`, a dict name -> SurfaceCurve), and for a
    blend-shape rig the shapes searched: :func:`measurable_shapes` but not
    :func:`lip_crossing_shapes` ((k,) int64; None for other rigs).
    """
    camera = front_camera(rig, landmark_vertices) if camera is None else camera
    references = landmark_references(rig, camera, landmark_vertices, names)
    active = None
    if hasattr(rig, "deltas"):
        active = np.setdiff1d(measurable_shapes(rig, references.values()), lip_crossing_shapes(rig, landmark_vertices))
    return camera, references, active


def curve_names(curves) -> tuple:
    """``curves=`` of :func:`animate_video` as curve names: a :data:`CURVE_SETS` key or names; raises for others."""
    names = CURVE_SETS[curves] if isinstance(curves, str) and curves in CURVE_SETS else tuple(curves)
    if isinstance(curves, str) and curves not in CURVE_SETS:
        raise InputError(f"curves must be one of {sorted(CURVE_SETS)} or a list of {list(FEATURE_NAMES)}, "
                         f"got {curves!r}")
    unknown = [n for n in names if n not in FEATURE_NAMES]
    if unknown or not names:
        raise InputError(f"unknown curve names {unknown}; choose from {list(FEATURE_NAMES)}")
    return names


def animate_video(video, rig, curves="face", camera: Camera | None = None, landmark_vertices=None,
                  head_motion: str | None = "perspective", reference_frame: int | None = None, n_points: int = 16,
                  temporal_filter: dict | None = None, drift: str | None = "blend",
                  detector_gain=DETECTOR_GAIN, offsets: bool = True, progress: bool = False,
                  landmarks=None, **animate_options) -> VideoAnimation:
    """Animate a rig from a talking-face video with no hand-placed coordinates (§4).

    Parameters
    ----------
    video : Video, path or frames
    rig : Rig
        A face; its 68 landmark vertices: ``landmark_vertices`` ((68,) int),
        else ``rig.landmarks``, else found on it (:func:`rig_landmarks`).
    curves : {"face", "lips"} or sequence of str
        :data:`CURVE_SETS` (brows, lids, outer lips, chin; outer lips), or :data:`FEATURE_NAMES`.
    camera : Camera, optional
        The mesh view (:func:`front_camera` by default).
    head_motion : {"perspective", "auto", "similarity", "affine", "homography", None}
        ``"perspective"``: a rigid 3-D head fitted to the stable points and its
        motion removed; 2-D models of :func:`~sketchrig_nb.video.retarget`; None: raw eq. 8.
    reference_frame : int, optional
        The frame the rest mesh matches: :func:`neutral_frame`, :func:`closed_mouth_frame`.
    drift : {"blend", "landmarks", None}
        ``"blend"``: the detector on every frame fused with the flow at ``detector_gain``
        (``"auto"``: from the clip); ``"landmarks"``: its slow part; None: the flow alone.
    offsets : bool
        A free image translation a feature, so head motion left over does not open the jaw.
    temporal_filter : dict, optional
        One-Euro filter options for the tracks before eq. 8; off by default.
    landmarks : (F, 68, 2) float, optional
        Your own detector's landmarks (pixels, NaN: no face), used in place of dlib's.
    n_points, progress : int, bool
        Points tracked a curve; a progress bar.
    **animate_options
        For :func:`~sketchrig_nb.video.animate`; ``active``: :func:`measurable_shapes` but not
        :func:`lip_crossing_shapes` by default.

    Returns
    -------
    VideoAnimation

    Raises
    ------
    ImportError, ValueError
        Without the ``video`` extra; no face on the rig or frame 0; unknown curve names.
    """
    names = curve_names(curves)
    ids = rig_landmarks(rig) if landmark_vertices is None else landmark_vertices
    video = read_video(video)
    clock, cpu_clock = [time.perf_counter()], [time.process_time()]
    seconds, cpu_seconds = {}, {}

    def lap(name):
        clock.append(time.perf_counter())
        cpu_clock.append(time.process_time())
        seconds[name] = clock[-1] - clock[-2]
        cpu_seconds[name] = cpu_clock[-1] - cpu_clock[-2]

    if drift not in (None, "blend", "landmarks"):
        raise InputError(f"drift must be 'blend', 'landmarks' or None, got {drift!r}")
    if landmarks is not None:
        landmarks = as_float_array(landmarks, "landmarks")
        if landmarks.shape != (video.count, 68, 2):
            raise InputError(f"landmarks must be (F, 68, 2) = ({video.count}, 68, 2) pixels, got shape "
                             f"{landmarks.shape}")
        if np.isinf(landmarks).any():
            raise InputError("landmarks must be finite pixels, or NaN where no face was found; got inf")
    tracked = TRACKED_CURVES + tuple(n for n in names if n not in TRACKED_CURVES)
    if drift is None and landmarks is None:
        frame0, stable = automatic_curves(video, 0, names=tracked)
    else:
        landmarks = detect_landmarks(video, progress=progress) if landmarks is None else landmarks
        if not np.isfinite(landmarks[0]).all():
            raise InputError("no face found in frame 0; draw the curves by hand instead")
        frame0, stable = automatic_curves(video, 0, names=tracked, landmarks=landmarks[0])
    lap("detect")
    # With the detector holding the drift, the flow's own drift control (re-tracking every point from
    # frame 0) does the same job at the cost of a second optical flow per frame: it is skipped.
    tracks = track_curves(video, frame0, n_points=n_points, stable=stable, anchor=drift is None, progress=progress,
                          max_level=pyramid_levels(frame0))
    if drift is not None:
        detected = curves_from_landmarks(landmarks, n_points=n_points, fps=video.fps, names=tracks.names)
        tracks = (blend_landmarks(tracks, detected, detector_gain) if drift == "blend"
                  else fuse_landmarks(tracks, detected))
    if temporal_filter is not None:
        tracks = filter_tracks(tracks, **temporal_filter)
    # The eyes' rest is an open-eyed frame, the mouth's its most closed one (closed_mouth_frame);
    # a reference frame given is both.
    mouth_frame = closed_mouth_frame(tracks) if reference_frame is None else reference_frame
    if reference_frame is None:
        reference_frame = neutral_frame(tracks)
    lap("track")
    camera, references, default_active = posing_setup(rig, ids, names, camera)
    if head_motion == "perspective":
        tracks = stabilise_perspective(tracks, rig.rest_vertices[np.asarray(ids)], reference_frame)
        head_motion = None
    targets = retarget(tracks, reference_strokes(rig, camera, references), reference_frame=reference_frame,
                       head_motion=head_motion, curve_frames={n: mouth_frame for n in MOUTH_CURVES if n in names})
    lap("head_motion")
    if "active" not in animate_options and default_active is not None:
        animate_options["active"] = default_active
    shifts = None
    if offsets and isinstance(rig, BlendShapeRig) and not animate_options.get("constraints"):
        animation, shifts = animate_with_offsets(rig, camera, references, targets, feature_groups(names),
                                                 progress=progress, **animate_options)
    else:
        animation = animate(rig, camera, references, targets, progress=progress, **animate_options)
    lap("animate")
    return VideoAnimation(animation, tracks, targets, references, camera, int(reference_frame), int(mouth_frame),
                          seconds, shifts, cpu_seconds)

