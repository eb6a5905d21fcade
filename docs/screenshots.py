"""Take the screenshots in docs/: the demo page's two tabs, and notebook 02's tool in JupyterLab.

    python docs/screenshots.py [--only demo|lab]

Serves ``sketchrig demo`` (Voila) and JupyterLab on 127.0.0.1, drives
Debian's Chromium with Playwright (the browser tests' set-up, see
tests/browser_support.py), draws the strokes a person would, and writes
``docs/demo_posing.png``, ``docs/demo_articulation.png`` and
``docs/jupyterlab_posing.png`` (at most about 300 KB each).
"""
from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import browser_support  # noqa: E402
from browser_support import chromium_page, free_port, wait_for  # noqa: E402

from sketchrig_nb import datasets  # noqa: E402
from sketchrig_nb.cli import voila_command  # noqa: E402

DOCS = ROOT / "docs"
_serve = contextlib.contextmanager(browser_support._serve)  # a server process for the with-block


def brow_strokes(camera):
    """Reference along the left brow and a target 4 to 12 px above it, higher in the middle (view pixels)."""
    rig = datasets.demo_face()
    brow = camera.project(rig.rest_vertices[datasets.demo_face_features()["brow_L"]])[0]
    bend = np.sin(np.linspace(0, np.pi, len(brow)))
    return brow, brow - np.column_stack([np.zeros(len(brow)), 12 * (0.3 + 0.7 * bend)])


def drag(page, viewport, pixels, steps=2):
    """Press, move through ``pixels`` (viewport coordinates) and release."""
    viewport.scroll_into_view_if_needed()
    box = viewport.bounding_box()
    mouse = page.mouse
    mouse.move(box["x"] + pixels[0][0], box["y"] + pixels[0][1])
    mouse.down()
    for x, y in pixels[1:]:
        mouse.move(box["x"] + x, box["y"] + y, steps=steps)
    mouse.up()


def save(page, path, clip=None):
    """A screenshot as PNG, in 256 colours if full colour would pass 300 KB."""
    import io

    from PIL import Image

    image = Image.open(io.BytesIO(page.screenshot(clip=clip))).convert("RGB")
    image.save(path, optimize=True)
    if path.stat().st_size > 300_000:  # a palette keeps it small; shading gets a little banded
        image.quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(path, optimize=True)
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)")


def visible_viewport(page):
    return page.locator(".sketchrig-viewport:visible").first


def tool_clip(viewport, left_pad=10, top=210, right=380, bottom=70):
    """The part of the page around a tool: its toolbars above the view, the sliders or list to the right."""
    box = viewport.bounding_box()
    x, y = max(box["x"] - left_pad, 0), max(box["y"] - top, 0)
    return {"x": x, "y": y, "width": box["width"] + left_pad + right, "height": box["y"] - y + box["height"] + bottom}


def demo_page(tmp):
    port = free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with _serve(voila_command(port), ROOT, env, f"http://127.0.0.1:{port}/", "", Path(tmp) / "voila.log", 90) as url, \
            chromium_page(1160, 1000) as page:
        page.goto(url)
        page.wait_for_selector(".sketchrig-viewport canvas", timeout=180_000)
        page.wait_for_timeout(3000)  # the first software-GL frames
        camera = datasets.demo_camera()
        reference, target = brow_strokes(camera)
        viewport = visible_viewport(page)
        drag(page, viewport, reference)
        page.get_by_text("Now draw the target").first.wait_for(timeout=30_000)
        drag(page, viewport, target)
        page.get_by_text("Posed in").first.wait_for(timeout=60_000)
        page.wait_for_timeout(2500)
        save(page, DOCS / "demo_posing.png", {"x": 0, "y": 0, "width": 1160, "height": 880})

        page.get_by_role("tab", name="Articulation").click()
        page.wait_for_timeout(2500)
        viewport = visible_viewport(page)
        sys.path.insert(0, str(ROOT / "tests" / "browser_app"))
        from articulation_app import strokes

        scripted = strokes(camera)
        drag(page, viewport, scripted["general"])
        page.get_by_text("Now the specific lasso").first.wait_for(timeout=30_000)
        drag(page, viewport, scripted["specific"])
        page.get_by_text("Use estimated curve").first.wait_for(timeout=30_000)
        page.wait_for_timeout(1500)
        drag(page, viewport, scripted["reference"])
        page.get_by_text("Now draw the target").first.wait_for(timeout=30_000)
        drag(page, viewport, scripted["target"])
        page.get_by_text("Adjust, then Add to rig").first.wait_for(timeout=30_000)
        page.wait_for_timeout(2500)
        save(page, DOCS / "demo_articulation.png", tool_clip(viewport, left_pad=24, top=170, right=400))


def lab_notebook(tmp):
    """Notebook 02 run in JupyterLab, its last cell's PosingTool used once (the left brow raised)."""
    root = Path(tmp) / "lab"
    (root / "app").mkdir(parents=True)
    shutil.copy(ROOT / "notebooks" / "02_blendshape_posing.ipynb", root / "app" / "02_blendshape_posing.ipynb")
    settings = root / "settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text('{"fetchNews": "false", "checkForUpdates": false}')
    port = free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT), JUPYTERLAB_SETTINGS_DIR=str(root / "settings"),
               JUPYTER_RUNTIME_DIR=str(root / "runtime"))
    env.pop("SKETCHRIG_DATA", None)  # the ICT section then skips, saying so: a shorter run
    command = [sys.executable, "-m", "jupyter", "lab", "--allow-root", "--no-browser", f"--port={port}",
               "--ServerApp.ip=127.0.0.1", "--IdentityProvider.token=", "--ServerApp.password=",
               f"--ServerApp.root_dir={root / 'app'}", f"--LabApp.workspaces_dir={root / 'workspaces'}",
               "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate", "--LabApp.news_url=None",
               "--LabApp.extension_manager=readonly"]
    with _serve(command, root / "app", env, f"http://127.0.0.1:{port}/", "lab/tree/02_blendshape_posing.ipynb",
                root / "lab.log", 90) as url, chromium_page(1500, 1250) as page:
        page.goto(url)
        page.wait_for_selector(".jp-Notebook", timeout=120_000)
        page.get_by_text("| Idle").first.wait_for(timeout=120_000)
        page.get_by_role("menuitem", name="Run", exact=True).click()
        page.locator('li[data-command="runmenu:run-all"]').click()
        page.wait_for_selector(".sketchrig-viewport canvas", state="attached", timeout=300_000)
        viewport = page.locator(".sketchrig-viewport").first
        viewport.scroll_into_view_if_needed()
        wait_for(lambda: viewport.bounding_box(), 30, "the tool's layout")
        page.wait_for_timeout(4000)
        reference, target = brow_strokes(datasets.demo_camera().dolly(0.9))
        drag(page, viewport, reference)
        page.get_by_text("Now draw the target").first.wait_for(timeout=30_000)
        drag(page, viewport, target)
        page.get_by_text("Posed in").first.wait_for(timeout=60_000)
        page.wait_for_timeout(2500)
        # The tool's top (its toolbars) at the top of the notebook panel, the view and sliders below.
        viewport.evaluate("v => v.scrollIntoView({block: 'center'})")
        page.wait_for_timeout(500)
        save(page, DOCS / "jupyterlab_posing.png", tool_clip(viewport, left_pad=80, top=150, right=420, bottom=40))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("demo", "lab"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.only in (None, "demo"):
            demo_page(tmp)
        if args.only in (None, "lab"):
            lab_notebook(tmp)


if __name__ == "__main__":
    main()
