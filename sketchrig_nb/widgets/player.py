"""Player: an Animation on the face beside the video it came from (paper §4, Figure 14).

A ``Play`` widget ticks in the browser at the animation's frame rate and
moves a frame slider; each frame shows ``rig.deform(animation.x[frame])`` in
a :class:`Viewport` and the video frame with its tracked curves drawn
(:func:`sketchrig_nb.video.draw_tracks`). Both pictures are throttled
(latest frame wins), so a slow page skips frames instead of falling behind.
"""
from __future__ import annotations

import html
import io

import ipywidgets as widgets
import numpy as np
import traitlets

from .._validation import InputError, InputTypeError, as_number
from ..camera import Camera, as_camera
from ..rigs.base import Rig
from ..video import Animation, TrackedCurves, Video, draw_tracks
from ._events import Throttle
from ._tool import ToolBase
from .viewport import Viewport, default_camera

__all__ = ["Player"]


def _jpeg(rgb: np.ndarray, quality: int = 85) -> bytes:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(rgb).save(buffer, format="JPEG", quality=quality)
    return buffer.getvalue()


class Player(ToolBase):
    """Play an animation on a rig, next to its video and tracked curves.

    Parameters
    ----------
    rig : Rig
        The rig the animation poses (same parameter names).
    animation : Animation
        One pose per frame, ``x`` (F, d), at ``fps``.
    video : Video, optional
        The source video (F frames); shown beside the face.
    tracks : TrackedCurves, optional
        Curves tracked through the video, drawn over its frames.
    camera : Camera, optional
    width, height : int
        Size of the 3D view in pixels; the video is shown at the same height.
    fps : float, optional
        Playback rate; the animation's by default.

    Attributes
    ----------
    frame : int
        The frame shown; assign to seek.
    """

    frame = traitlets.Int(0)

    def __init__(self, rig: Rig, animation: Animation, video: Video | None = None,
                 tracks: TrackedCurves | None = None, camera: Camera | None = None, width: int = 480,
                 height: int = 360, fps: float | None = None, antialias: bool = True, **kwargs):
        self._check(rig, animation, video, tracks)
        self.rig, self.animation, self.video, self.tracks = rig, animation, video, tracks
        self.fps = animation.fps if fps is None else as_number(fps, "fps (frames per second)", low=0, low_open=True)
        vertices = rig.deform(animation.x[0])
        camera = as_camera(camera) if camera is not None else default_camera(rig.rest_vertices, width, height)
        self.viewport = Viewport(vertices, rig.faces, camera, width, height, antialias=antialias)
        self.viewport.mode = "view"  # nothing to sketch: the pointer orbits
        self.image = widgets.Image(format="jpeg", layout=widgets.Layout(height=f"{height}px", width="auto"))
        self._image_push = Throttle(self._push_image, 1.0 / self.fps)
        self._build_status()
        self._build_controls()
        body = [self.viewport] + ([self.image] if video is not None else [])
        super().__init__(children=[widgets.HBox([self.play, self.slider, self.readout]), self.help,
                                   widgets.HBox(body, layout=widgets.Layout(align_items="flex-start",
                                                                             flex_flow="row wrap")),
                                   self.status, self.output], **kwargs)
        self.help.value = "Press play, or drag the slider; drag the face to orbit."
        self._show(0, flush=True)

    @staticmethod
    def _check(rig, animation, video, tracks):
        if not isinstance(rig, Rig):
            raise InputTypeError(f"rig must be a Rig, got {type(rig).__name__}")
        if not isinstance(animation, Animation):
            raise InputTypeError(f"animation must be an Animation (see sketchrig_nb.animate), "
                            f"got {type(animation).__name__}")
        if tuple(rig.names) != tuple(animation.names):
            raise InputError("the animation was made for a rig with other parameters: "
                             f"{list(animation.names)[:5]}... vs {list(rig.names)[:5]}...")
        frames = animation.n_frames
        if video is not None and video.count != frames:
            raise InputError(f"the video has {video.count} frames but the animation {frames}: pass the video it "
                             "was made from")
        if tracks is not None and tracks.n_frames != frames:
            raise InputError(f"the tracks have {tracks.n_frames} frames but the animation {frames}")

    def _build_controls(self):
        last = self.animation.n_frames - 1
        self.play = widgets.Play(value=0, min=0, max=last, step=1, interval=max(1, int(round(1000 / self.fps))),
                                 repeat=True, description="play")
        self.slider = widgets.IntSlider(value=0, min=0, max=last, description="frame",
                                        continuous_update=True, layout=widgets.Layout(width="420px"))
        # The browser ticks the slider itself; the kernel only hears the values.
        widgets.jslink((self.play, "value"), (self.slider, "value"))
        traitlets.link((self.slider, "value"), (self, "frame"))
        self.readout = widgets.HTML()

    @traitlets.validate("frame")
    def _validate_frame(self, proposal):
        frame = int(proposal["value"])
        if not 0 <= frame < self.animation.n_frames:
            raise traitlets.TraitError(f"frame must be in 0..{self.animation.n_frames - 1}, got {frame}")
        return frame

    @traitlets.observe("frame")
    def _on_frame(self, change):
        with self.guarded():
            self._show(change["new"])

    def _show(self, frame, flush=False):
        self.viewport.set_vertices(self.rig.deform(self.animation.x[frame]), flush=flush)
        if self.video is not None:
            self._image_push(frame)
            if flush:
                self._image_push.flush()
        self.readout.value = self._describe(frame)

    def _describe(self, frame) -> str:
        a = self.animation
        flags = [name for name, on in (("lost curves", a.lost[frame]), ("not posed", a.failed[frame])) if on]
        text = (f"{frame / self.fps:6.2f} s &nbsp; energy {a.energy[frame]:.3g} &nbsp; "
                f"{a.pixel_error[frame]:.2f} px")
        return text + (f' &nbsp; <span style="color:#b00020">{html.escape(", ".join(flags))}</span>' if flags else "")

    def frame_image(self, frame: int) -> np.ndarray:
        """The video frame (H, W, 3) RGB with its tracked curves drawn."""
        bgr = self.video.frames[frame]
        if self.tracks is not None:
            bgr = draw_tracks(bgr, self.tracks, frame)
        return np.ascontiguousarray(bgr[..., ::-1])

    def _push_image(self, frame):
        self.image.value = _jpeg(self.frame_image(frame))

    def flush(self):
        """Deliver throttled updates now (scripts and tests)."""
        self.viewport.flush()
        self._image_push.flush()
