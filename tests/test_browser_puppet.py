"""Live puppeteering in a real browser: Chromium's fake camera fed from a GRID clip, the ICT face following it.

The clip (``$SKETCHRIG_DATA/grid/bbaf2n.mpg``) is written at test time as a
320x240 ``.y4m``, which Chromium plays as its camera
(``--use-fake-device-for-media-stream --use-file-for-fake-video-capture``).
The PuppetTool page (``tests/browser_app/puppet.ipynb``, served by Voila as
``sketchrig demo`` serves) is started with its *Start* button; the test
checks that frames reach the kernel and are posed, that the face's lip gap
follows the offline ``animate_video`` of the same clip (each frame posed is
matched to the clip's frame by its thumbnail), that the page never has more
than one frame in flight (on the websocket, and by the page's own count),
that the latency the page measures from a frame's capture to its mesh on the
page stays bounded (a second would mean frames queue somewhere: the figure
itself is a benchmark's, written to the artifacts, not a bar a loaded
machine could trip), and that stopping,
restarting and closing the page each leave the kernel clean (and, where it
survives the page, say so). A denied camera (``--deny-permission-prompts``)
gives its sentence (the bare Webcam page, Voila); the same page sends frames
under JupyterLab 4 and Notebook 7.

The figures go to ``artifacts/browser/puppet_figures.json`` with a
screenshot of the face following the clip.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
from browser_support import (
    chromium_page,
    fake_camera_args,
    lab_server,
    missing_requirements,
    notebook_server,
    read_state,
    run_all,
    voila_server,
    wait_for,
    write_y4m,
)

from sketchrig_nb import datasets
from sketchrig_nb.video import animate_video, inner_lip_gap, read_video
from sketchrig_nb.widgets.webcam import CAMERA_ERRORS

pytestmark = [pytest.mark.browser, pytest.mark.data]

REASON = missing_requirements()
if REASON:
    pytest.skip(f"browser test skipped: {REASON}", allow_module_level=True)
if not os.environ.get("SKETCHRIG_DATA"):
    pytest.skip("SKETCHRIG_DATA is unset: the fake camera plays a GRID clip and the puppet is the ICT face "
                "(see README: Data)", allow_module_level=True)
CLIP = Path(os.environ["SKETCHRIG_DATA"]) / "grid" / "bbaf2n.mpg"
if not CLIP.is_file() or not (Path(os.environ["SKETCHRIG_DATA"]) / "ict-facekit").is_dir():
    pytest.skip(f"SKETCHRIG_DATA needs grid/bbaf2n.mpg and ict-facekit/ ({os.environ['SKETCHRIG_DATA']})",
                allow_module_level=True)

#: Frames posed before the figures are read (about 10 s of a 25 fps camera at the rates seen here).
FRAMES = 120
#: A median latency above this means frames wait in a queue (one in flight takes 25-150 ms here).
QUEUED_MS = 1000.0
#: The issue's bar: the face's lip gap, live in the page against offline on the same clip.
AGREEMENT = 0.8
#: Thumbnail size of the page app (puppet_app.THUMBNAIL).
THUMBNAIL = (40, 30)


@pytest.fixture(scope="module")
def camera_file(tmp_path_factory):
    """The GRID clip as the fake camera's .y4m (320x240, 25 fps, 75 frames; Chromium loops it)."""
    path = tmp_path_factory.mktemp("camera") / "bbaf2n.y4m"
    write_y4m(CLIP, path, size=(320, 240))
    return path


def camera_thumbnails(path) -> np.ndarray:
    """(F, 30, 40) float grey thumbnails of the .y4m the fake camera plays (as the page app makes them)."""
    import cv2

    data = Path(path).read_bytes()
    header, _, body = data.partition(b"\n")
    fields = {field[:1]: field[1:] for field in header.split()[1:]}
    width, height = int(fields[b"W"]), int(fields[b"H"])
    size = width * height * 3 // 2
    frames = body.split(b"FRAME\n")[1:]
    return np.stack([cv2.resize(np.frombuffer(frame[:size], np.uint8)[:width * height].reshape(height, width),
                                THUMBNAIL, interpolation=cv2.INTER_AREA) for frame in frames]).astype(np.float64)


def standard(images):
    """Each image less its mean, over its deviation: the camera's colour conversions shift and scale grey."""
    centred = images - images.mean(axis=(-2, -1), keepdims=True)
    return centred / centred.std(axis=(-2, -1), keepdims=True)


