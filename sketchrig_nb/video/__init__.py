"""Video-driven animation (paper §4).

Read a clip (:mod:`.reading`), follow feature curves through it (:mod:`.tracking`,
or import them from a landmark detector, :mod:`.landmarks`), carry their
frame-to-frame changes onto curves on the mesh (eq. 8, :mod:`.retargeting`),
and pose every frame (:mod:`.sequence`), giving an :class:`Animation`
(:mod:`.animation`). :mod:`.synthetic` renders test clips from known poses.
:mod:`.detect` places the curves with an offline landmark detector (the
``video`` extra), :mod:`.head_motion` removes the head's motion before eq. 8,
:mod:`.filters` holds the flow's drift with the detector, :mod:`.offsets`
poses each feature with a free image shift, :mod:`.auto` chains it all
(:func:`animate_video`), :mod:`.batch` runs it on many clips, on any
executor (:func:`animate_clips`), and :mod:`.live` runs the same steps one
frame at a time as a camera sends them (:class:`LivePipeline`).
:mod:`.clip_source` plays a clip to live callbacks as a camera would
(:class:`ClipSource`), decoding what pages send with :mod:`.frames`;
:mod:`.corrections` and :mod:`.recording` are what a puppet session adds.
"""
from .animation import Animation, smooth_poses
from .auto import (
    CURVE_SETS,
    ICT_VIDEO_FIFTEEN,
    VideoAnimation,
    animate_video,
    front_camera,
    landmark_references,
    lip_crossing_shapes,
    measurable_shapes,
    rig_landmarks,
)
from .batch import ClipResult, animate_clips, write_animation
from .clip_source import ClipSource
from .detect import STABLE_LANDMARKS_68, automatic_curves, detect_landmarks, detector_available
from .filters import blend_landmarks, filter_tracks, one_euro
from .head_motion import HEAD_MODELS, fit_head_motion, remove_head_motion
from .landmarks import FEATURE_NAMES, LANDMARK_LAYOUTS, curves_from_landmarks, inner_lip_gap
from .live import LivePipeline, LiveStep
from .mesh_landmarks import MeshLandmarks, find_landmarks
from .offsets import animate_with_offsets
from .reading import Video, read_video
from .retargeting import RetargetedCurves, closed_mouth_frame, neutral_frame, reference_strokes, retarget
from .sequence import animate
from .synthetic import marked_colors, render_video
from .tracking import TrackedCurves, draw_tracks, track_curves

__all__ = ["Video", "read_video", "TrackedCurves", "track_curves", "draw_tracks", "curves_from_landmarks",
           "LANDMARK_LAYOUTS", "FEATURE_NAMES", "RetargetedCurves", "retarget", "reference_strokes",
           "neutral_frame", "closed_mouth_frame", "animate", "Animation", "smooth_poses", "render_video",
           "marked_colors",
           "detector_available", "detect_landmarks", "automatic_curves", "STABLE_LANDMARKS_68",
           "HEAD_MODELS", "fit_head_motion", "remove_head_motion",
           "animate_video", "VideoAnimation", "CURVE_SETS", "front_camera", "landmark_references",
           "measurable_shapes", "ICT_VIDEO_FIFTEEN", "one_euro", "filter_tracks", "blend_landmarks",
           "animate_with_offsets", "rig_landmarks", "lip_crossing_shapes", "find_landmarks", "MeshLandmarks",
           "animate_clips",
           "ClipResult", "write_animation", "LivePipeline", "LiveStep", "inner_lip_gap", "ClipSource"]
