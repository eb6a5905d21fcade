"""The Webcam widget's kernel side without a browser: messages in, callbacks, acknowledgements out."""
from __future__ import annotations

import asyncio
import threading

import cv2
import numpy as np
import pytest

from sketchrig_nb._validation import InputError
from sketchrig_nb.video.frames import decode_frame, latency_summary
from sketchrig_nb.widgets import Webcam
from sketchrig_nb.widgets import webcam as webcam_module
from sketchrig_nb.widgets.webcam import CAMERA_ERRORS


class Page:
    """Plays the page's half: sends the messages its JS sends, keeps what the kernel sends back."""

    def __init__(self, webcam, session="page-1"):
        self.webcam, self.session, self.replies = webcam, session, []
        webcam.send = lambda content, buffers=None: self.replies.append(content)
        self.next_id = 0

    def message(self, content, buffers=()):
        self.webcam._on_message(self.webcam, content, list(buffers))

    def started(self):
        self.message({"type": "started", "session": self.session, "label": "Fake camera"})

    def frame(self, image=None, encoding="jpeg", frame_id=None, stats=None, buffers=None, **content):
        if image is None:
            image = frame_image(self.next_id)
        height, width = image.shape[:2]
        if buffers is None:
            if encoding == "jpeg":
                buffers = [memoryview(cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes())]
            else:
                rgba = np.dstack([image[:, :, ::-1], np.full(image.shape[:2], 255, np.uint8)])
                buffers = [memoryview(rgba.tobytes())]
        frame_id = self.next_id if frame_id is None else frame_id
        message = {"type": "frame", "session": self.session, "id": frame_id, "captured": self.next_id / 25,
                   "width": width, "height": height, "encoding": encoding, "stats": stats or {}}
        message.update(content)
        self.next_id += 1
        self.message(message, buffers)
        return frame_id


def frame_image(seed, width=320, height=240):
    """A smooth picture (JPEG keeps it within a few levels) that differs from seed to seed."""
    y, x = np.mgrid[0:height, 0:width]
    image = np.stack([(x + 7 * seed) % 256, (y + 3 * seed) % 256, np.full_like(x, 40 + seed % 100)], axis=2)
    return image.astype(np.uint8)


@pytest.fixture
def camera():
    webcam = Webcam()
    page = Page(webcam)
    received = []
    webcam.on_frame(lambda image, frame_id, captured: received.append((image.copy(), frame_id, captured)))
    webcam.start()
    page.started()
    return webcam, page, received


def test_a_frame_is_acknowledged_as_it_is_taken_up_then_decoded_and_handed_to_the_callback(camera):
    webcam, page, received = camera
    order = []
    webcam.on_frame(lambda image, frame_id, captured: order.append(("callback", len(page.replies))))
    image = frame_image(3)
    page.frame(image, encoding="rgba")
    (got, frame_id, captured), = received
    assert got.shape == (240, 320, 3) and got.dtype == np.uint8 and np.array_equal(got, image)  # BGR kept
    assert frame_id == 0 and captured == 0.0
    assert order == [("callback", 1)]                      # the page's next frame travels meanwhile
    assert page.replies == [{"type": "ack", "session": "page-1", "id": 0}]
    assert webcam.frames_received == 1 and webcam.frames_refused == 0
    page.frame(frame_image(4), encoding="jpeg")
    assert np.abs(received[-1][0].astype(int) - frame_image(4)).mean() < 3  # JPEG, within a few levels
    assert [reply["id"] for reply in page.replies] == [0, 1]


def test_the_pages_counts_and_latencies_become_traits(camera):
    webcam, page, _ = camera
    page.frame(stats={"sent": 7, "dropped": 2, "lost": 0, "median": 18.5, "p95": 40.25})
    assert (webcam.frames_sent, webcam.frames_dropped, webcam.frames_lost) == (7, 2, 0)
    assert (webcam.latency_median, webcam.latency_p95) == (18.5, 40.25)
    page.frame(stats={"sent": "many", "median": -1, "p95": None})  # nonsense is ignored, not stored
    assert webcam.frames_sent == 7 and webcam.latency_median == 18.5
    webcam.reset_figures()                                   # after a warm-up: the page starts its figures again
    assert page.replies[-1] == {"type": "reset_figures"}
    assert webcam.frames_received == webcam.frames_sent == 0 and webcam.latency_median is None