def posed_lines(state_path) -> list:
    """The page app's lines of the frames posed (an unfinished last line left out)."""
    path = Path(f"{state_path}.frames.jsonl")
    lines = []
    for line in path.read_text().splitlines():
        try:
            lines.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return lines


def offline_agreement(lines, camera_file, names) -> float:
    """Correlation of the face's lip gap as posed live in the page against animate_video of the clip.

    ``names`` are the page's rig's shapes. Each frame posed is matched to the clip frame nearest its thumbnail (the
    page sent it as JPEG): a frame between two alike ones gets either, whose
    lip gaps are alike too.
    """
    import base64

    import cv2

    posed = [line for line in lines if line[2] == "posed"]
    thumbs = camera_thumbnails(camera_file)
    seen = np.stack([np.frombuffer(base64.b64decode(line[5]), np.uint8).reshape(THUMBNAIL[::-1])
                     for line in posed]).astype(np.float64)
    index = np.argmin(((standard(seen)[:, None] - standard(thumbs)[None]) ** 2).sum(axis=(2, 3)), axis=1)
    capture = cv2.VideoCapture(str(CLIP))
    clip = []
    while (frame := capture.read())[0]:
        clip.append(cv2.resize(frame[1], (320, 240), interpolation=cv2.INTER_AREA))
    rig = datasets.load_ict_facekit(datasets.ict_facekit_path(), expressions=names, skin_only=True)
    offline = animate_video(read_video(np.stack(clip)), rig).animation.x
    offline_gap = inner_lip_gap(np.stack([rig.deform(x)[rig.landmarks] for x in offline]))
    live_gap = np.array([line[4] for line in posed])
    return float(np.corrcoef(live_gap, offline_gap[index])[0, 1])


def state_of(path):
    return wait_for(lambda: read_state(path), 10, "a readable state file")


def backlog(page) -> tuple:
    """(most frames ever outstanding on the websocket, outstanding now), from browser_support.FRAME_HOOK."""
    return page.evaluate("[window.__frameBacklogMax, window.__frameBacklog]")


