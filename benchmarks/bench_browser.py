"""End-to-end PosingTool timings in a real browser (Voila + Debian's Chromium, software GL).

Run:  python benchmarks/bench_browser.py [--repeats 5] [--faces demo,ict] [--no-live]

For each face (the demo face; the ICT face too when ``SKETCHRIG_DATA`` holds
``ict-facekit/``) it serves ``tests/browser_app/posing.ipynb`` on 127.0.0.1,
draws a reference along the lower lip and then, ``repeats`` times, a target
stroke below it (resetting the pose in between), and reports:

* stroke end to posed mesh on screen: from the page's ``mouseup`` to the
  WebGL upload of the final mesh (three.js uploads a changed attribute in
  the render that draws it), median and range. With live posing a live
  mesh is being drawn when the pen lifts, so the final one waits for that
  frame; ``--no-live`` measures the tool without live posing;
* the kernel's share: the ``pose`` call's own time;
* live posing while dragging: meshes drawn per second during the stroke
  (position uploads / stroke duration), with the pen emulated at 60 events a
  second from inside the page, as a real pointer would deliver them; and
  the kernel's side of one live update (solve, full-mesh deform, normals
  and the geometry push), which bounds the rate a faster browser could reach.

First, issue 28's figures in the packaged demo (``sketchrig demo``'s own Voila command, the Posing tab,
live posing on, antialiasing as the tool asks for it, so off once the page reports SwiftShader): a
20-point target stroke from the pen's lift to the kernel's handler (its busy status for the mouse_up
message), to the handler's end (idle: posed, mesh sent) and to the posed mesh's WebGL upload; an
orbit step from a mouse move to the end of the frame that draws it (readPixels waits for SwiftShader),
and from the release to the kernel's handling of the camera report. Medians and maxima, with the
machine (``--demo-only``, ``--no-demo``).

Numbers are for this machine's software GL (SwiftShader) on 2 cores shared
by the kernel, the browser and Voila; a GPU makes the browser side far cheaper.
Results are printed and written to ``artifacts/browser/bench_browser.json``.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from browser_support import Page, chromium_page, missing_requirements, voila_server, wait_for  # noqa: E402

#: Emulated pen: events every 1000/60 ms along the stroke, dispatched in the page.
PEN = """
async ([points, left, top, interval]) => {
  const canvas = document.querySelector('.sketchrig-viewport canvas.lm-Widget') ||
                 document.querySelectorAll('.sketchrig-viewport canvas')[1];
  const fire = (type, x, y) => canvas.dispatchEvent(new MouseEvent(type, {
      clientX: left + x, clientY: top + y, bubbles: true, cancelable: true, buttons: type === 'mouseup' ? 0 : 1}));
  const sleep = ms => new Promise(r => setTimeout(r, ms));
  const start = performance.now();
  fire('mousedown', points[0][0], points[0][1]);
  for (const [x, y] of points.slice(1)) { await sleep(interval); fire('mousemove', x, y); }
  const up = performance.now();
  fire('mouseup', points[points.length - 1][0], points[points.length - 1][1]);
  return [start, up];
}
"""


#: Records, in the page, the kernel's busy/idle statuses answering the page's mouse_up events (ipycanvas) and
#: its camera reports (pythreejs, a state update holding the quaternion): when a message reached the kernel
#: (busy) and when its handler had finished and sent its replies (idle). An init script, like WIRE_HOOK.
KERNEL_REPLIES = r"""
window.__replies = {sent: {}, status: []};
(() => {
  const text = new TextDecoder();
  function decode(data) {
    if (typeof data === 'string') return JSON.parse(data);
    const view = new DataView(data), n = Number(view.getBigUint64(0, true)), offsets = [];
    for (let i = 0; i < n; i++) offsets.push(Number(view.getBigUint64(8 * (i + 1), true)));
    const part = i => text.decode(new Uint8Array(data, offsets[i], offsets[i + 1] - offsets[i]));
    return {header: JSON.parse(part(1)), parent_header: JSON.parse(part(2)), content: JSON.parse(part(4))};
  }
  function kind(m) {
    const d = (m.content || {}).data || {};
    if (d.method === 'custom' && d.content && d.content.event === 'mouse_up') return 'mouse_up';
    if (d.method === 'update' && d.state && 'quaternion' in d.state) return 'camera';
    return null;
  }
  function note(direction, data) {
    let m;
    try { m = decode(data); } catch (e) { return; }
    const id = m.header && m.header.msg_id, type = m.header && m.header.msg_type;
    if (direction === 'out') {
      const k = kind(m);
      if (k) window.__replies.sent[id] = [k, performance.now()];
    } else if (type === 'status') {
      const parent = m.parent_header && m.parent_header.msg_id;
      if (parent in window.__replies.sent)
        window.__replies.status.push([parent, m.content.execution_state, performance.now()]);
    }
  }
  const Base = window.WebSocket;
  window.WebSocket = class extends Base {
    constructor(...args) { super(...args); this.addEventListener('message', e => note('in', e.data)); }
    send(data) { note('out', data); return super.send(data); }
  };
})();
"""

#: One orbit drag in the page (view mode): press on the renderer, ``moves`` mouse moves ``interval`` ms apart
#: after the last frame, release. Each step is timed from the mousemove to the end of the WebGL frame that
#: draws it (OrbitControls' change event, pythreejs' requestAnimationFrame, three.js' draw calls, then a
#: one-pixel readPixels, which waits until SwiftShader has finished drawing).
ORBIT = """
async ([left, top, x, y, dx, dy, moves, interval]) => {
  const canvas = document.querySelector('.sketchrig-viewport .jupyter-threejs canvas');
  const gl = canvas.getContext('webgl') || canvas.getContext('webgl2');  // three.js r97 asks for 'webgl'
  if (!window.__draws) {
    window.__draws = 0;
    for (const C of [window.WebGLRenderingContext, window.WebGL2RenderingContext]) {
      if (!C) continue;
      for (const name of ['drawElements', 'drawArrays']) {
        const original = C.prototype[name];
        C.prototype[name] = function (...args) { window.__draws++; return original.apply(this, args); };
      }
    }
  }
  const frame = () => new Promise(r => requestAnimationFrame(r));
  const sleep = ms => new Promise(r => setTimeout(r, ms));
  const fire = (target, type, px, py) => target.dispatchEvent(new MouseEvent(type, {
      clientX: left + px, clientY: top + py, bubbles: true, cancelable: true, button: 0,
      buttons: type === 'mouseup' ? 0 : 1}));
  fire(canvas, 'mousedown', x, y);
  const steps = [];
  for (let i = 1; i <= moves; i++) {
    await sleep(interval);
    const before = window.__draws, start = performance.now();
    fire(document, 'mousemove', x + dx * i, y + dy * i);
    while (window.__draws === before && performance.now() - start < 5000) await frame();
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array(4));
    steps.push(performance.now() - start);
  }
  const up = performance.now();
  fire(document, 'mouseup', x + dx * moves, y + dy * moves);
  return [steps, up];
}
"""


def kernel_reply(page, kind, since):
    """(reached, handled) ms after ``since`` for the first ``kind`` message the page sent after it: when the
    kernel said busy for it (its handler started) and idle (the handler finished, its replies sent)."""
    replies = page.page.evaluate("window.__replies")
    ids = sorted((t, i) for i, (k, t) in replies["sent"].items() if k == kind and t >= since)
    if not ids:
        return float("nan"), float("nan")
    sent, first = ids[0]
    states = {state: t for parent, state, t in replies["status"] if parent == first}
    return states.get("busy", float("nan")) - since, states.get("idle", float("nan")) - since


def resample(points, n):
    """``n`` points evenly along a polyline (a pen stroke of ``n`` events)."""
    import numpy as np

    points = np.asarray(points, dtype=float)
    lengths = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    at = np.linspace(0, lengths[-1], n)
    return np.column_stack([np.interp(at, lengths, points[:, k]) for k in range(2)]).tolist()


def densify(points, spacing=3.0):
    """The stroke with a point every ``spacing`` pixels (a pen sends many small moves)."""
    import numpy as np

    points = np.asarray(points, dtype=float)
    out = [points[0]]
    for p, q in zip(points[:-1], points[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(q - p) / spacing)))
        out.extend(p + (q - p) * t for t in np.linspace(0, 1, n + 1)[1:])
    return np.array(out).tolist()


def pen(page, points, interval_ms=1000 / 60):
    box = page.box = page.viewport.bounding_box()
    return page.page.evaluate(PEN, [points, box["x"], box["y"], interval_ms])


def run_face(face, repeats, antialias, live=True, cold=False):
    with tempfile.TemporaryDirectory() as folder:
        state_path = Path(folder) / "state.json"
        # The kernel's BLAS threads as `sketchrig demo` sets them (cli.demo_environment).
        from sketchrig_nb.cli import demo_environment
        blas = {k: v for k, v in demo_environment().items() if k.endswith("_NUM_THREADS")}
        environment = {"SKETCHRIG_BROWSER_LIVE": "1" if live else "0", **blas}
        if cold:
            # An empty compile cache: what a fresh install sees (numba compiles for ~20 s).
            (Path(folder) / "numba").mkdir()
            environment["NUMBA_CACHE_DIR"] = str(Path(folder) / "numba")
        with voila_server(state_path, face=face, antialias=antialias, extra_env=environment) as url, \
                chromium_page() as browser_page:
            started = time.time()
            page = Page(browser_page, url, state_path, load_timeout=300)
            load = time.time() - started
            state = page.state
            vertex_bytes = state["n_vertices"] * 12
            pen(page, densify(state["strokes"]["reference"]))
            wait_for(lambda: page.state["counts"]["reference"] == 1, 60, "the reference curve")
            page.settle()
            samples = []
            for _k in range(repeats):
                before = page.state["counts"]["target"]
                start, up = pen(page, densify(state["strokes"]["target"]))
                def posed(before=before):
                    return (s := page.state)["counts"]["target"] == before + 1 and not s["busy"] and s
                done = wait_for(posed, 120, "the pose")
                page.settle()
                uploads = page.uploads(since=start, nbytes=vertex_bytes)
                # Position and normal arrays are both vertex-sized; two uploads per mesh.
                during = [u for u in uploads if u[0] <= up]
                after = [u for u in uploads if u[0] > up]
                if os.environ.get("BENCH_DEBUG"):
                    print("uploads after up (ms):", [round(u[0] - up) for u in after], "during:", len(during))
                samples.append({
                    "latency_ms": (after[-1][0] - up) if after else float("nan"),
                    "since_load_s": time.time() - started,
                    "message": done.get("message"),
                    "pose_ms": 1000 * done["pose_time"],
                    "live_hz": len(during) / 2 / ((up - start) / 1000),
                    "stroke_s": (up - start) / 1000,
                    "live_solves": len(done["live_solves"]),
                    # Kernel side of one live update: solve, full-mesh deform, geometry push.
                    "live_solve_ms": (1000 * statistics.median(d for _, d, *_ in done["live_solves"])
                                      if done["live_solves"] else float("nan")),
                    # Its stages: solve, full-mesh deform, geometry push, overlays (ms, medians).
                    "live_stages_ms": [1000 * statistics.median(s[k] for s in done["live_solves"])
                                       for k in range(2, 6)] if done["live_solves"] else [],
                })
                browser_page.locator("button", has_text="Reset pose").first.click()
                wait_for(lambda: max(abs(a - b) for a, b in zip(page.state["pose"], state["rest"])) < 1e-9, 60,
                         "the reset")
                page.settle()
            name = face + ("" if live else " (live posing off)") + (" (cold compile cache)" if cold else "")
            return {"face": name, "vertices": state["n_vertices"],
                    "parameters": len(state["rest"]),
                    "page_load_s": load, "samples": samples}


class DemoPage:
    """The packaged demo's page (``sketchrig demo``: the Posing and Articulation tabs), no state file.

    Everything measured here is read in the page; the strokes are the demo face's lower lip projected
    through the demo camera, as the browser test's page computes them.
    """

    def __init__(self, page, url, timeout=300):
        from sketchrig_nb import datasets

        self.page = page
        page.goto(url)
        page.wait_for_selector(".sketchrig-viewport canvas", state="attached", timeout=timeout * 1000)
        self.viewport = page.locator(".sketchrig-viewport").first   # the Posing tab's
        self.viewport.scroll_into_view_if_needed()
        self.box = wait_for(lambda: self.viewport.bounding_box(), 30, "the viewport's layout")
        wait_for(self.rendered, 120, "the face to be rendered")
        rig, camera = datasets.demo_face(), datasets.demo_camera(640, 480)
        lip = camera.project(rig.rest_vertices[datasets.demo_face_features()["lower_lip"]])[0]
        self.n_vertices, self.reference, self.target = rig.n_vertices, lip.tolist(), (lip + [0, 28]).tolist()

    def rendered(self) -> bool:
        import io

        import numpy as np
        from PIL import Image

        picture = np.array(Image.open(io.BytesIO(self.viewport.screenshot())).convert("RGB")).astype(int)
        return (np.abs(picture - 255).sum(axis=2) > 60).mean() > 0.05

    def uploads(self, since=0.0, nbytes=None):
        uploads = self.page.evaluate("window.__uploads")
        return [u for u in uploads if u[0] >= since and (nbytes is None or u[1] == nbytes)]

    def quiet(self, nbytes, seconds=1.0, timeout=60):
        """Wait until no mesh upload for ``seconds`` (the last reply drawn)."""
        deadline = time.time() + timeout
        while time.time() < deadline:
            now = self.page.evaluate("performance.now()")
            last = max([u[0] for u in self.uploads(nbytes=nbytes)] or [0])
            if now - last > seconds * 1000:
                return
            time.sleep(0.2)


@contextlib.contextmanager
def demo_server(folder):
    """``sketchrig demo``'s Voila command and environment, on a free port of 127.0.0.1; yields the URL."""
    from browser_support import _serve, free_port

    from sketchrig_nb.cli import demo_environment, voila_command, voila_environment

    port = free_port()
    command = voila_command(port)
    yield from _serve(command, Path(folder), voila_environment(demo_environment()), f"http://127.0.0.1:{port}/",
                      "", Path(folder) / "demo.voila.log", 120)


