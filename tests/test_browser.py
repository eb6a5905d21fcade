"""The tools in a real browser: Voila, JupyterLab 4 and Notebook 7 on 127.0.0.1, Chromium driven by Playwright.

PosingTool, one sequence per front end (each well under a minute): draw a
reference and a target stroke with the mouse over the demo face, check that
the kernel got them and posed the face, that the picture changed where the
face moved, then orbit in view mode and check that the Python camera puts
marked points within 2 px of where the page draws them.

Player (Voila): press play, check that the kernel heard the frames and
the page acknowledged every mesh, pause near the widest jaw and check the
face and the video changed on screen.

``sketchrig demo`` itself: page loads that never say goodbye, and bare HTTP
GETs, leave at most ``--max-kernels`` kernels, and the idle culler ends them.

Every page fails its test on any page error or console error that is not
on ``browser_support.KNOWN_ERRORS`` (each an upstream issue).

Screenshots are kept in ``$SKETCHRIG_ARTIFACTS/browser`` (``artifacts/browser``
under the repository by default, git-ignored).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from browser_support import (
    Page,
    PageErrors,
    assert_no_scrollbars,
    chromium_page,
    free_port,
    kernel_processes,
    lab_server,
    marker_centres,
    missing_requirements,
    notebook_server,
    stop,
    voila_server,
    wait_for,
)

from sketchrig_nb.camera import Camera

pytestmark = pytest.mark.browser

REASON = missing_requirements()
if REASON:
    pytest.skip(f"browser test skipped: {REASON}", allow_module_level=True)


def save(folder, name, image):
    from PIL import Image

    Image.fromarray(image).save(folder / name)


def assert_changed_at_the_mouth(before, after, mouth_box, share, message):
    """Screenshots (H, W, 3) differ on at least ``share`` of the mouth box's pixels, and 4x less often outside it."""
    x0, y0, x1, y1 = (int(round(v)) for v in mouth_box)
    difference = np.abs(after.astype(int) - before.astype(int)).sum(axis=2)
    mouth = difference[max(y0, 0):y1, max(x0, 0):x1]
    assert (mouth > 60).mean() > share, message
    outside = difference.copy()
    outside[max(y0, 0):y1, max(x0, 0):x1] = 0
    assert (outside > 60).mean() < (mouth > 60).mean() / 4


def assert_same_camera(camera, expected, when):
    """Two ``Camera.to_dict()`` of the kernel's agree to 1e-9 (a page's report would differ by float32 round-off)."""
    for key in ("position", "quaternion", "target"):
        difference = np.abs(np.subtract(camera[key], expected[key])).max()
        assert difference < 1e-9, f"the kernel's camera {key} moved by {difference:.2e} {when}: {camera} vs {expected}"


def orbit_a_little(page, browser_page, start):
    """View mode, then a short drag across the middle of the view; returns once the kernel has the camera."""
    browser_page.get_by_role("button", name="View", exact=True).click()
    wait_for(lambda: page.state["mode"] == "view", 20, "view mode")
    centre = (start["size"][0] / 2, start["size"][1] / 2)
    page.drag([centre, (centre[0] + 25, centre[1] + 8), (centre[0] + 55, centre[1] + 15)], steps=8)
    wait_for(lambda: page.state["camera"] != start["camera"], 30, "the orbit to reach the kernel")
    page.settle()


