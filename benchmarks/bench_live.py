"""One live update of PosingTool, without a browser: kernel milliseconds by stage and bytes sent.

Run from the repository root::

    python benchmarks/bench_live.py [--updates 40]

A PosingTool on the demo face (all its shapes, as ``sketchrig demo`` shows)
gets a reference along the lower lip and then a target stroke fed point by
point, as the pen would; every partial stroke is posed (the throttle is
opened) and the viewport's pushes are acknowledged at once, so each update
runs in full. Reported, as medians: the stages of one update (solve with
``pose``, full-mesh deform, the geometry push with its serialisation into a
widget message, the curve overlays) and the bytes of vertex arrays sent.
"Before" is the same update with what it did before issue 14: normals
computed here and sent with the positions (``live=False``).
The browser's side (how many of these the page can draw) is
``bench_browser.py``. ``sketchrig demo`` runs its kernel with
single-threaded BLAS (:func:`sketchrig_nb.cli.demo_environment`); run this
with ``OPENBLAS_NUM_THREADS=1`` for the same, and without it to see what
BLAS threads cost on a busy machine.
"""
from __future__ import annotations

import argparse

import numpy as np

from sketchrig_nb import datasets
from sketchrig_nb.posing import backend
from sketchrig_nb.widgets import PosingTool


class _Comm:
    """Stands in for the kernel's comm so that each push is serialised as in a live session."""

    kernel = True
    comm_id = "bench"

    def __init__(self):
        self.bytes = 0

    def send(self, data=None, metadata=None, buffers=None):
        self.bytes += sum(memoryview(b).nbytes for b in (buffers or ()))

    def on_msg(self, callback):
        pass

    def close(self, *args, **kwargs):
        pass


def run(updates, live):
    rig = datasets.demo_face()
    tool = PosingTool(rig, antialias=False, live_rate=1e9)
    viewport = tool.viewport
    viewport._push.interval = 0.0
    viewport.ack_timeout = 0.0          # every push goes at once: we time the kernel, not the page
    comms = []
    for attribute in viewport.geometry.attributes.values():
        attribute.comm = _Comm()
        comms.append(attribute.comm)
    viewport.geometry.comm = _Comm()
    comms.append(viewport.geometry.comm)
    camera = tool.camera
    lip = camera.project(rig.rest_vertices[datasets.demo_face_features()["lower_lip"]])[0]
    tool.stroke(lip, mode="reference")
    if not live:
        original = viewport.set_vertices
        viewport.set_vertices = lambda vertices, flush=False, live=False: original(vertices, flush, False)
    target = lip + [0, 25]
    points = np.concatenate([np.linspace(a, b, 4, endpoint=False) for a, b in zip(target[:-1], target[1:])])
    viewport.handle_mouse_down(*points[0])
    sent = sum(c.bytes for c in comms)
    for point in points[1: updates + 1]:
        viewport.handle_mouse_move(*point)
    count = len(tool.live_solves)
    per_update = (sum(c.bytes for c in comms) - sent) / max(count, 1)
    stages = np.array([s[1:] for s in tool.live_solves]) * 1000
    viewport.handle_mouse_up(*points[min(updates, len(points) - 1)])
    return count, np.median(stages, axis=0), per_update


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--updates", type=int, default=40)
    args = parser.parse_args(argv)
    backend.use("compiled")
    print("| live update (demo face) | updates | total | solve | mesh | push | overlays | bytes sent |")
    print("|---|---|---|---|---|---|---|---|")
    for label, live in (("before: positions + normals", False), ("now: positions only", True)):
        count, stages, per_update = run(args.updates, live)
        print(f"| {label} | {count} | " + " | ".join(f"{v:.2f} ms" for v in stages)
              + f" | {per_update / 1000:.0f} kB |")
    print("\n(medians over the updates of one stroke each, run side by side)")


if __name__ == "__main__":
    main()