def machine() -> str:
    """This machine in one line: CPU model, cores, Chromium's version."""
    import platform
    import subprocess

    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor())
    chromium = subprocess.run(["/usr/bin/chromium", "--version"], capture_output=True, text=True).stdout.strip()
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, {chromium}"


def run_demo_targets(repeats, points=20, orbit_moves=10):
    """Issue 28's targets in the packaged Voila demo under the CI's SwiftShader: stroke end to kernel, orbit step.

    Per target stroke (``points`` pen events at 60 a second, live posing on, as the demo is): from the
    page's mouseup to the kernel's busy status answering it (the event reached the kernel's handler),
    to its idle status (the handler posed and sent the mesh), and to the posed mesh's WebGL upload (the
    reply drawn). Per orbit drag (view mode, ``orbit_moves`` moves): each move's frame, in the page; and
    from the release to the kernel's handling of the camera report (it redraws the curves through it).
    """
    import numpy as np

    with tempfile.TemporaryDirectory() as folder, demo_server(folder) as url, chromium_page() as browser_page:
        browser_page.add_init_script(KERNEL_REPLIES)
        started = time.time()
        page = DemoPage(browser_page, url)
        try:   # the tool says so when the page turns out to draw with software WebGL
            browser_page.get_by_text("software WebGL").first.wait_for(timeout=30000)
            software = True
        except Exception:  # noqa: BLE001 - playwright's TimeoutError: a GPU, or the probe never answered
            software = False
        load = time.time() - started
        nbytes = page.n_vertices * 12
        pen(page, densify(page.reference))
        wait_for(lambda: not np.isnan(kernel_reply(page, "mouse_up", 0)[1]), 60, "the reference curve")
        page.quiet(nbytes)
        strokes = []
        target = resample(page.target, points)
        for _k in range(repeats):
            start, up = pen(page, target)
            wait_for(lambda up=up: not np.isnan(kernel_reply(page, "mouse_up", up)[1]), 120, "the pose")
            page.quiet(nbytes)
            reached, handled = kernel_reply(page, "mouse_up", up)
            after = page.uploads(since=up, nbytes=nbytes)
            strokes.append({"reached_ms": reached, "handled_ms": handled,
                            "drawn_ms": (after[-1][0] - up) if after else float("nan"),
                            # Two vertex-sized uploads a live mesh: its positions, and the normals the page computes.
                            "live_meshes": (len(page.uploads(since=start, nbytes=nbytes)) - len(after)) / 2})
            browser_page.locator("button", has_text="Reset pose").first.click()
            page.quiet(nbytes)
        browser_page.get_by_role("button", name="View", exact=True).first.click()
        browser_page.wait_for_timeout(1000)
        orbits = []
        for k in range(repeats):
            box = page.box = page.viewport.bounding_box()
            sign = 1 if k % 2 == 0 else -1   # back and forth, so the face stays in view
            steps, up = browser_page.evaluate(ORBIT, [box["x"], box["y"], 320, 240, 6 * sign, 2 * sign,
                                                      orbit_moves, 50])
            wait_for(lambda up=up: not np.isnan(kernel_reply(page, "camera", up)[1]), 30, "the camera report")
            reached, handled = kernel_reply(page, "camera", up)
            orbits.append({"steps_ms": steps, "report_reached_ms": reached, "report_handled_ms": handled})
            browser_page.wait_for_timeout(500)
        return {"face": "demo (the packaged Voila demo)", "software_gl": software, "page_load_s": load,
                "points": points, "strokes": strokes, "orbits": orbits, "machine": machine()}