def sketch_pose_and_orbit(page, browser_page, browser_artifacts, prefix):
    """The sequence both front ends go through; screenshots are saved as ``prefix``_*.png."""
    start = page.state
    rest = np.array(start["rest"])
    before = page.screenshot()
    save(browser_artifacts, f"{prefix}_1_rest.png", before)
    assert before.shape[:2] == (start["size"][1], start["size"][0])

    # Reference stroke along the lower lip: the kernel projects it onto the face.
    page.drag(start["strokes"]["reference"])
    # The count and the switch to target mode reach the state file in separate
    # writes, so wait for both rather than read between them.
    state = wait_for(lambda: (s := page.state)["counts"]["reference"] == 1 and (s["mode"] == "target" or s["error"])
                     and s, 30, "the reference curve in the kernel and target mode")
    assert state["error"] == "", state["error"]
    assert state["mode"] == "target"

    # The strokes were computed through the kernel's first camera: nothing may have turned it since
    # (the software-WebGL renderer swap makes new orbit controls in the page, whose constructor turns
    # the page's camera; outside view mode the kernel's camera is the one shown).
    assert_same_camera(state["camera"], start["camera"], "before the target stroke")
    # Target stroke below it: live previews while drawing, then the pose on release.
    page.drag(start["strokes"]["target"])
    state = wait_for(lambda: (s := page.state)["counts"]["target"] == 1 and not s["busy"] and s, 60,
                     "the pose from the target stroke")
    assert state["error"] == "", state["error"]
    pose = np.array(state["pose"])
    assert np.abs(pose - rest).max() > 0.05, f"the pose did not change: {state['message']!r}, strokes {state['counts']}"
    assert state["pixel_error"] < 5
    # The pen was followed (live previews), yet the pose kept is pose() of the stroke from where it
    # started (x0 = anchor = the pose before it), not a search warm-started from the last preview.
    [record] = wait_for(lambda: page.state["target_strokes"], 30, "the app's record of the target stroke")
    assert state["live_solves"], "no live preview while the target stroke was drawn"
    assert np.array_equal(record["before"], rest) and np.array_equal(record["kept"], pose)
    difference = np.abs(np.array(record["kept"]) - np.array(record["from_start"])).max()
    print(f"{prefix}: {len(state['live_solves'])} live previews; pose kept vs pose() from the stroke's start: "
          f"largest difference {difference:.3g} (same kernels: {record['same_kernels']})")
    assert difference < 0.02, f"the pose kept is not pose() of the stroke from its start: {record}"
    # The same function on the same inputs and kernels: identical. (A final solve warm-started from
    # the last preview lands 6e-5 to 3e-4 away on this stroke, inside 0.02: only identity tells.)
    assert difference == 0 or not record["same_kernels"], f"the pose kept is {difference:.3g} from pose(): {record}"
    page.settle()
    posed = page.screenshot()
    save(browser_artifacts, f"{prefix}_2_posed.png", posed)

    # The picture changed where the mouth moved, and much less elsewhere.
    assert_changed_at_the_mouth(before, posed, start["mouth_box"], 0.05, "the mouth region did not change on screen")

    # View mode: the canvas lets the pointer through and OrbitControls turns the camera.
    orbit_a_little(page, browser_page, start)
    browser_page.wait_for_timeout(300)  # OrbitControls' last frame
    orbited = page.state
    after = page.screenshot()
    save(browser_artifacts, f"{prefix}_3_orbited.png", after)

    # The Python camera is what is on screen: markers land within 2 px of their projection.
    camera = Camera.from_dict(orbited["camera"])
    points = np.array(orbited["markers"]["points"])
    expected = camera.project(points)[0]
    initial = Camera.from_dict(start["camera"]).project(points)[0]
    found = marker_centres(after, orbited["markers"]["colors"])
    report = {"expected": expected.tolist(), "found": found.tolist(),
              "initial": initial.tolist(), "camera": orbited["camera"]}
    (browser_artifacts / f"{prefix}_orbit_markers.json").write_text(json.dumps(report, indent=1))
    assert np.abs(expected - initial).max() > 10, "the orbit did not move the camera"
    assert not np.isnan(found).any(), f"a marker is missing from the screenshot: {found.tolist()}"
    error = np.linalg.norm(found - expected, axis=1)
    print(f"{prefix}: marker projection error after orbit (px): {np.round(error, 2).tolist()}; "
          f"screenshots in {browser_artifacts}")
    assert error.max() < 2.0, f"projection off by {error.max():.2f} px: {report}"


def test_sketch_pose_and_orbit_in_voila(tmp_path, browser_artifacts):
    state_path = tmp_path / "state.json"
    with voila_server(state_path) as url, chromium_page() as browser_page:
        page = Page(browser_page, url, state_path)
        sketch_pose_and_orbit(page, browser_page, browser_artifacts, "voila")


def test_sketch_pose_and_orbit_in_jupyterlab(tmp_path, browser_artifacts):
    state_path = tmp_path / "state.json"
    with lab_server(state_path, tmp_path / "lab") as url, chromium_page(1300, 1150) as browser_page:
        page = Page(browser_page, url, state_path, run_all=True)
        sketch_pose_and_orbit(page, browser_page, browser_artifacts, "jupyterlab")


