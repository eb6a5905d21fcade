"""The documentation site as a reader opens it: served over http on 127.0.0.1, its pictures loaded.

The test reads the site that the README's test command builds before pytest runs
(``python -m sphinx -W -b html docs docs/_build/html``, which executes the three
tutorials once), so CI executes the notebooks once, not twice. Where that build is
absent (pytest run on its own) the test builds the site itself into a temporary
folder first, executing the tutorials: a few minutes. ``SKETCHRIG_DOCS_HTML``
names another built site.
"""
from __future__ import annotations

import contextlib
import functools
import http.server
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from browser_support import CHROMIUM, chromium_page

ROOT = Path(__file__).resolve().parents[1]
BUILT = ROOT / "docs" / "_build" / "html"
TUTORIALS = ("01_articulation", "02_blendshape_posing", "03_video_animation")

pytestmark = pytest.mark.browser

if not Path(CHROMIUM).exists():
    pytest.skip(f"browser test skipped: {CHROMIUM} is not installed (apt-get install chromium)",
                allow_module_level=True)
pytest.importorskip("playwright.sync_api", reason="browser test skipped: playwright (python) is not installed")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The built site's folder: the README command's build, or one made here."""
    given = os.environ.get("SKETCHRIG_DOCS_HTML")
    folder = Path(given) if given else BUILT
    if (folder / "index.html").exists():
        return folder
    if given:
        pytest.fail(f"SKETCHRIG_DOCS_HTML={given} holds no index.html")
    pytest.importorskip("myst_nb", reason="the docs extra is not installed (pip install -e '.[docs]')")
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, SKETCHRIG_DOCS_CACHE=str(out / ".jupyter_cache"), MPLBACKEND="Agg")
    command = [sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", str(ROOT / "docs"), str(out / "html")]
    build = subprocess.run(command, env=env, capture_output=True, text=True, timeout=1800)
    assert build.returncode == 0, build.stderr[-4000:]
    return out / "html"


@contextlib.contextmanager
def served(folder: Path):
    """A static http server for ``folder`` on 127.0.0.1; yields its base URL."""
    handler = functools.partial(_QuietHandler, directory=str(folder))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(10)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):  # noqa: A002  (the base class's name)
        pass


def _pictures(page, url):
    """(src, naturalWidth) of every <img> of the page at ``url``, once it has loaded."""
    response = page.goto(url, wait_until="load", timeout=60_000)
    assert response is not None and response.ok, f"{url}: {response and response.status}"
    return page.evaluate("Array.from(document.images)"
                         ".map(i => [i.getAttribute('src'), i.complete ? i.naturalWidth : 0])")


def test_index_and_tutorials_show_their_pictures(site):
    with served(site) as base, chromium_page(check_errors=False) as page:
        index = _pictures(page, base + "index.html")
        assert index, "the index shows no picture"
        assert all(width > 0 for _, width in index), f"pictures not loaded on the index: {index}"
        assert page.locator("a[href='tutorials/index.html']").count() > 0, "the index links no tutorials"

        snapshots = _pictures(page, base + "tutorials/index.html")
        assert len(snapshots) >= 3 and all(width > 0 for _, width in snapshots), snapshots

        for name in TUTORIALS:
            pictures = _pictures(page, base + f"tutorials/{name}.html")
            drawn = [src for src, _ in pictures if "_images/" in src]
            # Executed at build time: the notebook's own renders, not placeholders.
            assert len(drawn) >= 3, f"{name}: {len(drawn)} executed pictures ({pictures})"
            assert all(width > 0 for _, width in pictures), f"{name}: pictures not loaded: {pictures}"
