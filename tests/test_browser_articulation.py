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
        page = Page(browser_page, url, state_path, viewport=".sketchrig-viewport:visible")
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


def shown(page) -> bool:
    """Whether the view on show (the page's tabs switch it) is laid out and rendered."""
    return page.viewport.count() == 1 and page.viewport.bounding_box() is not None and page.rendered()


def settle_posing(page, timeout=30):
    """Wait until the Pose & save page's tool is idle and its view acknowledged every mesh sent."""
    wait_for(lambda: not (s := page.state["posing"])["busy"] and s["in_flight"] <= 0, timeout, "the posed mesh")
    page.page.wait_for_timeout(300)


def test_from_strokes_to_a_saved_rig_in_the_demos_articulation_tab(tmp_path, browser_artifacts):
    """Issue 25: the demo's page (the Posing and Articulation tabs of ``sketchrig demo``).

    Four strokes make a deformer, *Add to rig* adds it; on *Pose & save* its
    slider and then a reference and a target stroke pose it; *Save* writes
    the folder; after a reload of the page (a new kernel), *Load* brings back
    the same deformer and the same pose.
    """
    from PIL import Image

    state_path, folder = tmp_path / "state.json", tmp_path / "my_rig"
    with voila_server(state_path, timeout=90, notebook="demo.ipynb",
                      extra_env={"SKETCHRIG_BROWSER_FOLDER": str(folder)}) as url, chromium_page() as browser_page:
        page = Page(browser_page, url, state_path, viewport=".sketchrig-viewport:visible")
        strokes = page.state["scripted"]
        browser_page.get_by_role("tab", name="Articulation").click()
        wait_for(lambda: shown(page), 60, "the Articulation tab's view")
        assert browser_page.get_by_role("button", name="Add to rig").is_disabled()
        steps = [("general", "specific"), ("specific", "reference"), ("reference", "target")]
        for stroke, next_mode in steps:
            page.drag(strokes[stroke])
            state = wait_for(lambda m=next_mode: ((s := page.state)["mode"] == m or s["error"]) and s, 30, stroke)
            assert state["error"] == "", state["error"]
        page.drag(strokes["target"])
        wait_for(lambda: (s := page.state)["preview_reference"] is not None or s["error"], 30, "the preview")
        add = browser_page.get_by_role("button", name="Add to rig")
        wait_for(add.is_enabled, 10, "Add to rig to be enabled")
        add.click()
        state = wait_for(lambda: ((s := page.state)["posing"]["names"] or s["error"]) and s, 30, "the deformer")
        assert state["error"] == "" and state["deformers"] == ["deformer_1"] == state["posing"]["names"]

        # Pose & save: the slider, then strokes (the Posing tab's tool over the rig so far).
        browser_page.get_by_role("tab", name="Pose & save").click()
        wait_for(lambda: shown(page), 60, "the Pose & save view")
        readout = browser_page.locator(".widget-readout:visible")
        assert readout.count() == 1
        readout.click()
        browser_page.keyboard.press("Control+A")
        browser_page.keyboard.type("0.5")
        browser_page.keyboard.press("Enter")
        wait_for(lambda: page.state["posing"]["pose"] == [0.5], 30, "the slider's pose")
        # At α = 0.5 the lip is about 12 px below its rest place (the deformer's stroke is 25 px):
        # a reference along it, and a target 8 px lower.
        lip = np.array(strokes["reference"]) + [0, 12]
        page.drag(lip.tolist())
        wait_for(lambda: (s := page.state["posing"])["counts"]["reference"] == 1 or s["error"], 30, "the reference")
        page.drag((lip + [0, 8]).tolist())
        # The message comes before the pose is committed: wait for the pose itself.
        posed = wait_for(lambda: ((s := page.state["posing"])["counts"]["target"] == 1 and s["pose"] != [0.5]
                                  or s["error"]) and s, 60, "the stroke's pose")
        assert posed["error"] == "", posed["error"]
        x = posed["pose"]
        assert 0.55 < x[0] <= 1.0, x
        settle_posing(page)
        Image.fromarray(page.screenshot()).save(browser_artifacts / "articulation_3_posed.png")
        browser_page.get_by_role("button", name="Save").click()
        wait_for(lambda: "Saved" in (s := page.state["posing"])["message"] or s["error"], 30, "the save")
        assert (folder / "rig.json").is_file() and (folder / "session.json").is_file()

        # A new page, a new kernel: Load finds the same deformer and pose.
        first_kernel = page.state["pid"]
        state_path.unlink()
        browser_page.reload()
        page = Page(browser_page, url, state_path, viewport=".sketchrig-viewport:visible")
        assert page.state["pid"] != first_kernel and page.state["deformers"] == []
        browser_page.get_by_role("tab", name="Articulation").click()
        browser_page.get_by_role("tab", name="Pose & save").click()
        browser_page.get_by_role("button", name="Load").click()
        state = wait_for(lambda: ((s := page.state)["posing"]["pose"] == x or s["posing"]["error"]) and s, 60,
                         "the load")
        assert state["posing"]["error"] == "", state["posing"]["error"]
        assert state["deformers"] == ["deformer_1"] == state["posing"]["names"]
        assert state["posing"]["pose"] == x
        wait_for(lambda: shown(page), 60, "the loaded rig's view")
        settle_posing(page)
        Image.fromarray(page.screenshot()).save(browser_artifacts / "articulation_4_loaded.png")