def demo_summary(result):
    def figure(values, unit="ms"):
        values = [v for v in values if v == v]
        return f"median {statistics.median(values):6.0f} {unit}, max {max(values):6.0f} {unit} (n={len(values)})"

    strokes, orbits = result["strokes"], result["orbits"]
    steps = [t for o in orbits for t in o["steps_ms"]]
    lines = [f"{result['face']}: software WebGL {'(SwiftShader) noticed' if result['software_gl'] else 'NOT seen'}; "
             f"page ready in {result['page_load_s']:.1f} s; machine: {result['machine']}",
             f"  {result['points']}-point live target stroke, from the pen's lift (target: within 1000 ms):",
             f"    reaches the kernel's handler        {figure([s['reached_ms'] for s in strokes])}",
             f"    handled (posed, mesh sent)          {figure([s['handled_ms'] for s in strokes])}",
             f"    posed mesh drawn in the page        {figure([s['drawn_ms'] for s in strokes])}",
             f"    live meshes drawn during the stroke {figure([s['live_meshes'] for s in strokes], 'meshes')}",
             "  orbit (target: a step within 200 ms):",
             f"    one mouse move to its frame drawn   {figure(steps)}",
             f"    release to the kernel's camera      {figure([o['report_handled_ms'] for o in orbits])}"]
    return "\n".join(lines)