@pytest.mark.parametrize("change, expected", [
    ({"buffers": [memoryview(b"not a jpeg")]}, "not a JPEG image"),
    ({"buffers": [memoryview(b"")]}, "not a JPEG image"),
    ({"buffers": []}, "one buffer, got 0"),
    ({"encoding": "rgba", "buffers": [memoryview(b"\0" * 100)]}, "must be 307200 bytes, got 100"),
    ({"encoding": "png"}, "encoding must be one of"),
    ({"width": 0}, "positive integer width and height"),
    ({"height": "240"}, "positive integer width and height"),
    ({"frame_id": "seven"}, "id must be an integer"),
    ({"width": 160}, "should be 160x240, got 320x240"),
])
def test_a_bad_frame_gets_a_sentence_changes_nothing_and_is_still_acknowledged(camera, change, expected):
    webcam, page, received = camera
    page.frame()
    before = (webcam.frames_received, len(received))
    buffers = change.pop("buffers", None)
    frame_id = page.frame(buffers=buffers, **change)
    assert (webcam.frames_received, len(received)) == before
    assert webcam.frames_refused == 1
    assert expected in webcam.status and "refused, nothing changed" in webcam.status
    assert page.replies[-1] == {"type": "ack", "session": "page-1", "id": frame_id}  # the page is never stuck
    page.frame()                                             # and the next good frame goes through
    assert webcam.frames_received == before[0] + 1


def test_a_callback_that_raises_is_reported_acknowledged_and_the_camera_keeps_going(camera):
    webcam, page, received = camera

    def broken(image, frame_id, captured):
        raise RuntimeError("the rig is gone")

    webcam.on_frame(broken)
    page.frame()
    assert "RuntimeError: the rig is gone" in webcam.status and "Traceback" in webcam.last_error
    assert page.replies[-1]["id"] == 0 and webcam.running
    webcam.on_frame(broken, remove=True)
    page.frame()
    assert webcam.frames_received == 1 and len(received) == 2


def test_frames_of_another_session_or_after_a_stop_are_acknowledged_but_not_delivered(camera):
    webcam, page, received = camera
    page.frame(session="another-page")
    assert received == [] and page.replies[-1]["session"] == "another-page"
    webcam.stop()
    page.frame()
    assert received == [] and len(page.replies) == 2


@pytest.mark.parametrize("name", sorted(CAMERA_ERRORS))
def test_every_camera_error_has_its_sentence_and_leaves_the_camera_off(name):
    webcam = Webcam()
    page = Page(webcam)
    webcam.start()
    page.message({"type": "error", "name": name, "message": "..."})
    assert webcam.status == CAMERA_ERRORS[name] and not webcam.running
    assert "press Start again" in CAMERA_ERRORS["NotAllowedError"] and "No camera" in CAMERA_ERRORS["NotFoundError"]


def test_an_unknown_camera_error_names_itself():
    webcam = Webcam()
    page = Page(webcam)
    webcam.start()
    page.message({"type": "error", "name": "WeirdError", "message": "the lens fell off"})
    assert "WeirdError: the lens fell off" in webcam.status and not webcam.running


def test_stop_restart_and_a_closed_page_say_what_happened_and_leave_nothing_behind(camera):
    webcam, page, received = camera
    threads = threading.active_count()
    page.frame(stats={"sent": 1, "dropped": 0, "median": 12.0, "p95": 12.0})
    webcam.stop()
    assert not webcam.running and webcam.status.startswith("Stopped: 1 frame(s) received, 0 dropped")
    page.message({"type": "stopped", "reason": "stopped", "session": "page-1",
                  "stats": {"sent": 1, "dropped": 3, "median": 12.0, "p95": 14.0}})
    assert webcam.status.startswith("Stopped") and webcam.frames_dropped == 3
    webcam.start()                                           # a restart: counts start again
    assert webcam.running and webcam.frames_received == 0 and "Asking the browser" in webcam.status
    page.session = "page-2"
    page.started()
    page.frame()
    page.message({"type": "stopped", "reason": "closed", "session": "page-2", "stats": {}})
    assert not webcam.running and webcam.status.startswith("The page was closed: the camera is off after 1 frame")
    assert threading.active_count() == threads               # no thread was started
    assert webcam._session is None


