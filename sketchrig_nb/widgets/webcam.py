"""Webcam: the browser's camera as a live frame source in the kernel, with back-pressure.

A small anywidget (:mod:`._webcam_js` is the page's half) asks the browser
for the camera and sends downscaled frames to the kernel as binary buffers.
Each frame is acknowledged as the kernel takes it up, then decoded
(:func:`~sketchrig_nb.video.frames.decode_frame`) and handed to the
``on_frame`` callbacks. The page keeps at most one frame unacknowledged and
holds the newest frame captured meanwhile (dropping, and counting, older
ones), so a frame waits in the kernel for one frame's handling at most: a
slow kernel gets fewer frames, never a queue of stale ones. Acknowledged only after the callbacks, a frame
travelled only while the kernel sat idle, and a frame's trip (capture,
encoding, the websocket both ways, its handling) of a little over one
camera interval halved the rate.

Why anywidget: it is a small custom widget's convention today, ships its
front end as a prebuilt extension for JupyterLab 4, Notebook 7 and Voila,
and carries binary buffers both ways (``model.send`` / ``Widget.send``).
ipywebrtc, the older option, was last released in 2021.

Why JPEG by default: a 320x240 frame is about forty times smaller as JPEG
than as RGBA, and the bytes cost more than the encoding and decoding even on
one machine (measured: the site's Benchmarks page, *Live*); a remote server
would carry megabytes a second of RGBA. ``encoding="rgba"`` is there for
exact pixels.

The kernel holds no thread and no queue: a frame is handled in the comm's
message handler (on a kernel subshell's thread under JupyterLab 4 and
Notebook 7) and nothing stays pending once it returns. While the camera
runs, a check on the kernel's event loop says when the page goes quiet (see
:data:`SILENCE_SECONDS`); it is cancelled when the camera stops.

The latency figures assume the server sends kernel messages at once:
serve with :class:`~sketchrig_nb.demo_app.websocket.NoDelayWebsocketConnection`
(``sketchrig demo`` does), or each acknowledgement waits for the browser's delayed TCP acknowledgement.
"""
from __future__ import annotations

import asyncio
import threading
import time
import traceback
import uuid

import anywidget
import numpy as np
import traitlets

from .._timers import cancel_timer
from .._validation import InputError, as_number, as_whole
from ..video.frames import ENCODINGS, FrameCallbacks, decode_frame, latency_phrase
from ._webcam_js import ESM

__all__ = ["Webcam", "CAMERA_ERRORS", "SILENCE_SECONDS", "STAGES"]

#: Seconds without a message from a running camera's page after which the status says so: the page was
#: closed (Voila and JupyterLab close the kernel's websocket before a page's last message can go), its
#: tab is hidden (browsers stop a hidden tab's video frames), or the camera stalled.
SILENCE_SECONDS = 5.0

#: The parts of a frame's capture-to-acknowledgement the page times: from the camera's capture to the
#: page's frame callback, held while the last frame was in flight, encoding it, and from sending it to
#: its acknowledgement.
STAGES = ("camera", "wait", "encode", "trip")

#: The sentence for each error name ``getUserMedia`` rejects with (DOMException names).
CAMERA_ERRORS = {
    "NotAllowedError": "The browser refused the camera (permission denied): allow the camera for this page "
                       "in the browser's site settings, then press Start again.",
    "SecurityError": "The browser refused the camera (permission denied): allow the camera for this page "
                     "in the browser's site settings, then press Start again.",
    "NotFoundError": "No camera found: connect one (or check the browser may see it), then press Start again.",
    "OverconstrainedError": "No camera can give the frames asked for: try another width and height.",
    "NotReadableError": "The camera is there but could not be started: another program may be using it. "
                        "Close that program, then press Start again.",
    "AbortError": "The camera could not be started (the browser aborted): press Start again.",
    "InsecureContext": "This page may not use a camera: browsers allow it only on https:// pages and on "
                       "http://localhost or 127.0.0.1. Open the notebook from such an address.",
}