def test_the_puppet_follows_the_fake_camera_and_stop_restart_close_leave_the_kernel_clean(
        tmp_path, camera_file, browser_artifacts):
    state_path = tmp_path / "state.json"
    with voila_server(state_path, notebook="puppet.ipynb", timeout=120) as url, \
            chromium_page(args=fake_camera_args(camera_file)) as page:
        page.goto(url)
        start_button = page.get_by_role("button", name="Start")
        start_button.wait_for(timeout=180_000)
        before = wait_for(lambda: read_state(state_path), 60, "the kernel's first state")
        assert not before["running"] and before["received"] == 0

        start_button.click()
        # The page's figures start again after 25 posed frames (the page app's warm-up), then FRAMES more.
        state = wait_for(lambda: (s := state_of(state_path))["warmed_up"] and s["received"] >= FRAMES and s, 180,
                         f"{FRAMES} frames posed after the warm-up")
        assert state["error"] == "", state["error"]
        assert state["status"].startswith("Camera on"), state["status"]
        most, now = backlog(page)
        assert most == 1 and now <= 1, f"frames outstanding on the wire: at most {most}, now {now}"
        lines = posed_lines(state_path)
        statuses = [frame[2] for frame in lines]
        assert statuses[0] == "neutral" and statuses[-1] == "posed", statuses
        posed = [frame for frame in lines if frame[2] == "posed"]
        jaw = np.array([frame[3] for frame in posed])
        assert np.ptp(jaw) > 0.05, f"the jaw did not move with the speaker: {jaw.round(3).tolist()}"
        assert state["lost"] == 0 and state["refused"] == 0
        assert state["latency_median"] is not None
        page.screenshot(path=str(browser_artifacts / "puppet_following.png"))
        uploads = page.evaluate("window.__uploads").__len__()
        figures = {
            "shapes": state["shapes"], "vertices": state["n_vertices"], "encoding": "jpeg",
            "frames_posed": state["frames_posed"], "frames_sent": state["sent"], "frames_dropped": state["dropped"],
            "capture_to_mesh_median_ms": state["mesh_latency_median"],
            "capture_to_mesh_p95_ms": state["mesh_latency_p95"], "meshes_shown": state["shown"],
            "capture_to_ack_median_ms": state["latency_median"], "capture_to_ack_p95_ms": state["latency_p95"],
            "capture_to_ack_stages_ms": state["stages"],
            "kernel_pose_rate": state["pose_rate"],
            "kernel_ms_median": 1000 * float(np.median([f[1] for f in posed])),
            "meshes_sent": state["sent_meshes"], "webgl_uploads": uploads, "load_average": os.getloadavg()[0],
        }
        figures["lip_gap_r_offline"] = offline_agreement(lines, camera_file, state["names"])
        (browser_artifacts / "puppet_figures.json").write_text(json.dumps(figures, indent=1))
        assert figures["lip_gap_r_offline"] >= AGREEMENT, figures
        assert state["mesh_latency_median"] is not None and state["mesh_latency_median"] <= QUEUED_MS, figures
        assert state["latency_median"] <= QUEUED_MS, figures

        # Stop: the page stops the camera and reports; nothing stays running in the kernel.
        page.get_by_role("button", name="Stop").click()
        stopped = wait_for(lambda: (s := state_of(state_path))["status"].startswith("Stopped") and s, 30,
                           "the stop to be reported")
        assert not stopped["running"]
        assert stopped["thread_names"] == before["thread_names"], "the camera left a thread behind"
        time.sleep(1.0)
        assert state_of(state_path)["received"] == stopped["received"], "frames still arrive after Stop"
        assert backlog(page)[1] == 0

        # Restart: counts start again and frames flow.
        start_button.click()
        restarted = wait_for(lambda: (s := state_of(state_path))["received"] >= 10 and s["running"] and s, 60,
                             "frames after a restart")
        assert restarted["status"].startswith("Camera on") and restarted["error"] == ""
        assert backlog(page)[0] == 1

        # Leaving the page: Voila closes the kernel's websocket in its own unload handler, before the
        # page's last message can go, and the demo's kernel manager ends a kernel no page is connected
        # to after 5 s (JupyterLab hears the page close: see the test below).
        assert restarted["watching"]
        page.goto("about:blank")
        wait_for(lambda: not Path(f"/proc/{before['pid']}").exists(), 60, "the kernel of the closed page to end")


def test_a_denied_camera_says_so_under_voila(tmp_path, camera_file):
    state_path = tmp_path / "state.json"
    with voila_server(state_path, notebook="webcam.ipynb", timeout=90) as url, \
            chromium_page(args=fake_camera_args(camera_file, allow=False)) as page:
        page.goto(url)
        state = wait_for(lambda: (s := read_state(state_path)) and s["status"] == CAMERA_ERRORS["NotAllowedError"]
                         and s, 120, "the refusal's sentence")
        assert not state["running"] and state["received"] == 0
        assert page.locator(".sketchrig-webcam-status").inner_text() == CAMERA_ERRORS["NotAllowedError"]


@pytest.mark.parametrize("front_end", ["lab", "notebook"])
def test_the_webcam_sends_frames_in_jupyterlab_and_notebook_7(tmp_path, camera_file, front_end):
    """The bare Webcam page, run in JupyterLab 4 and Notebook 7: frames arrive in order, one in flight,
    and closing the page turns the camera off with a sentence."""
    serve = lab_server if front_end == "lab" else notebook_server
    state_path = tmp_path / "state.json"
    with serve(state_path, tmp_path / "root", notebook="webcam.ipynb") as url, \
            chromium_page(args=fake_camera_args(camera_file)) as page:
        page.goto(url)
        run_all(page, 120, ready=".sketchrig-webcam")
        state = wait_for(lambda: (s := read_state(state_path)) and s["received"] >= 30 and s, 90,
                         "30 frames in the kernel")
        assert state["shape"] == [240, 320, 3] and state["status"].startswith("Camera on")
        assert state["ids"] == sorted(state["ids"]) and backlog(page)[0] == 1
        assert state["latency_median"] is not None and state["latency_median"] <= QUEUED_MS
        assert state["watching"]
        # Closing the page: the camera's last message says so, and nothing is left scheduled.
        page.goto("about:blank")
        closed = wait_for(lambda: (s := read_state(state_path))["status"].startswith("The page was closed") and s,
                          30, "the kernel to hear the page close")
        assert not closed["running"] and not closed["watching"]
        assert closed["thread_names"] == state["thread_names"]
