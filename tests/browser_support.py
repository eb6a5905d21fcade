"""Serving the PosingTool page with Voila and driving it with Playwright (tests and benchmarks).

Kept apart from the tests so that ``benchmarks/bench_browser.py`` measures
exactly the page the browser test checks.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np

APP = Path(__file__).resolve().parent / "browser_app"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
]

#: Records, in the page, every WebGL buffer upload (time, bytes): a new mesh
#: reaching the GPU is a position-sized upload, which is how we time "posed
#: mesh on screen" without reaching into pythreejs.
UPLOAD_HOOK = """
window.__uploads = [];
for (const C of [window.WebGLRenderingContext, window.WebGL2RenderingContext]) {
  if (!C) continue;
  for (const name of ['bufferData', 'bufferSubData']) {
    const original = C.prototype[name];
    C.prototype[name] = function(target, data, ...rest) {
      const bytes = data && data.byteLength !== undefined ? data.byteLength : -1;
      window.__uploads.push([performance.now(), bytes]);
      return original.call(this, target, data, ...rest);
    };
  }
}
"""


#: Decodes one Jupyter websocket message (protocol v1, binary: offsets, then channel, header, parent
#: header, metadata, content, buffers; or the older JSON text frame) into {channel, header,
#: parent_header, content}. Shared by the hooks below (``var`` and function declarations: each hook is
#: its own init script in one global scope, where a second ``const`` would be a SyntaxError).
_WIRE_DECODE = r"""
var __wireText = new TextDecoder();
function __wireDecode(data) {
  if (typeof data === 'string') return JSON.parse(data);
  const view = new DataView(data), n = Number(view.getBigUint64(0, true));
  const offsets = [];
  for (let i = 0; i < n; i++) offsets.push(Number(view.getBigUint64(8 * (i + 1), true)));
  const part = i => __wireText.decode(new Uint8Array(data, offsets[i], offsets[i + 1] - offsets[i]));
  return {channel: part(0), header: JSON.parse(part(1)), parent_header: JSON.parse(part(2)),
          content: JSON.parse(part(4))};
}
function __wireTap(note) {
  const send = WebSocket.prototype.send;
  WebSocket.prototype.send = function(data) { note('out', data); return send.call(this, data); };
  const Original = window.WebSocket;
  window.WebSocket = class extends Original {
    constructor(...args) { super(...args); this.addEventListener('message', e => note('in', e.data)); }
  };
}
"""

#: Records, in the page, the kernel messages of one widget model (``window.__commId``, set by the
#: test once the kernel named it) and the idle/busy statuses answering them, in wire order, so a
#: missing acknowledgement can be traced message by message (``Page.wire_log``).
WIRE_HOOK = _WIRE_DECODE + r"""
window.__wire = []; window.__wireSent = new Set();
(() => {
  function note(direction, data) {
    let m;
    try { m = __wireDecode(data); } catch (e) { return; }
    const content = m.content || {}, id = m.header && m.header.msg_id;
    const parent = m.parent_header && m.parent_header.msg_id;
    const type = m.header && m.header.msg_type;
    if (content.comm_id && content.comm_id === window.__commId) {
      const d = content.data || {}, state = d.state || {};
      if (direction === 'out') window.__wireSent.add(id);
      window.__wire.push([performance.now(), direction, type, d.method, Object.keys(state).join(','),
                          state.version, id, parent]);
    } else if (type === 'status' && window.__wireSent.has(parent)) {
      window.__wire.push([performance.now(), direction, type, content.execution_state, '', null, id, parent]);
    }
  }
  __wireTap(note);
})();
"""

#: Records, in the page, every camera frame a Webcam widget sends and every acknowledgement that
#: comes back (custom comm messages of type "frame" and "ack"), as [ms, "frame" | "ack", id], and
#: the most frames ever outstanding (sent, not yet acknowledged): the backlog, seen on the wire.
FRAME_HOOK = _WIRE_DECODE + r"""
window.__frames = []; window.__frameBacklog = 0; window.__frameBacklogMax = 0;
(() => {
  const outstanding = new Set();
  function note(direction, data) {
    let m;
    try { m = __wireDecode(data); } catch (e) { return; }
    const d = (m.content || {}).data || {};
    if (d.method !== 'custom' || !d.content) return;
    const kind = d.content.type;
    if (kind === 'frame' && direction === 'out') outstanding.add(d.content.session + ':' + d.content.id);
    else if (kind === 'ack' && direction === 'in') outstanding.delete(d.content.session + ':' + d.content.id);
    else return;
    window.__frames.push([performance.now(), kind, d.content.id]);
    window.__frameBacklog = outstanding.size;
    window.__frameBacklogMax = Math.max(window.__frameBacklogMax, outstanding.size);
  }
  __wireTap(note);
})();
"""


def missing_requirements() -> str | None:
    """Why the browser cannot run here, or None."""
    if not Path(CHROMIUM).exists():
        return f"{CHROMIUM} is not installed (apt-get install chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright (python) is not installed"
    if shutil.which("voila") is None:
        try:
            import voila  # noqa: F401
        except ImportError:
            return "voila is not installed"
    return None


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@contextlib.contextmanager
def voila_server(state_path, face="demo", antialias=False, extra_env=None, timeout=90, notebook="posing.ipynb"):
    """Serve a notebook of tests/browser_app with Voila on 127.0.0.1, as ``sketchrig demo`` does; yields the URL.

    The options and environment are the demo's own (:func:`sketchrig_nb.cli.voila_options`):
    what these tests check is what a user of the demo gets.
    """
    from sketchrig_nb.cli import voila_environment, voila_options

    port = free_port()
    env = voila_environment(dict(os.environ, SKETCHRIG_BROWSER_STATE=str(state_path), SKETCHRIG_BROWSER_FACE=face,
                                 SKETCHRIG_BROWSER_ANTIALIAS="1" if antialias else "0", **(extra_env or {})))
    command = [sys.executable, "-m", "voila", notebook, "--no-browser", f"--port={port}", *voila_options()]
    yield from _serve(command, APP, env, f"http://127.0.0.1:{port}/", "",
                      Path(state_path).with_suffix(".voila.log"), timeout)


def _jupyter_root(root, lab_settings=True):
    """A copy of the browser app in ``root`` and private Jupyter settings; returns (root, environment).

    The copy keeps the server from ever saving outputs into the repository's
    notebooks; the settings turn off news and update checks (requests to the
    internet, which fail offline).
    """
    root = Path(root)
    shutil.copytree(APP, root / "app", dirs_exist_ok=True, ignore=shutil.ignore_patterns("__pycache__"))
    settings = root / "settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True, exist_ok=True)
    if lab_settings:
        (settings / "notification.jupyterlab-settings").write_text('{"fetchNews": "false", "checkForUpdates": false}')
    env = dict(os.environ, SKETCHRIG_BROWSER_ANTIALIAS="0", JUPYTERLAB_SETTINGS_DIR=str(root / "settings"),
               JUPYTER_RUNTIME_DIR=str(root / "runtime"))
    return root, env


def _server_options(root, port):
    # Nagle's algorithm off on the kernel's websocket, as sketchrig_nb.demo_app.websocket recommends.
    from sketchrig_nb.demo_app.websocket import CLASS_NAME

    return ["--allow-root", "--no-browser", f"--port={port}", "--ServerApp.ip=127.0.0.1",
            "--IdentityProvider.token=", "--ServerApp.password=", f"--ServerApp.root_dir={root / 'app'}",
            f"--ServerApp.kernel_websocket_connection_class={CLASS_NAME}"]


@contextlib.contextmanager
def lab_server(state_path, root, timeout=90, notebook="posing.ipynb"):
    """JupyterLab on 127.0.0.1 over a copy of the browser app in ``root``; yields the notebook's URL."""
    root, env = _jupyter_root(root)
    env["SKETCHRIG_BROWSER_STATE"] = str(state_path)
    port = free_port()
    command = [sys.executable, "-m", "jupyter", "lab", *_server_options(root, port),
               f"--LabApp.workspaces_dir={root / 'workspaces'}",
               "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate", "--LabApp.news_url=None",
               "--LabApp.extension_manager=readonly"]
    yield from _serve(command, root / "app", env, f"http://127.0.0.1:{port}/", f"lab/tree/{notebook}",
                      Path(state_path).with_suffix(".lab.log"), timeout)