class Webcam(FrameCallbacks, anywidget.AnyWidget):
    """The browser's camera as frames in the kernel.

    Parameters
    ----------
    width, height : int
        Pixels of the frames sent to the kernel (the camera's picture is
        scaled to it); 320x240 by default, enough for the face's landmarks.
    fps : float
        Most frames captured per second.
    encoding : {"jpeg", "rgba"}
        How frames travel (see the module for why JPEG is the default).
    quality : float
        JPEG quality in (0, 1].

    Attributes
    ----------
    running : bool
        Whether the camera is wanted on (:meth:`start`, :meth:`stop`).
    status : str
        A sentence for what happened last: asking for the camera, on,
        refused, none found, stopped, page closed, a frame refused.
    frames_received : int
        Frames decoded and handed to the callbacks since the last start.
    frames_refused : int
        Frames whose buffer did not decode (the callbacks never saw them).
    frames_sent, frames_dropped, frames_lost, frames_missed : int
        The page's counts: frames sent; frames captured while one was in
        flight and replaced by a newer one before they could go; frames whose acknowledgement never came; frames
        the camera's video presented that the page never saw (its main
        thread busy between two frame callbacks).
    latency_median, latency_p95 : float or None
        Milliseconds from a frame's capture to its acknowledgement reaching
        the page (the kernel took it up), as the page measured them.
    mesh_latency_median, mesh_latency_p95 : float or None
        Milliseconds from a frame's capture to what was made from it
        reaching the page (see :meth:`mesh_shown`), as the page measured
        them; None until a consumer reports one.
    frames_shown : int
        Frames whose result the page reported received (:meth:`mesh_shown`).
    """

    _esm = ESM
    _instance = traitlets.Unicode("").tag(sync=True)
    running = traitlets.Bool(False).tag(sync=True)
    width = traitlets.Int(320).tag(sync=True)
    height = traitlets.Int(240).tag(sync=True)
    fps = traitlets.Float(25.0).tag(sync=True)
    encoding = traitlets.Enum(ENCODINGS, default_value="jpeg").tag(sync=True)
    quality = traitlets.Float(0.8).tag(sync=True)
    preview_width = traitlets.Int(160).tag(sync=True)
    status = traitlets.Unicode("Camera off: press Start (or call start()) to ask the browser for it.").tag(sync=True)
    camera_label = traitlets.Unicode("")
    frames_received = traitlets.Int(0)
    frames_refused = traitlets.Int(0)
    frames_sent = traitlets.Int(0)
    frames_dropped = traitlets.Int(0)
    frames_lost = traitlets.Int(0)
    frames_missed = traitlets.Int(0)
    latency_median = traitlets.Float(None, allow_none=True)
    latency_p95 = traitlets.Float(None, allow_none=True)
    mesh_latency_median = traitlets.Float(None, allow_none=True)
    mesh_latency_p95 = traitlets.Float(None, allow_none=True)
    frames_shown = traitlets.Int(0)

    def __init__(self, width: int = 320, height: int = 240, fps: float = 25.0, encoding: str = "jpeg",
                 quality: float = 0.8, **kwargs):
        width = as_whole(width, "width (pixels)", 16, 1920)
        height = as_whole(height, "height (pixels)", 16, 1080)
        fps = as_number(fps, "fps (frames per second)", low=0, low_open=True, high=120)
        quality = as_number(quality, "quality (JPEG, 0 to 1)", low=0, low_open=True, high=1)
        if encoding not in ENCODINGS:
            raise InputError(f"encoding must be one of {ENCODINGS}, got {encoding!r}")
        self._init_callbacks()
        self._lock = threading.RLock()  # a cell's start()/stop() and the comm's thread share the counts
        self._session = None
        self._heard = 0.0             # time.monotonic() of the page's last message
        self._silent = False
        self._watch = None            # (asyncio handle, loop) of the silence check, while running
        #: Medians (ms) of where capture-to-acknowledgement goes, by :data:`STAGES` (the page's figures).
        self.latency_stages = {}
        #: The traceback of the last callback that raised ('' if none did).
        self.last_error = ""
        super().__init__(width=width, height=height, fps=fps, encoding=encoding, quality=quality,
                         _instance=uuid.uuid4().hex, **kwargs)
        self.on_msg(self._on_message)

    def __repr__(self):
        return f"Webcam({self.width}x{self.height}, {self.fps:g} fps, {'on' if self.running else 'off'})"

    # ------------------------------------------------------------ control
    def start(self) -> None:
        """Ask the page for the camera; frames follow once the browser allows it."""
        with self._lock:
            if self.running:
                return
            self._clear_figures()
            self.status = "Asking the browser for the camera (a page must show this widget)..."
            self._heard, self._silent = time.monotonic(), False
            self.running = True
            self._arm_watch()

    def stop(self) -> None:
        """Turn the camera off; the page stops it and reports its last counts."""
        with self._lock:
            if not self.running:
                return
            self.running = False
            self.status = f"Stopped: {self._summary()}."

    def reset_figures(self) -> None:
        """Start the counts and the latency figures again (the page's and the kernel's), e.g. after a warm-up."""
        with self._lock:
            self._clear_figures()
            self.send({"type": "reset_figures"}, [])

    def mesh_shown(self, frame_id: int) -> None:
        """Tell the page that what was made from frame ``frame_id`` (a mesh) has reached it.

        Call it when the page reports it has the result (a Viewport's
        ``"shown"`` event): the page then counts the frame's latency from
        its capture to the screen (:attr:`mesh_latency_median`), which the
        acknowledgement alone cannot see when results go on their own
        back-pressure. The figure errs high by this message's way to the page.

        Raises
        ------
        InputError
            When ``frame_id`` is not an integer (nothing is sent).
        """
        if isinstance(frame_id, bool) or not isinstance(frame_id, (int, np.integer)):
            raise InputError(f"frame_id must be an integer frame id, got {frame_id!r}")
        with self._lock:
            if self.running and self._session is not None:
                self.send({"type": "shown", "session": self._session, "id": int(frame_id)}, [])

    def _clear_figures(self):
        self.frames_received = self.frames_refused = self.frames_shown = 0
        self.frames_sent = self.frames_dropped = self.frames_lost = self.frames_missed = 0
        self.latency_median = self.latency_p95 = None
        self.mesh_latency_median = self.mesh_latency_p95 = None
        self.latency_stages = {}

    # ------------------------------------------------------------ messages
    def _on_message(self, widget, content, buffers):
        """Handle one custom message from the page (a frame, a start, a stop, an error)."""
        if not isinstance(content, dict):
            return
        kind = content.get("type")
        handler = {"frame": self._on_frame_message, "started": self._on_started, "stopped": self._on_stopped,
                   "error": self._on_camera_error}.get(kind)
        if handler is not None:
            with self._lock:
                self._heard = time.monotonic()
                if self._silent and kind == "frame":
                    self._silent = False
                    self.status = f"Camera on again: {self.width}x{self.height} frames at up to {self.fps:g} fps."
                handler(content, buffers or [])

    @traitlets.observe("running")
    def _on_running(self, change):
        # Before anyone hears of the stop (this observer is the widget's own, the first called):
        # no check stays scheduled, and no frame of the page's camera session is taken any more.
        if not change["new"]:
            self._session = None
            self._disarm_watch()

    # ------------------------------------------------------------ silence
    def _arm_watch(self):
        """Check for silence five times per SILENCE_SECONDS on the running event loop (none in a script: no check)."""
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return
        self._disarm_watch()
        self._watch = (loop.call_later(SILENCE_SECONDS / 5, self._check_silence), loop)

    def _disarm_watch(self):
        if self._watch is None:
            return
        handle, loop = self._watch
        self._watch = None
        cancel_timer(handle, loop)

    def _check_silence(self):
        with self._lock:
            self._watch = None
            if not self.running:
                return
            quiet = time.monotonic() - self._heard
            if quiet >= SILENCE_SECONDS and not self._silent:
                self._silent = True
                self.status = (f"No frames from the page for {quiet:.1f} s: the page was closed or hidden, "
                               f"or the camera stalled ({self._summary()} so far).")
            self._arm_watch()

    def _on_started(self, content, buffers):
        if not self.running:
            return
        self._session = content.get("session")
        self.camera_label = str(content.get("label") or "")
        name = f" ({self.camera_label})" if self.camera_label else ""
        self.status = f"Camera on{name}: {self.width}x{self.height} frames at up to {self.fps:g} fps."

    def _on_camera_error(self, content, buffers):
        name = str(content.get("name") or "Error")
        sentence = CAMERA_ERRORS.get(name, f"The camera could not be opened ({name}: "
                                           f"{content.get('message', '')}); press Start to try again.")
        self.running = False
        self.status = sentence

    def _on_stopped(self, content, buffers):
        self._take_stats(content.get("stats"))
        if content.get("reason") == "closed":
            was = self.running
            self.running = False
            if was:
                self.status = f"The page was closed: the camera is off after {self._summary()}."
            return
        if content.get("reason") == "ended":
            self.running = False
            self.status = f"The camera stopped on its own (unplugged or taken by another program) after " \
                          f"{self._summary()}."
            return
        if not self.running:
            self.status = f"Stopped: {self._summary()}."

    def _on_frame_message(self, content, buffers):
        frame_id = content.get("id")
        # First: the page's next frame travels while this one is handled, and waits in the kernel
        # for this handler at most (the kernel takes one message at a time).
        self.send({"type": "ack", "session": content.get("session"), "id": frame_id}, [])
        try:
            if not self.running or content.get("session") != self._session:
                return  # a frame sent before a stop or by another page's camera: nobody asked for it
            self._take_stats(content.get("stats"))
            image = self._decode(content, buffers)
            try:
                self._deliver(image, int(frame_id), float(content.get("captured", 0.0)))
            except Exception as error:  # noqa: BLE001 - reported in the status, the camera keeps running
                self.last_error = traceback.format_exc()
                self.status = f"The frame callback raised {type(error).__name__}: {error} (frame {frame_id})."
                return
            self.frames_received += 1
        except InputError as error:
            self.frames_refused += 1
            self.status = f"Frame {frame_id!r} was refused, nothing changed: {error}."

    def _decode(self, content, buffers):
        if not isinstance(content.get("id"), int) or isinstance(content.get("id"), bool):
            raise InputError(f"a frame's id must be an integer, got {content.get('id')!r}")
        if len(buffers) != 1:
            raise InputError(f"a frame must come with one buffer, got {len(buffers)}")
        return decode_frame(buffers[0], content.get("width"), content.get("height"), content.get("encoding"))

    def _take_stats(self, stats):
        """Copy the page's counts and latencies (milliseconds) into the traits."""
        if not isinstance(stats, dict):
            return
        stages = stats.get("stages")
        if isinstance(stages, dict):
            self.latency_stages = {key: float(value) for key, value in stages.items()
                                   if key in STAGES and isinstance(value, (int, float)) and not isinstance(value, bool)}
        for key, trait in (("sent", "frames_sent"), ("dropped", "frames_dropped"), ("lost", "frames_lost"),
                           ("missed", "frames_missed"), ("shown", "frames_shown")):
            value = stats.get(key)
            if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
                setattr(self, trait, value)
        for key, trait in (("median", "latency_median"), ("p95", "latency_p95"),
                           ("mesh_median", "mesh_latency_median"), ("mesh_p95", "mesh_latency_p95")):
            value = stats.get(key)
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0:
                setattr(self, trait, float(value))

    def _summary(self) -> str:
        text = f"{self.frames_received} frame(s) received, {self.frames_dropped} dropped in the page"
        if self.mesh_latency_median is not None:
            return text + latency_phrase("capture to screen", self.mesh_latency_median, self.mesh_latency_p95)
        return text + latency_phrase("latency", self.latency_median, self.latency_p95)