def test_a_camera_that_ends_on_its_own_says_so(camera):
    webcam, page, _ = camera
    page.message({"type": "stopped", "reason": "ended", "session": "page-1", "stats": {}})
    assert not webcam.running and "stopped on its own" in webcam.status


@pytest.mark.parametrize("kwargs, expected", [
    ({"width": 8}, "width (pixels) must be a whole number in 16..1920, got 8"),
    ({"fps": 0}, "fps (frames per second) must lie in (0, 120]"),
    ({"encoding": "webp"}, "encoding must be one of ('jpeg', 'rgba'), got 'webp'"),
    ({"quality": 2}, "quality (JPEG, 0 to 1) must lie in (0, 1]"),
])
def test_bad_options_are_refused_in_a_sentence(kwargs, expected):
    with pytest.raises(ValueError, match=expected.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")
                       .replace("]", r"\]")):
        Webcam(**kwargs)


def test_on_frame_refuses_what_is_not_callable():
    with pytest.raises(TypeError, match="callback must be callable, got int"):
        Webcam().on_frame(3)


def test_decode_frame_round_trips_rgba_exactly():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    rgba = np.dstack([image[:, :, ::-1], rng.integers(0, 256, (24, 32), dtype=np.uint8)])
    assert np.array_equal(decode_frame(rgba.tobytes(), 32, 24, "rgba"), image)
    with pytest.raises(TypeError, match="bytes-like buffer, got list"):
        decode_frame([1, 2, 3], 1, 1, "rgba")


def test_latency_summary():
    assert latency_summary([]) == (None, None)
    median, p95 = latency_summary([10.0, 20.0, 30.0, np.nan])
    assert median == 20.0 and 20.0 < p95 <= 30.0


def test_a_page_gone_silent_is_said_and_frames_coming_back_are_too(monkeypatch):
    """Voila and JupyterLab close the websocket before a closing page's last message: silence tells."""
    monkeypatch.setattr(webcam_module, "SILENCE_SECONDS", 0.2)
    webcam = Webcam()
    page = Page(webcam)

    async def session():
        webcam.start()
        page.started()
        page.frame()
        await asyncio.sleep(0.4)
        silent = webcam.status
        page.frame()
        back = webcam.status
        webcam.stop()
        await asyncio.sleep(0.3)
        return silent, back

    silent, back = asyncio.run(session())
    assert silent.startswith("No frames from the page for 0.") and "the page was closed or hidden" in silent, silent
    assert "1 frame(s) received" in silent and webcam.running is False
    assert back.startswith("Camera on again") and webcam._watch is None
    assert webcam.status.startswith("Stopped: 2 frame(s) received")


def test_mesh_shown_tells_the_page_which_frame_reached_it_and_the_page_figures_come_back(camera):
    webcam, page, received = camera
    page.frame()
    webcam.mesh_shown(0)
    assert page.replies[-1] == {"type": "shown", "session": "page-1", "id": 0}
    replies = len(page.replies)
    with pytest.raises(InputError, match="frame_id must be an integer frame id, got '0'"):
        webcam.mesh_shown("0")
    assert len(page.replies) == replies                      # nothing sent
    page.frame(stats={"shown": 1, "mesh_median": 70.0, "mesh_p95": 120.0, "missed": 3,
                      "stages": {"camera": 8.0, "encode": 3.5, "trip": 6.0, "other": "x"}})
    assert webcam.frames_shown == 1 and webcam.frames_missed == 3
    assert (webcam.mesh_latency_median, webcam.mesh_latency_p95) == (70.0, 120.0)
    assert webcam.latency_stages == {"camera": 8.0, "encode": 3.5, "trip": 6.0}
    webcam.stop()
    assert "capture to screen median 70 ms (p95 120 ms)" in webcam.status
    replies = len(page.replies)
    webcam.mesh_shown(1)                                      # stopped: no page session to tell
    assert page.replies[replies:] == []