@contextlib.contextmanager
def notebook_server(state_path, root, timeout=90, notebook="posing.ipynb"):
    """Notebook 7 on 127.0.0.1 over a copy of the browser app in ``root``; yields the notebook's URL."""
    root, env = _jupyter_root(root, lab_settings=False)
    env["SKETCHRIG_BROWSER_STATE"] = str(state_path)
    port = free_port()
    command = [sys.executable, "-m", "jupyter", "notebook", *_server_options(root, port),
               f"--JupyterNotebookApp.workspaces_dir={root / 'workspaces'}"]
    yield from _serve(command, root / "app", env, f"http://127.0.0.1:{port}/", f"notebooks/{notebook}",
                      Path(state_path).with_suffix(".notebook.log"), timeout)


def _serve(command, cwd, env, base, path, log_path, timeout):
    log = open(log_path, "w")
    process = subprocess.Popen(command, cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.time() + timeout
        while True:
            if process.poll() is not None:
                raise RuntimeError(f"{command[2]} exited with {process.returncode}; see {log.name}")
            try:
                # Any HTTP answer means the server is up; the page itself would start a kernel.
                urllib.request.urlopen(base + "static/no-such-file", timeout=2)
                break
            except urllib.error.HTTPError:
                break
            except OSError:
                if time.time() > deadline:
                    raise RuntimeError(f"{command[2]} did not answer on {base} within {timeout} s") from None
                time.sleep(0.3)
        yield base + path
    finally:
        stop(process, 15)
        log.close()


def stop(process, grace: float) -> None:
    """End a server: SIGTERM, then SIGKILL if it has not exited within ``grace`` seconds."""
    process.terminate()
    try:
        process.wait(grace)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(5)


#: Page and console errors the browser tests accept: upstream bugs we cannot fix from here, each
#: matched as narrowly as we can (message, and where it is thrown) and tied to its upstream issue.
#: Everything else a page logs as an error fails the test (see :class:`PageErrors`).
KNOWN_ERRORS = (
    {
        "message": "the server responded with a status of 403 (Forbidden)",
        "where": "/voila/api/shutdown/",
        "issue": "https://github.com/voila-dashboards/voila/issues/1458",
        "why": "Voila 0.5's page sends a shutdown beacon when it unloads (a reload), which its server refuses "
               "without the _xsrf cookie the page never sets; sketchrig_nb.demo_app.kernels ends the kernel "
               "itself.",
    },
    {
        "message": "Cannot read properties of undefined (reading 'schema')",
        "where": "/static/notebook/notebook_core.",
        "issue": "https://github.com/jupyter/notebook/issues/7862",
        "why": "Notebook 7's shortcuts plugin reads registry.plugins[id].schema before that plugin's "
               "settings loaded (a start-up race, thrown as an uncaught page error); nothing of ours runs yet.",
    },
)


class PageErrors:
    """Collects a page's uncaught errors and console errors, and tells the listed ones apart.

    Warnings are not collected: the front ends log dozens (shared-module
    versions, WebGL performance notes) that say nothing about our code.

    Parameters
    ----------
    page : playwright Page
    known : sequence of dict
        :data:`KNOWN_ERRORS` entries: ``message`` must occur in the error's
        text and ``where`` in its stack or source URL.
    """

    def __init__(self, page, known=KNOWN_ERRORS):
        self.known = known
        self.errors = []
        page.on("pageerror", lambda error: self.errors.append(
            {"kind": "pageerror", "text": str(error), "where": error.stack or ""}))
        page.on("console", self._on_console)

    def _on_console(self, message):
        if message.type != "error":
            return
        location = message.location or {}
        self.errors.append({"kind": "console", "text": message.text, "where": location.get("url", "")})

    def issue(self, error):
        """The upstream issue that explains ``error``, or None if it is not on the list."""
        for entry in self.known:
            if entry["message"] in error["text"] and entry["where"] in error["where"]:
                return entry["issue"]
        return None

    def unexpected(self) -> list:
        return [error for error in self.errors if self.issue(error) is None]

    def check(self):
        """Raise AssertionError listing every error not on the list."""
        unexpected = self.unexpected()
        assert not unexpected, "the page logged errors not on browser_support.KNOWN_ERRORS:\n" + "\n".join(
            f"  {e['kind']}: {e['text']}  (at {e['where'][:300]})" for e in unexpected)


@contextlib.contextmanager
def chromium_page(width=1100, height=900, check_errors=True, scrollbars=False, args=()):
    """A Chromium page (software WebGL); on a clean exit, fails on page or console errors not listed.

    The collector is ``page.errors`` (a :class:`PageErrors`). Playwright
    hides scrollbars (``--hide-scrollbars``); ``scrollbars=True`` shows them,
    as an ordinary desktop browser does. ``args`` are further Chromium
    switches (a fake camera: :func:`fake_camera_args`).
    """
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=[*CHROMIUM_ARGS, *args],
                                             ignore_default_args=["--hide-scrollbars"] if scrollbars else None)
        try:
            page = browser.new_page(viewport={"width": width, "height": height}, device_scale_factor=1)
            page.errors = PageErrors(page)
            page.add_init_script(UPLOAD_HOOK)
            page.add_init_script(WIRE_HOOK)
            page.add_init_script(FRAME_HOOK)
            yield page
            if check_errors:
                page.errors.check()
        finally:
            browser.close()


