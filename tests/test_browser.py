"""PosingTool in a real browser: Voila and JupyterLab on 127.0.0.1, Debian's Chromium driven by Playwright.

One sequence per front end (each well under a minute): draw a
reference and a target stroke with the mouse over the demo face, check that
the kernel got them and posed the face, that the picture changed where the
face moved, then orbit in view mode and check that the Python camera puts
marked points within 2 px of where the page draws them.

Screenshots are kept in ``$SKETCHRIG_ARTIFACTS/browser`` (``artifacts/browser``
under the repository by default, git-ignored).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from browser_support import (
    Page,
    chromium_page,
    lab_server,
    marker_centres,
    missing_requirements,
    voila_server,
    wait_for,
)

from sketchrig_nb.camera import Camera

pytestmark = pytest.mark.browser

REASON = missing_requirements()
if REASON:
    pytest.skip(f"browser test skipped: {REASON}", allow_module_level=True)


@pytest.fixture(scope="module")
def artifacts():
    root = Path(os.environ.get("SKETCHRIG_ARTIFACTS", Path(__file__).resolve().parents[1] / "artifacts"))
    folder = root / "browser"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def save(folder, name, image):
    from PIL import Image

    Image.fromarray(image).save(folder / name)


def sketch_pose_and_orbit(page, browser_page, artifacts, prefix):
    """The sequence both front ends go through; screenshots are saved as ``prefix``_*.png."""
    start = page.state
    rest = np.array(start["rest"])
    before = page.screenshot()
    save(artifacts, f"{prefix}_1_rest.png", before)
    assert before.shape[:2] == (start["size"][1], start["size"][0])

    # Reference stroke along the lower lip: the kernel projects it onto the face.
    page.drag(start["strokes"]["reference"])
    # The count and the switch to target mode reach the state file in separate
    # writes, so wait for both rather than read between them.
    state = wait_for(lambda: (s := page.state)["counts"]["reference"] == 1 and (s["mode"] == "target" or s["error"])
                     and s, 30, "the reference curve in the kernel and target mode")
    assert state["error"] == "", state["error"]
    assert state["mode"] == "target"

    # Target stroke below it: live previews while drawing, then the pose on release.
    page.drag(start["strokes"]["target"])
    state = wait_for(lambda: (s := page.state)["counts"]["target"] == 1 and not s["busy"] and s, 60,
                     "the pose from the target stroke")
    assert state["error"] == "", state["error"]
    pose = np.array(state["pose"])
    assert np.abs(pose - rest).max() > 0.05, f"the pose did not change: {state['message']!r}, strokes {state['counts']}"
    assert state["pixel_error"] < 5
    page.settle()
    posed = page.screenshot()
    save(artifacts, f"{prefix}_2_posed.png", posed)

    # The picture changed where the mouth moved, and much less elsewhere.
    x0, y0, x1, y1 = (int(round(v)) for v in start["mouth_box"])
    difference = np.abs(posed.astype(int) - before.astype(int)).sum(axis=2)
    mouth = difference[max(y0, 0):y1, max(x0, 0):x1]
    assert (mouth > 60).mean() > 0.05, "the mouth region did not change on screen"
    outside = difference.copy()
    outside[max(y0, 0):y1, max(x0, 0):x1] = 0
    assert (outside > 60).mean() < (mouth > 60).mean() / 4

    # View mode: the canvas lets the pointer through and OrbitControls turns the camera.
    browser_page.get_by_role("button", name="View", exact=True).click()
    wait_for(lambda: page.state["mode"] == "view", 20, "view mode")
    centre = (start["size"][0] / 2, start["size"][1] / 2)
    page.drag([centre, (centre[0] + 25, centre[1] + 8), (centre[0] + 55, centre[1] + 15)], steps=8)
    wait_for(lambda: page.state["camera"] != start["camera"], 30, "the orbit to reach the kernel")
    page.settle()
    browser_page.wait_for_timeout(300)  # OrbitControls' last frame
    orbited = page.state
    after = page.screenshot()
    save(artifacts, f"{prefix}_3_orbited.png", after)

    # The Python camera is what is on screen: markers land within 2 px of their projection.
    camera = Camera.from_dict(orbited["camera"])
    points = np.array(orbited["markers"]["points"])
    expected = camera.project(points)[0]
    initial = Camera.from_dict(start["camera"]).project(points)[0]
    found = marker_centres(after, orbited["markers"]["colors"])
    report = {"expected": expected.tolist(), "found": found.tolist(),
              "initial": initial.tolist(), "camera": orbited["camera"]}
    (artifacts / f"{prefix}_orbit_markers.json").write_text(json.dumps(report, indent=1))
    assert np.abs(expected - initial).max() > 10, "the orbit did not move the camera"
    assert not np.isnan(found).any(), f"a marker is missing from the screenshot: {found.tolist()}"
    error = np.linalg.norm(found - expected, axis=1)
    print(f"{prefix}: marker projection error after orbit (px): {np.round(error, 2).tolist()}; "
          f"screenshots in {artifacts}")
    assert error.max() < 2.0, f"projection off by {error.max():.2f} px: {report}"


def test_sketch_pose_and_orbit_in_voila(tmp_path, artifacts):
    state_path = tmp_path / "state.json"
    with voila_server(state_path) as url, chromium_page() as browser_page:
        page = Page(browser_page, url, state_path)
        sketch_pose_and_orbit(page, browser_page, artifacts, "voila")


def test_sketch_pose_and_orbit_in_jupyterlab(tmp_path, artifacts):
    state_path = tmp_path / "state.json"
    with lab_server(state_path, tmp_path / "lab") as url, chromium_page(1300, 1150) as browser_page:
        page = Page(browser_page, url, state_path, run_all=True)
        sketch_pose_and_orbit(page, browser_page, artifacts, "jupyterlab")