def test_sketch_pose_and_orbit_in_notebook7(tmp_path, browser_artifacts):
    state_path = tmp_path / "state.json"
    with notebook_server(state_path, tmp_path / "nb") as url, chromium_page(1300, 1150) as browser_page:
        page = Page(browser_page, url, state_path, run_all=True)
        sketch_pose_and_orbit(page, browser_page, browser_artifacts, "notebook7")


def silhouette_rows(image, background=255, tolerance=30):
    """(H, 2) the first and last column of the face in each row of a picture on white, NaN in empty rows."""
    mask = np.abs(image.astype(int) - background).sum(axis=2) > tolerance
    columns = np.arange(mask.shape[1])
    first = np.where(mask.any(axis=1), np.where(mask, columns, mask.shape[1]).min(axis=1), np.nan)
    last = np.where(mask.any(axis=1), np.where(mask, columns, -1).max(axis=1), np.nan)
    return np.column_stack([first, last])


def silhouette_shift(image, expected, largest=40):
    """The vertical shift (px) that best lays ``image``'s silhouette on ``expected``'s, and the mean column gap then."""
    found, wanted = silhouette_rows(image), silhouette_rows(expected)
    gaps = {}
    for shift in range(-largest, largest + 1):
        moved = np.roll(wanted, shift, axis=0)[largest:-largest]   # rows rolled round the edges left out
        gap = np.abs(found[largest:-largest] - moved)
        gaps[shift] = float(np.nanmean(gap))
    best = min(gaps, key=gaps.get)
    return best, gaps[best], gaps[0]


def test_the_view_before_any_orbit_is_the_kernels_camera_in_voila(tmp_path, browser_artifacts):
    """Before any orbit the page shows the face where the kernel projects it (it was 21 px lower).

    three.js r97's OrbitControls turn the camera towards (0, 0, 0) when they are made, and
    pythreejs gives them their target only afterwards: the page looked at the origin, not at
    the demo camera's target one unit below it, until the first drag. Antialiasing is asked for,
    as by the tool's default, so under SwiftShader the viewport makes a second renderer and
    controls, which must start right too.
    """
    from sketchrig_nb.render import snapshot

    state_path = tmp_path / "state.json"
    with voila_server(state_path, antialias=True) as url, chromium_page() as browser_page:
        page = Page(browser_page, url, state_path)
        wait_for(lambda: (s := page.state)["renderer"] and not s["antialias"], 30, "the software-WebGL renderer")
        page.settle()
        browser_page.wait_for_timeout(500)   # the new renderer's first frames
        state = page.state
        image = page.screenshot()
        save(browser_artifacts, "before_orbit.png", image)
        camera = Camera.from_dict(state["camera"])
        # The markers (world points drawn by the page's scene) sit on their projection.
        points = np.array(state["markers"]["points"])
        expected = camera.project(points)[0]
        found = marker_centres(image, state["markers"]["colors"])
        error = np.linalg.norm(found - expected, axis=1)
        # The mesh itself: its outline row by row against the kernel's own picture through that camera.
        from browser_app.app import load_face  # the page's own face
        rig = load_face(*state["size"], face=state["face"])[0]
        picture = snapshot(rig.rest_vertices, rig.faces, camera)
        save(browser_artifacts, "before_orbit_kernel.png", picture)
        shift, gap, gap_unshifted = silhouette_shift(image, picture)
        print(f"before any orbit: markers {np.round(error, 2).tolist()} px from their projection; the rendered "
              f"outline best fits the kernel's {shift} px lower, mean column gap {gap_unshifted:.2f} px")
        assert error.max() < 1.0, f"markers off by {error.max():.2f} px before any orbit: {found - expected}"
        assert shift == 0 and gap_unshifted < 1.0, f"the rendered face is {shift} px below the kernel's projection"


def _red_pixels(image):
    """How many pixels of a screenshot are the red of a stroke not followed (COLORS["missed"])."""
    return int((np.abs(image.astype(int) - [208, 2, 27]).sum(axis=2) < 60).sum())