def write_y4m(clip, path, size=(320, 240), max_frames=None) -> int:
    """Write a video file as an uncompressed .y4m (4:2:0) for Chromium's fake camera; returns the frame count.

    Chromium's ``--use-file-for-fake-video-capture`` reads .y4m or .mjpeg; a
    y4m is a one-line header and, per frame, ``FRAME`` and the I420 planes.
    """
    import cv2

    width, height = size
    capture = cv2.VideoCapture(str(clip))
    fps = capture.get(cv2.CAP_PROP_FPS) or 25.0
    count = 0
    with open(path, "wb") as out:
        out.write(f"YUV4MPEG2 W{width} H{height} F{int(round(fps))}:1 Ip A1:1 C420jpeg\n".encode())
        while max_frames is None or count < max_frames:
            ok, frame = capture.read()
            if not ok:
                break
            frame = cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA)
            out.write(b"FRAME\n" + cv2.cvtColor(frame, cv2.COLOR_BGR2YUV_I420).tobytes())
            count += 1
    capture.release()
    if count == 0:
        raise RuntimeError(f"OpenCV read no frames from {clip}")
    return count


def fake_camera_args(video_file=None, allow=True) -> list:
    """Chromium switches for a fake camera: the frames of ``video_file`` (.y4m), or a test pattern.

    ``allow=False`` leaves the permission prompt to be refused
    (``--deny-permission-prompts``), as a person pressing Block would.
    """
    args = ["--use-fake-device-for-media-stream"]
    if video_file is not None:
        args.append(f"--use-file-for-fake-video-capture={video_file}")
    args.append("--use-fake-ui-for-media-stream" if allow else "--deny-permission-prompts")
    return args


