"""Start-up benchmark: how long until the first pose, in a new process, with and without a compile cache.

Run from the repository root::

    python benchmarks/bench_startup.py            # import time, cold and warm cache, numpy and compiled
    python benchmarks/bench_startup.py --quick    # skip the cold run of the old behaviour (about 30 s)
    python benchmarks/bench_startup.py --sketch   # only a sketched rig's first pose in the ArticulationTool

Each case is a new Python process (``python -c``) that imports
``sketchrig_nb``, builds the demo face's posing problem (the lower lip, a
target 12 px lower) and poses it; it reports, from the process's start:

* ``import``: ``import sketchrig_nb`` (median of three processes);
* ``first pose``: when the first ``pose`` returned, and its own time;
* ``compiled``: when the compiled kernels took over (the numpy reference
  kernels pose until then, :mod:`sketchrig_nb.posing._kernels`).

"Cold" points ``NUMBA_CACHE_DIR`` at an empty folder: what a fresh install
sees (numba compiles the kernels, about 20 s of CPU); "warm" reuses that
folder, as a second session does. ``SKETCHRIG_KERNELS=compiled`` is the
behaviour before the numpy stand-ins (the first pose waits for numba).
The browser side of a cold start is ``bench_browser.py --cold``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CASE = r"""
import json, time
started = time.perf_counter()
import sketchrig_nb as sk
from sketchrig_nb import datasets
from sketchrig_nb.posing import backend
imported = time.perf_counter() - started
rig = datasets.demo_face().subset(datasets.DEMO_FIFTEEN)
camera = datasets.demo_camera(640, 480)
lip = camera.project(rig.rest_vertices[datasets.demo_face_features()["lower_lip"]])[0]
reference = sk.project_stroke(sk.Surface(rig.rest_vertices, rig.faces), camera, lip)
ready_to_pose = time.perf_counter() - started
result = sk.pose(rig, camera, reference, lip + [0, 12])
first = time.perf_counter() - started
first_backend = backend.state()
thread = backend.warm_up_in_background()
thread.join(600)
compiled = time.perf_counter() - started
again = sk.pose(rig, camera, reference, lip + [0, 12])
print(json.dumps(dict(imported=imported, ready_to_pose=ready_to_pose, first=first, first_pose=result.time,
                      first_backend=first_backend, compiled=compiled, state=backend.state(), next_pose=again.time,
                      energy=result.energy, next_energy=again.energy)))
"""

#: A sketched rig's first pose after the ArticulationTool opens (issue 25): the 15-deformer demo rig
#: (rotation deformers among them: a non-linear rig), built before the tool opens; the pose is the Pose &
#: save page's, a reference along the lower lip and a target 12 px lower.
SKETCH_CASE = r"""
import json, time
started = time.perf_counter()
import numpy as np
import sketchrig_nb as sk
from sketchrig_nb import datasets
from sketchrig_nb.datasets.demo_rig import build_demo_rig
from sketchrig_nb.posing import backend
from sketchrig_nb.widgets import ArticulationTool
rig, _ = build_demo_rig()
camera = datasets.demo_camera(640, 480)
opened = time.perf_counter()
tool = ArticulationTool(rig, camera=camera, folder="unused")
posing = tool.rig_panel.posing
lip = camera.project(rig.rest_vertices[datasets.demo_face_features()["lower_lip"]])[0]
posing.set_reference(lip)
before = time.perf_counter()
posing.pose_to(lip + [0, 12])
first = time.perf_counter() - before
first_backend = backend.state()
backend.warm_up_in_background().join(600)
before = time.perf_counter()
posing.pose_to(lip + [0, 14])
again = time.perf_counter() - before
print(json.dumps(dict(first=first, first_backend=first_backend, tool_open=before - opened, next_pose=again,
                      state=backend.state(), x=list(posing.pose))))
"""


def run_sketch(cache):
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", SKETCH_CASE], env=environment, capture_output=True, text=True,
                         timeout=900, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def sketch_row(label, r):
    return (f"| {label} | {r['first']:.2f} s ({r['first_backend']}) | {1000 * r['next_pose']:.0f} ms "
            f"({r['state']}) |")


def run(cache, old=False):
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    if old:
        environment["SKETCHRIG_KERNELS"] = "compiled"
    out = subprocess.run([sys.executable, "-c", CASE], env=environment, capture_output=True, text=True,
                         timeout=900, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def import_time():
    code = "import time; t = time.perf_counter(); import sketchrig_nb; print(time.perf_counter() - t)"
    times = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                                  env={**os.environ, "PYTHONPATH": str(ROOT)}).stdout) for _ in range(3)]
    return statistics.median(times)


def row(label, r):
    return (f"| {label} | {r['first']:.2f} s ({r['first_backend']}, pose {1000 * r['first_pose']:.0f} ms) | "
            f"{r['compiled']:.1f} s | {1000 * r['next_pose']:.1f} ms |")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="skip the cold run of the old behaviour")
    parser.add_argument("--sketch", action="store_true", help="only the sketched rig's first pose (issue 25)")
    args = parser.parse_args(argv)
    if args.sketch:
        sketch_table()
        return
    print(f"`import sketchrig_nb`: {import_time():.2f} s (median of 3 new processes)\n")
    print("| case | first pose returned, from process start | compiled kernels in use | a pose then |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as cold, tempfile.TemporaryDirectory() as old_cold:
        cold_run = run(cold)
        print(row("cold cache (fresh install)", cold_run), flush=True)
        print(row("warm cache (next session)", run(cold)), flush=True)
        if not args.quick:
            print(row("cold cache, before (SKETCHRIG_KERNELS=compiled)", run(old_cold, old=True)), flush=True)
        print(row("warm cache, before (SKETCHRIG_KERNELS=compiled)", run(cold, old=True)), flush=True)
    agree = abs(cold_run["energy"] - cold_run["next_energy"]) <= 1e-9 * max(1.0, cold_run["energy"])
    print(f"\nnumpy and compiled poses agree on the energy: {agree}")
    sketch_table()


def sketch_table():
    """A sketched rig's first pose after the ArticulationTool opens, with an empty and a warm compile cache."""
    print("\n| sketched rig (15 deformers), ArticulationTool just opened | first pose "
          "| first pose with the compiled kernels |")
    print("|---|---|---|")
    with tempfile.TemporaryDirectory() as cold:
        print(sketch_row("cold cache (fresh install)", run_sketch(cold)), flush=True)
        print(sketch_row("warm cache (next session)", run_sketch(cold)), flush=True)


if __name__ == "__main__":
    main()