def test_feedback_on_a_slow_machine_in_voila(tmp_path, browser_artifacts):
    """Software WebGL is noticed, the view has no scrollbar, a stroke beyond reach says so, Reset view works."""
    state_path = tmp_path / "state.json"
    # Antialiasing asked for, as the tool's default: under the CI's SwiftShader the viewport turns it off.
    with voila_server(state_path, antialias=True) as url, chromium_page(scrollbars=True) as browser_page:
        page = Page(browser_page, url, state_path)
        start = wait_for(lambda: (s := page.state)["renderer"] and s, 30, "the page's report of its WebGL renderer")
        print(f"renderer: {start['renderer']!r}; {start['message']!r}")
        assert start["software_gl"] and not start["antialias"] and "software WebGL (SwiftShader)" in start["message"]
        print(f"view sizes with scrollbars shown: {assert_no_scrollbars(browser_page)}")
        page.settle()
        rest_image = page.screenshot()

        # The lower lip pulled far down: beyond what the jaw can open.
        page.drag(start["strokes"]["reference"])
        wait_for(lambda: page.state["mode"] == "target", 30, "the reference curve")
        lip = np.array(start["strokes"]["reference"])
        page.drag((lip + [0, 120]).tolist())
        state = wait_for(lambda: (s := page.state)["counts"]["target"] == 1 and not s["busy"] and s["reach"] and s,
                         60, "the pose of the far stroke")
        print(f"beyond reach: {state['message']!r}")
        assert state["error"] == "" and state["reach"]["beyond"] and "jawOpen" in state["reach"]["at_limits"]
        assert "beyond what this rig can do" in state["message"]
        assert all(name in state["message"] for name in state["reach"]["at_limits"])
        assert max(state["pose"]) == pytest.approx(1.0)               # the pose is kept, at its limits
        page.settle()
        posed = page.screenshot()
        save(browser_artifacts, "feedback_1_beyond_reach.png", posed)
        assert _red_pixels(posed) > 50 and _red_pixels(rest_image) == 0, "the part not followed is not drawn in red"

        # Orbit, then Reset view: the camera is back, on screen too.
        orbit_a_little(page, browser_page, start)
        browser_page.wait_for_timeout(500)  # OrbitControls' last frame and its last report
        assert _red_pixels(page.screenshot()) == 0       # drawn in the pixels of the view the stroke was drawn in
        browser_page.get_by_role("button", name="Reset view").click()
        wait_for(lambda: (s := page.state)["camera"] == start["camera"] and "camera is back" in s["message"], 30,
                 "the camera at its start")
        page.settle()
        browser_page.wait_for_timeout(500)
        back = page.state
        assert back["camera"] == start["camera"], "the camera moved again after Reset view"
        image = page.screenshot()
        save(browser_artifacts, "feedback_2_view_reset.png", image)
        # The reference projects where it did, and the markers are on screen where they were.
        points = np.array(start["markers"]["points"])
        before = Camera.from_dict(start["camera"]).project(points)[0]
        after = Camera.from_dict(back["camera"]).project(points)[0]
        found = marker_centres(image, start["markers"]["colors"])
        off = np.linalg.norm(found - before, axis=1).max()
        print(f"reset view: the reference's projection moved {np.abs(after - before).max():.3g} px; markers on screen "
              f"{off:.2f} px from their projection through the start camera")
        assert np.abs(after - before).max() < 1.0 and off < 1.0


def test_player_keeps_real_time_in_voila(tmp_path, browser_artifacts):
    """A 3 s clip plays in 3 s of wall time under software WebGL, and the Player says what it dropped."""
    state_path = tmp_path / "state.json"
    with voila_server(state_path, notebook="player.ipynb", antialias=True) as url, \
            chromium_page(scrollbars=True) as browser_page:
        page = Page(browser_page, url, state_path)
        start = page.state
        clip = start["n_frames"] / start["fps"]
        assert clip == 3.0
        assert_no_scrollbars(browser_page)
        page.settle()
        play_pause = browser_page.locator(".widget-play button").first
        play_pause.click()
        clicked = time.perf_counter()
        state = wait_for(lambda: (s := page.state)["last_pass"] and s, 30, "a pass through the clip", interval=0.02)
        heard = time.perf_counter() - clicked
        play_pause.click()
        last = state["last_pass"]
        print(f"player: {last['frames']} frames in {last['seconds']:.2f} s of wall time in the kernel "
              f"({heard:.2f} s from the click to the page's report), {last['dropped']} dropped: {state['message']!r}")
        assert last["frames"] == start["n_frames"] and abs(last["seconds"] - clip) <= 0.3
        assert f"Played the {clip:.1f} s clip in" in state["message"] and "in real time" in state["message"]
        assert (f"{last['dropped']} of {last['frames']} frames were dropped" in state["message"] if last["dropped"]
                else "dropping no frame" in state["message"])