def read_state(path) -> dict | None:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def wait_for(predicate, timeout, what, interval=0.1):
    """Poll ``predicate()`` until it returns something truthy; raise a readable error otherwise."""
    deadline = time.time() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.time() > deadline:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


def run_all(page, timeout, ready=".sketchrig-viewport canvas"):
    """JupyterLab and Notebook 7 open the notebook unexecuted: Run > Run All Cells once the kernel is idle.

    Both have the menu command ``runmenu:run-all`` and the toolbar's
    execution indicator, whose ``data-status`` says when the kernel is idle.
    Returns once ``ready`` (a selector of what the notebook shows) is in the page.
    """
    page.wait_for_selector(".jp-Notebook", timeout=timeout * 1000)
    page.wait_for_selector('.jp-Notebook-ExecutionIndicator[data-status="idle"]', state="attached",
                           timeout=timeout * 1000)
    for _ in range(3):  # the menu bar may not take the first click while the page settles
        page.get_by_role("menuitem", name="Run", exact=True).click()
        page.locator('li[data-command="runmenu:run-all"]').click()
        try:
            page.wait_for_selector(ready, state="attached", timeout=30000)
            return
        except Exception:  # noqa: BLE001 - playwright's TimeoutError; try the menu again
            page.keyboard.press("Escape")
    raise TimeoutError("the front end did not run the notebook")


