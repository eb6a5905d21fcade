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

Numbers are for this machine's software GL (SwiftShader) on 2 cores shared
by the kernel, the browser and Voila; a GPU makes the browser side far cheaper.
Results are printed and written to ``artifacts/browser/bench_browser.json``.
"""
from __future__ import annotations

import argparse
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


def run_face(face, repeats, antialias, live=True):
    with tempfile.TemporaryDirectory() as folder:
        state_path = Path(folder) / "state.json"
        environment = {"SKETCHRIG_BROWSER_LIVE": "1" if live else "0"}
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
                    "pose_ms": 1000 * done["pose_time"],
                    "live_hz": len(during) / 2 / ((up - start) / 1000),
                    "stroke_s": (up - start) / 1000,
                    "live_solves": len(done["live_solves"]),
                    # Kernel side of one live update: solve, full-mesh deform, geometry push.
                    "live_solve_ms": (1000 * statistics.median(d for _, d in done["live_solves"])
                                      if done["live_solves"] else float("nan")),
                })
                browser_page.locator("button", has_text="Reset").first.click()
                wait_for(lambda: max(abs(a - b) for a, b in zip(page.state["pose"], state["rest"])) < 1e-9, 60,
                         "the reset")
                page.settle()
            return {"face": face + ("" if live else " (live posing off)"), "vertices": state["n_vertices"],
                    "parameters": len(state["rest"]),
                    "page_load_s": load, "samples": samples}


def summary(result):
    samples = result["samples"]

    def stats(key):
        values = [s[key] for s in samples]
        return statistics.median(values), min(values), max(values)

    lines = [f"{result['face']}: {result['vertices']} vertices, {result['parameters']} parameters, "
             f"page ready in {result['page_load_s']:.1f} s, {len(samples)} target strokes"]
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
    for face in faces:
        result = run_face(face, args.repeats, args.antialias, live=not args.no_live)
        results.append(result)
        print(summary(result), flush=True)
    out = Path(os.environ.get("SKETCHRIG_ARTIFACTS", ROOT / "artifacts")) / "browser" / "bench_browser.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"written {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
