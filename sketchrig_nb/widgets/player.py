"""Player: an Animation on the face beside the video it came from (paper §4, Figure 14).

A ``Play`` widget ticks in the browser at the animation's frame rate and
moves a frame slider; each frame shows ``rig.deform(animation.x[frame])`` in
a :class:`Viewport` and the video frame with its tracked curves drawn
(:func:`sketchrig_nb.video.draw_tracks`). Both pictures are throttled
(latest frame wins).

A busy page runs its timers late (under software WebGL each frame costs it
a good part of a second's budget), so by default the Player keeps real time itself: the Play
widget is then only the play, pause and repeat buttons, and the kernel's
clock moves the frame slider to the frame the wall clock has reached,
dropping the frames in between. After each pass it says how many frames
never reached the page. ``realtime=False`` lets the Play widget tick every
frame, however long that takes.
"""
from __future__ import annotations

import asyncio
import html
import io
import time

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

#: The Play widget's interval (ms) when the kernel keeps the clock: it never ticks on its own.
_NEVER_MS = 10 ** 9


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
    realtime : bool
        Keep to the wall clock, dropping frames the page cannot draw in time.

    Attributes
    ----------
    frame : int
        The frame shown; assign to seek.
    dropped : int
        Frames skipped to keep real time in the current (or last) pass.
    last_pass : dict or None
        The last pass played through: ``frames`` in the clip, ``shown``,
        ``dropped``, and ``seconds`` of wall time from play to its last frame.
    """

    frame = traitlets.Int(0)
    dropped = traitlets.Int(0)

    def __init__(self, rig: Rig, animation: Animation, video: Video | None = None,
                 tracks: TrackedCurves | None = None, camera: Camera | None = None, width: int = 480,
                 height: int = 360, fps: float | None = None, antialias: bool = True, realtime: bool = True,
                 **kwargs):
        self._check(rig, animation, video, tracks)
        self.rig, self.animation, self.video, self.tracks = rig, animation, video, tracks
        self.fps = animation.fps if fps is None else as_number(fps, "fps (frames per second)", low=0, low_open=True)
        self.realtime = bool(realtime)
        self.last_pass = None
        self._pass = None   # (wall time, frame) the pass started at, and the frames shown since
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
        # When the kernel keeps the clock, the page's Play widget never steps (step 0, an interval of days):
        # its first step on play would reach the kernel before the play itself, and start the pass late.
        interval = _NEVER_MS if self.realtime else max(1, int(round(1000 / self.fps)))
        self.play = widgets.Play(value=0, min=0, max=last, step=0 if self.realtime else 1, interval=interval,
                                 repeat=True, description="play")
        self.slider = widgets.IntSlider(value=0, min=0, max=last, description="frame",
                                        continuous_update=True, layout=widgets.Layout(width="420px"))
        # The browser ticks the slider itself; the kernel only hears the values.
        widgets.jslink((self.play, "value"), (self.slider, "value"))
        traitlets.link((self.slider, "value"), (self, "frame"))
        self.play.observe(self._on_playing, names="playing")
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
            frame = change["new"]
            if self._pass is not None and not self.realtime and frame < change["old"]:
                self._end_pass(change["old"])          # the Play widget wrapped round: a pass is over
                self._start_pass(frame)
            self._show(frame)

    # ------------------------------------------------------------ real time
    def _on_playing(self, change):
        with self.guarded():
            if change["new"]:
                self._start_pass(0 if self.frame == self.animation.n_frames - 1 else self.frame)
                if self.realtime:
                    self.tick()
            elif self._pass is not None:
                self._end_pass(self.frame)

    def _start_pass(self, frame):
        self._pass = {"started": time.perf_counter(), "first": frame, "sent": self.viewport.sent, "timer": None}
        self.dropped = 0

    def tick(self) -> None:
        """Show the frame the wall clock has reached and schedule the next (the kernel's clock while playing)."""
        record = self._pass
        if record is None or not self.play.playing:
            return
        elapsed = time.perf_counter() - record["started"]
        last = self.animation.n_frames - 1
        due = record["first"] + int(elapsed * self.fps)
        if due > last:                                 # the clip's last frame has had its time
            self._end_pass(last)
            if self.play.repeat:
                self._start_pass(0)
                self.frame = 0
                self._schedule(1.0 / self.fps)
            else:
                self.play.playing = False
            return
        if due != self.frame:
            self.frame = due
        self._schedule(record["started"] + (due + 1 - record["first"]) / self.fps - time.perf_counter())

    def _schedule(self, wait):
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return  # no event loop (a script or a test): call tick() yourself
        self._pass["timer"] = loop.call_later(max(wait, 0.001), lambda: self._run(self.tick))

    def _run(self, action):
        with self.guarded():
            action()

    def _end_pass(self, last):
        """A pass is over (its last frame's time passed, or play stopped): say what reached the page."""
        record, self._pass = self._pass, None
        if record["timer"] is not None:
            record["timer"].cancel()
        self.viewport.flush()
        first = record["first"]
        frames = last - first + 1
        self.dropped = max(frames - (self.viewport.sent - record["sent"]), 0)
        seconds = time.perf_counter() - record["started"]
        self.last_pass = {"frames": frames, "shown": frames - self.dropped, "dropped": self.dropped,
                          "seconds": seconds}
        self.say(self._pass_sentence(first, last, seconds))

    def _pass_sentence(self, first, last, seconds) -> str:
        frames = last - first + 1
        if first == 0 and last == self.animation.n_frames - 1:
            what = f"Played the {frames / self.fps:.1f} s clip in {seconds:.1f} s"
        else:
            what = f"Played frames {first} to {last} in {seconds:.1f} s"
        if not self.realtime:
            return f"{what}, frame by frame."
        if not self.dropped:
            return f"{what}, in real time, dropping no frame."
        return (f"{what}, in real time: {self.dropped} of {frames} frames were dropped "
                "(the page could not draw them in time).")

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