class Page:
    """The PosingTool page: its viewport's place on the page, strokes, screenshots."""

    def __init__(self, page, url, state_path, load_timeout=120, run_all=False, viewport=".sketchrig-viewport"):
        """``viewport``: the selector of the view strokes go to (``".sketchrig-viewport:visible"`` on a
        page of several tools in tabs: the one on show)."""
        self.page, self.state_path = page, state_path
        page.goto(url)
        if run_all:
            self._run_all(load_timeout)
        page.wait_for_selector(".sketchrig-viewport canvas", state="attached", timeout=load_timeout * 1000)
        self.viewport = page.locator(viewport)
        first = wait_for(lambda: read_state(state_path), 60, "the kernel's first state file")
        if first.get("position_model"):  # see WIRE_HOOK
            page.evaluate("id => { window.__commId = id; }", first["position_model"])
        self.viewport.scroll_into_view_if_needed()
        self.box = wait_for(lambda: self.viewport.bounding_box(), 30, "the viewport's layout")
        wait_for(lambda: self.rendered(), 60, "the face to be rendered")

    def _run_all(self, timeout):
        run_all(self.page, timeout)

    @property
    def state(self) -> dict:
        return wait_for(lambda: read_state(self.state_path), 10, "a readable state file")

    def screenshot(self, path=None) -> np.ndarray:
        import io

        from PIL import Image

        # Clip the page to the viewport's pixels: the element may sit at a fractional
        # offset (text above it), and the compositor snaps it to whole pixels.
        box = self.viewport.bounding_box()
        clip = {"x": round(box["x"]), "y": round(box["y"]), "width": round(box["width"]),
                "height": round(box["height"])}
        png = self.page.screenshot(clip=clip, path=None if path is None else str(path))
        return np.array(Image.open(io.BytesIO(png)).convert("RGB"))

    def rendered(self) -> bool:
        image = self.screenshot()
        return (np.abs(image.astype(int) - 255).sum(axis=2) > 60).mean() > 0.05

    def drag(self, pixels, steps=2):
        """Press, move through ``pixels`` (viewport coordinates) and release, as a person would."""
        # Read the place every time: text above the view (help, messages) may have reflowed.
        self.viewport.scroll_into_view_if_needed()
        self.box = self.viewport.bounding_box()
        x0, y0 = self.box["x"], self.box["y"]
        mouse = self.page.mouse
        mouse.move(x0 + pixels[0][0], y0 + pixels[0][1])
        mouse.down()
        for x, y in pixels[1:]:
            mouse.move(x0 + x, y0 + y, steps=steps)
        mouse.up()

    def now(self) -> float:
        return self.page.evaluate("performance.now()")

    def uploads(self, since=0.0, nbytes=None):
        uploads = self.page.evaluate("window.__uploads")
        return [u for u in uploads if u[0] >= since and (nbytes is None or u[1] == nbytes)]

    def wire_log(self) -> list:
        """The kernel messages of the position attribute and their statuses, as the page saw them (WIRE_HOOK)."""
        return self.page.evaluate("window.__wire || []")

    def settle(self, timeout=30, ack_wait=30):
        """Wait until the kernel is idle and the page acknowledged every geometry push, then two frames.

        The acknowledgement is pythreejs syncing the position attribute's
        version back (see ``Viewport._on_geometry_ack``). Every mesh sent
        must be acknowledged, in every front end: one that never is caps live
        updates at the viewport's 0.5 s timeout. ``ack_wait`` is generous for
        a loaded machine (an acknowledgement takes well under a second); a
        lost one fails with the viewport's accounting and the position
        model's messages as the page saw them (:data:`WIRE_HOOK`).
        (JupyterLab 4 and Notebook 7 used to lose the count of one in about
        three runs: their reports were handled on a kernel subshell's thread
        while a push was under way on the main one; see
        ``sketchrig_nb/widgets/_backpressure.py``. Later, Notebook 7 once
        timed out here with the kernel's count right: the state file held a
        state taken before the last acknowledgement and written after it, by
        the other thread; the recorders now take and write a state under one
        lock, see ``browser_app.app.StateRecorder``.)
        """
        wait_for(lambda: (s := read_state(self.state_path)) and not s["busy"], timeout, "the kernel to finish posing")
        try:
            wait_for(lambda: (s := read_state(self.state_path)) and s["in_flight"] <= 0, ack_wait,
                     "the page to acknowledge the last mesh sent")
        except TimeoutError as error:
            keys = ("pushes", "sent", "applied", "acks", "page_version", "version_base", "in_flight")
            state = read_state(self.state_path) or {}
            message = f"{error}: {({k: state.get(k) for k in keys})}"
            nbytes = state.get("n_vertices", 0) * 12
            message += f"; position-sized uploads in the page: {len(self.uploads(nbytes=nbytes))}"
            message += "; the position model's messages (ms, direction, type, method, keys, version, id, parent):\n"
            message += "\n".join(str(entry) for entry in self.wire_log())
            raise TimeoutError(message) from None
        self.page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        if os.environ.get("SKETCHRIG_BROWSER_TRACE"):  # debugging: the page's side of the trace
            Path(os.environ["SKETCHRIG_BROWSER_TRACE"] + ".page").write_text(json.dumps(self.wire_log()))