def summary(result):
    samples = result["samples"]

    def stats(key):
        values = [s[key] for s in samples]
        return statistics.median(values), min(values), max(values)

    lines = [f"{result['face']}: {result['vertices']} vertices, {result['parameters']} parameters, "
             f"page ready in {result['page_load_s']:.1f} s, {len(samples)} target strokes"]
    stages = [s["live_stages_ms"] for s in samples if s["live_stages_ms"]]
    if stages:
        split = ", ".join(f"{name} {statistics.median(v[k] for v in stages):.1f}"
                          for k, name in enumerate(("solve", "mesh", "push", "overlays")))
        lines.append(f"  live update by stage (ms, median): {split}")
    first = samples[0]
    lines.append(f"  first target stroke: posed mesh on screen {first['latency_ms']:.0f} ms after the pen lifted, "
                 f"{first['since_load_s']:.1f} s after the page was ready; status: {first['message']!r}")
    for key, label, unit in (("latency_ms", "stroke end -> posed mesh on screen", "ms"),
                             ("pose_ms", "  of which pose() in the kernel", "ms"),
                             ("live_hz", "live posing while dragging", "meshes/s"),
                             ("live_solve_ms", "  kernel side of one live update", "ms")):
        median, low, high = stats(key)
        lines.append(f"  {label:38s} median {median:7.1f} {unit}  (range {low:.1f} .. {high:.1f})")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--faces", default="demo,ict")
    parser.add_argument("--antialias", action="store_true", help="multisampled rendering (slow in software GL)")
    parser.add_argument("--cold", action="store_true",
                        help="an empty numba cache (NUMBA_CACHE_DIR): a fresh install's first poses")
    parser.add_argument("--demo-only", action="store_true",
                        help="only issue 28's figures in the packaged demo (stroke to kernel, orbit step)")
    parser.add_argument("--no-demo", action="store_true", help="skip issue 28's figures in the packaged demo")
    parser.add_argument("--no-live", action="store_true",
                        help="PosingTool(live=False): no live posing, so no live mesh is in flight at the pen's lift")
    args = parser.parse_args(argv)
    reason = missing_requirements()
    if reason:
        print(f"bench_browser: skipped, {reason}")
        return 0
    faces = [f for f in args.faces.split(",") if f]
    if "ict" in faces:
        from sketchrig_nb.datasets import ict_facekit_path

        if ict_facekit_path() is None:
            print("ICT face skipped: set SKETCHRIG_DATA to a folder holding ict-facekit/")
            faces.remove("ict")
    results = []
    if not args.no_demo:
        result = run_demo_targets(args.repeats)
        results.append(result)
        print(demo_summary(result), flush=True)
    for face in [] if args.demo_only else faces:
        result = run_face(face, args.repeats, args.antialias, live=not args.no_live, cold=args.cold)
        results.append(result)
        print(summary(result), flush=True)
    out = Path(os.environ.get("SKETCHRIG_ARTIFACTS", ROOT / "artifacts")) / "browser" / "bench_browser.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"written {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