def _icon_width(browser_page, icon):
    """Rendered width (px) of a Font Awesome icon's glyph in the Play widget: 0 when the font is missing."""
    return browser_page.evaluate(
        """(icon) => {
             const i = document.querySelector(`.widget-play i.fa-${icon}`);
             if (!i) return -1;
             const glyph = getComputedStyle(i, '::before');
             return glyph.content && glyph.content !== 'none' && glyph.fontFamily.includes('Awesome')
               ? i.getBoundingClientRect().width : 0;
           }""", icon)


def test_player_plays_in_voila(tmp_path, browser_artifacts):
    state_path = tmp_path / "state.json"
    # The page ticks every frame here (realtime=False): pausing near a frame is then the page's own act.
    # In real time the kernel keeps the clock, and a pause reaches it late on a loaded machine
    # (test_player_keeps_real_time_in_voila covers that mode).
    with voila_server(state_path, notebook="player.ipynb", extra_env={"SKETCHRIG_BROWSER_REALTIME": "0"}) as url, \
            chromium_page() as browser_page:
        page = Page(browser_page, url, state_path)
        start = page.state
        page.settle()
        before = page.screenshot()
        video = browser_page.locator(".widget-image").first
        video_before = video.screenshot()
        save(browser_artifacts, "player_1_first.png", before)
        # The Play buttons' icons come from Voila's own Font Awesome, not the CDN the template used to link.
        assert _icon_width(browser_page, "play") > 4

        play_pause = browser_page.locator(".widget-play button").first  # one button; its icon toggles
        play_pause.click()
        started = time.time()
        widest = start["widest"]
        # Pause near the widest jaw: the frame the browser ticks to reaches the kernel in a few ms.
        wait_for(lambda: abs(page.state["frame"] - widest) <= 2 and page.state["frames_seen"][-1] >= widest - 2,
                 30, f"playback to reach frame {widest}", interval=0.03)
        assert _icon_width(browser_page, "pause") > 4
        play_pause.click()
        played = time.time() - started

        def stopped():
            frame = page.state["frame"]
            browser_page.wait_for_timeout(400)  # longer than a frame at the clip's 8 fps
            return page.state["frame"] == frame

        wait_for(stopped, 20, "playback to stop")
        page.settle()
        state = page.state
        after = page.screenshot()
        save(browser_artifacts, "player_2_paused.png", after)

        # The kernel heard the frames the page ticked and put each on the face.
        assert len(state["frames_seen"]) >= 5, f"the kernel heard only frames {state['frames_seen']}"
        assert state["jaw"] > 0.3, f"paused at frame {state['frame']} (jaw {state['jaw']:.2f}), not near the widest"
        assert state["probe_y"] < state["rest_probe_y"] - 0.3 * (state["rest_probe_y"] - state["widest_probe_y"])
        # Every mesh sent was acknowledged (settle waited for it), and acknowledgements kept up with
        # playback instead of the 0.5 s timeout pacing it (at most 2 meshes a second).
        rate = state["sent"] / played
        print(f"player: {state['sent']} meshes in {played:.1f} s of play ({rate:.1f}/s), {state['acks']} reports, "
              f"frames heard {len(state['frames_seen'])}")
        assert state["in_flight"] == 0 and state["acks"] >= 3

        # On screen: the mouth moved, the rest of the face much less; the video frame changed too.
        assert_changed_at_the_mouth(before, after, start["mouth_box"], 0.03, "the mouth did not move on screen")
        assert video.screenshot() != video_before, "the video frame did not change"