#: Each view's box and content sizes, in the page (scrollbars take room from clientWidth/clientHeight).
VIEW_SIZES = """() => [...document.querySelectorAll('.sketchrig-viewport')].map(v => ({
    client: [v.clientWidth, v.clientHeight], scroll: [v.scrollWidth, v.scrollHeight],
    offset: [v.offsetWidth, v.offsetHeight]}))"""


def assert_no_scrollbars(page):
    """Every 3D view on the page fits its box: its content is no larger than its client area."""
    sizes = page.evaluate(VIEW_SIZES)
    assert sizes, "no .sketchrig-viewport on the page"
    for size in sizes:
        assert size["scroll"][0] <= size["client"][0] and size["scroll"][1] <= size["client"][1], \
            f"the view scrolls (content larger than its box, px): {size}"
        assert size["client"] == size["offset"], f"the view shows scrollbars: {size}"
    return sizes


def marker_centres(image, colors, tolerance=60):
    """Centroid (x, y) in pixels of the pixels of each pure marker colour, NaN when absent."""
    centres = []
    for color in colors:
        mask = np.abs(image.astype(int) - np.array(color)).sum(axis=2) < tolerance
        ys, xs = np.nonzero(mask)
        # +0.5: a pixel's centre, the point the projection formula refers to.
        centres.append([xs.mean() + 0.5, ys.mean() + 0.5] if len(xs) else [np.nan, np.nan])
    return np.array(centres)


def kernel_processes(root_pid) -> list:
    """(pid, resident MB) of every ipykernel process descending from ``root_pid`` (Linux /proc)."""
    children = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], list(children.get(int(root_pid), []))
    while todo:
        pid = todo.pop()
        todo.extend(children.get(pid, []))
        try:
            command = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
            status = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            continue
        if b"ipykernel" in command:
            rss = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:")), 0)
            found.append((pid, rss / 1024))
    return found

