"""Video-driven animation (paper §4).

Read a clip (:mod:`.reading`), follow feature curves through it (:mod:`.tracking`,
or import them from a landmark detector, :mod:`.landmarks`), carry their
frame-to-frame changes onto curves on the mesh (eq. 8, :mod:`.retargeting`),
and pose every frame (:mod:`.sequence`), giving an :class:`Animation`
(:mod:`.animation`). :mod:`.synthetic` renders test clips from known poses.
"""
from .animation import Animation, smooth_poses
from .landmarks import FEATURE_NAMES, LANDMARK_LAYOUTS, curves_from_landmarks
from .reading import Video, read_video
from .retargeting import RetargetedCurves, neutral_frame, reference_strokes, retarget
from .sequence import animate
from .synthetic import marked_colors, render_video
from .tracking import TrackedCurves, draw_tracks, track_curves

__all__ = ["Video", "read_video", "TrackedCurves", "track_curves", "draw_tracks", "curves_from_landmarks",
           "LANDMARK_LAYOUTS", "FEATURE_NAMES", "RetargetedCurves", "retarget", "reference_strokes",
           "neutral_frame", "animate", "Animation", "smooth_poses", "render_video", "marked_colors"]