def _demo_server(port, cull_after, max_kernels):
    command = [sys.executable, "-m", "sketchrig_nb.cli", "demo", "--no-browser", "--port", str(port),
               "--cull-after", str(cull_after), "--max-kernels", str(max_kernels)]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def test_demo_keeps_few_kernels_and_culls_those_left_behind(tmp_path):
    """Closed pages end their kernels, bare GETs are culled, and never more than --max-kernels kernels run."""
    port, cull_after, cap = free_port(), 12, 2
    server = _demo_server(port, cull_after, cap)
    url = f"http://127.0.0.1:{port}/"
    log = []
    try:
        first = server.stdout.readline()
        assert url in first
        page_url = first.split(" at ", 1)[1].split()[0]      # with the demo's token (issue 26)
        assert page_url.startswith(url + "?token=")
        import threading

        threading.Thread(target=lambda: log.extend(server.stdout), daemon=True).start()
        wait_for(lambda: _answers(url + "static/no-such-file"), 60, "the demo server")
        counts, watched = [], []

        def kernel_ids():
            return {pid for pid, _ in kernel_processes(server.pid)}

        with chromium_page() as browser_page:
            browser = browser_page.context.browser

            def load():
                before = kernel_ids()
                page = browser.new_page(viewport={"width": 1100, "height": 900})
                watched.append(PageErrors(page))  # the demo's own page must be clean too
                page.goto(page_url)
                page.wait_for_selector(".sketchrig-viewport canvas", state="attached", timeout=120000)
                return page, kernel_ids() - before

            def closed_ends_its_kernel(run_before_unload):
                # Voila's own beforeunload beacon is refused (voila#1458: no _xsrf cookie), and
                # Playwright's plain close skips beforeunload, as a crashed or killed tab would:
                # either way the page's websocket closes, and DemoKernelManager ends the kernel
                # orphan_grace (5) s later.
                page, mine = load()
                counts.append(len(kernel_processes(server.pid)))
                assert len(mine) == 1, f"a page load should start one kernel, started {mine}"
                page.close(run_before_unload=run_before_unload)
                closed_at = time.perf_counter()
                try:
                    wait_for(lambda: not (mine & kernel_ids()), 30, "the closed page's kernel to end")
                except TimeoutError as error:
                    raise AssertionError(f"{error}\n{''.join(log)}") from None
                return time.perf_counter() - closed_at

            ended = [closed_ends_its_kernel(False), closed_ends_its_kernel(True)]
            with urllib.request.urlopen(page_url, timeout=120) as response:  # a bare GET runs the notebook too
                assert response.status == 200 and b"application/vnd.jupyter.widget-view+json" in response.read()
            counts.append(len(kernel_processes(server.pid)))
            for _ in range(2):    # over the cap: the GET's kernel, connected to nothing, goes first
                page, _mine = load()
                counts.append(len(kernel_processes(server.pid)))
        for errors in watched:
            errors.check()
        print(f"demo: kernels after each load {counts} (cap {cap}); closed pages' kernels ended after "
              f"{', '.join(f'{t:.1f}' for t in ended)} s")
        assert max(counts) <= cap, f"kernels went over --max-kernels {cap}: {counts}\n{''.join(log)}"
        # Nothing connected is left (the browser closed): the pages' kernels end after the grace.
        wait_for(lambda: not kernel_processes(server.pid), 30, "the closed pages' kernels to end")
        # A bare GET's kernel never has a page: the idle culler ends it after cull_after seconds.
        with urllib.request.urlopen(page_url, timeout=120) as response:
            assert response.status == 200
        wait_for(lambda: kernel_processes(server.pid), 30, "the bare GET's kernel")
        wait_for(lambda: not kernel_processes(server.pid), cull_after + 30, "the idle kernel to be culled")
        text = "".join(log)
        assert "most this demo keeps" in text and "no page has been connected to it" in text and "Culling" in text
        assert "is not trusted" not in text and "without encryption" not in text  # issue 16: expected noise
    finally:
        stop(server, 30)
    assert not kernel_processes(server.pid)


def _answers(url):
    try:
        urllib.request.urlopen(url, timeout=2)
    except urllib.error.HTTPError:
        return True
    except OSError:
        return False
    return True

