"""ArticulationTool in a real browser: Voila on 127.0.0.1, Debian's Chromium driven by Playwright.

One deformer through the paper's four steps (§3.2) with the mouse: the
general and the specific lasso, then at step 3 a *sketched* reference curve
(not the estimated one), then the target, then *Add to rig*. Checks that
the tool stops at step 3 and says the next stroke is the reference, that
the sketched curve replaced the estimate and lies under the stroke, that
the deformer added uses it, that the preview moved the face on screen,
and that orbiting is gentle (a 130 px drag turns the view about 34°).

Screenshots are kept in ``$SKETCHRIG_ARTIFACTS/browser``.
"""
from __future__ import annotations

import numpy as np
import pytest
from browser_support import Page, chromium_page, missing_requirements, voila_server, wait_for

from sketchrig_nb.camera import Camera
from sketchrig_nb.curves import resample

pytestmark = pytest.mark.browser

REASON = missing_requirements()
if REASON:
    pytest.skip(f"browser test skipped: {REASON}", allow_module_level=True)


def articulation_server(state_path, timeout=90):
    """Voila serving tests/browser_app/articulation.ipynb on 127.0.0.1, as ``sketchrig demo`` serves; yields the URL."""
    return voila_server(state_path, timeout=timeout, notebook="articulation.ipynb")


def distance_to_polyline(points, polyline):
    """Each point's (n, 2) distance in pixels to a densely resampled polyline (m, 2)."""
    dense = resample(np.asarray(polyline, dtype=float), 2000)
    return np.min(np.linalg.norm(np.asarray(points)[:, None] - dense[None], axis=2), axis=1)


def test_four_steps_with_a_sketched_reference_in_voila(tmp_path, browser_artifacts):
    from PIL import Image

    state_path = tmp_path / "state.json"
    with articulation_server(state_path) as url, chromium_page() as browser_page:
        page = Page(browser_page, url, state_path)
        start = page.state
        strokes = start["scripted"]
        camera = Camera.from_dict(start["camera"])
        assert start["mode"] == "general" and "step 1" in start["next_stroke"]
        before = page.screenshot()

        # Steps 1 and 2: the lassos, drawn with the mouse.
        page.drag(strokes["general"])
        wait_for(lambda: (s := page.state)["mode"] == "specific" or s["error"], 30, "the general lasso")
        assert page.state["error"] == "", page.state["error"]
        page.drag(strokes["specific"])
        # A state file is written at each change (the mode, the page's mesh acknowledgements), so wait for
        # the last one a step makes rather than read between them.
        state = wait_for(lambda: ((s := page.state)["mode"] == "reference" or s["error"]) and s, 30,
                         "the specific lasso, the estimated curve and step 3")
        assert state["error"] == "", state["error"]
        # Step 3 is a choice: the tool waits there and says the next stroke is the reference, on the page too.
        assert state["mode"] == "reference" and "step 3" in state["next_stroke"]
        assert browser_page.get_by_text("Next stroke:").first.is_visible()
        assert browser_page.get_by_role("button", name="Use estimated curve").is_enabled()
        estimated = np.array(state["estimated_reference"])
        page.settle()
        Image.fromarray(page.screenshot()).save(browser_artifacts / "articulation_1_weights.png")

        # Step 3: a sketched reference replaces the estimate and lies under the stroke.
        page.drag(strokes["reference"])
        state = wait_for(lambda: ((s := page.state)["mode"] == "target" or s["error"]) and s, 30,
                         "the sketched reference curve and step 4")
        assert state["error"] == "", state["error"]
        assert state["strokes"]["reference"] is not None
        sketched = np.array(state["reference"])
        on_screen = camera.project(sketched)[0]
        assert distance_to_polyline(on_screen, strokes["reference"]).max() < 2.0
        assert distance_to_polyline(camera.project(estimated)[0], strokes["reference"]).max() > 5.0
        assert "step 4" in page.state["next_stroke"]

        # Step 4: the target; the preview deforms with the sketched reference.
        page.drag(strokes["target"])
        state = wait_for(lambda: ((s := page.state)["preview_reference"] is not None or s["error"]) and s, 30,
                         "the target and the preview")
        assert state["error"] == "", state["error"]
        used = np.array(state["preview_reference"])
        assert np.allclose(used, sketched) or np.allclose(used[::-1], sketched)
        page.settle()
        preview = page.screenshot()
        Image.fromarray(preview).save(browser_artifacts / "articulation_2_preview.png")
        difference = np.abs(preview.astype(int) - before.astype(int)).sum(axis=2)
        lip = np.array(strokes["reference"])
        (x0, y0), (x1, y1) = lip.min(axis=0).astype(int) - 10, lip.max(axis=0).astype(int) + 40
        assert (difference[y0:y1, x0:x1] > 60).mean() > 0.05, "the preview did not move the mouth on screen"

        # Add to rig: the deformer's reference is the sketched curve.
        browser_page.get_by_role("button", name="Add to rig").click()
        wait_for(lambda: ((s := page.state)["deformers"] and s["mode"] == "general") or s["error"], 30,
                 "the deformer in the rig and step 1 again")
        assert page.state["error"] == "" and page.state["deformers"] == ["deformer_1"]
        added = np.array(page.state["deformer_references"][0])
        assert np.allclose(added, sketched) or np.allclose(added[::-1], sketched)
        assert page.state["mode"] == "general"

        # Orbit is gentle: a 130 px drag across the 480 px-high view turns the camera
        # 2π·0.35·130/480 ≈ 34°, not to profile (97° at three.js's default speed).
        browser_page.get_by_role("button", name="View", exact=True).click()
        wait_for(lambda: page.state["mode"] == "view", 20, "view mode")
        before_orbit = page.state["camera"]
        centre = np.array(start["size"]) / 2
        page.drag([centre, centre + [65, 0], centre + [130, 0]], steps=10)
        wait_for(lambda: page.state["camera"] != before_orbit, 30, "the orbit to reach the kernel")
        browser_page.wait_for_timeout(500)
        turned = Camera.from_dict(page.state["camera"])
        first = Camera.from_dict(before_orbit)
        a, b = first.position - first.target, turned.position - turned.target
        angle = np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
        print(f"a 130 px drag turned the camera {angle:.1f} degrees")
        assert 20 < angle < 45, angle
