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
from puppet_figures import figures, follow, offline_agreement, state_of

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


@pytest.fixture(scope="module")
def camera_file(tmp_path_factory):
    """The GRID clip as the fake camera's .y4m (320x240, 25 fps, 75 frames; Chromium loops it)."""
    path = tmp_path_factory.mktemp("camera") / "bbaf2n.y4m"
    write_y4m(CLIP, path, size=(320, 240))
    return path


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

        state, lines = follow(page, state_path, FRAMES)
        assert state["error"] == "", state["error"]
        assert state["status"].startswith("Camera on"), state["status"]
        most, now = backlog(page)
        assert most == 1 and now <= 1, f"frames outstanding on the wire: at most {most}, now {now}"
        statuses = [frame[2] for frame in lines]
        assert statuses[0] == "neutral" and statuses[-1] == "posed", statuses
        posed = [frame for frame in lines if frame[2] == "posed"]
        jaw = np.array([frame[3] for frame in posed])
        assert np.ptp(jaw) > 0.05, f"the jaw did not move with the speaker: {jaw.round(3).tolist()}"
        assert state["lost"] == 0 and state["refused"] == 0
        assert state["latency_median"] is not None
        page.screenshot(path=str(browser_artifacts / "puppet_following.png"))
        measured = dict(figures(state, lines, len(page.evaluate("window.__uploads"))),
                        lip_gap_r_offline=offline_agreement(lines, camera_file, CLIP, state["names"]))
        (browser_artifacts / "puppet_figures.json").write_text(json.dumps(measured, indent=1))
        assert measured["lip_gap_r_offline"] >= AGREEMENT, measured
        assert state["mesh_latency_median"] is not None and state["mesh_latency_median"] <= QUEUED_MS, measured
        assert state["latency_median"] <= QUEUED_MS, measured

        # Stop: the page stops the camera and reports; nothing stays running in the kernel.
        page.get_by_role("button", name="Stop").click()
        stopped = wait_for(lambda: (s := state_of(state_path))["status"].startswith("Stopped") and s, 30,
                           "the stop to be reported")
        assert not stopped["running"]
        # The posing helper (sketchrig_nb._beside: one thread a process, made on the first pose and kept,
        # as a pool's) is the engine's, not the camera's.
        assert [name for name in stopped["thread_names"] if not name.startswith("sketchrig-beside")] == \
            before["thread_names"], "the camera left a thread behind"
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
