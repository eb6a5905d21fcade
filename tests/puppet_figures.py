"""The PuppetTool page's figures, for ``tests/test_browser_puppet.py`` and ``benchmarks/bench_page_puppet.py``.

The page app (``browser_app/puppet_app.py``) writes the kernel's state and
one line per frame posed; these functions drive the page's *Start*, read
what it wrote and measure it: the rates, drops and latencies the page and
the kernel counted, and the agreement of the face's lip gap with the offline
:func:`~sketchrig_nb.video.animate_video` of the clip the fake camera plays.
"""
from __future__ import annotations

import base64
import json
import os
from pathlib import Path

import cv2
import numpy as np
from browser_support import read_state, wait_for

from sketchrig_nb import datasets
from sketchrig_nb.video import animate_video, inner_lip_gap, read_video

#: Thumbnail size of the page app (puppet_app.THUMBNAIL): (width, height) pixels.
THUMBNAIL = (40, 30)


def state_of(path) -> dict:
    return wait_for(lambda: read_state(path), 10, "a readable state file")


def camera_thumbnails(path) -> np.ndarray:
    """(F, 30, 40) float grey thumbnails of the .y4m the fake camera plays (as the page app makes them)."""
    data = Path(path).read_bytes()
    header, _, body = data.partition(b"\n")
    fields = {field[:1]: field[1:] for field in header.split()[1:]}
    width, height = int(fields[b"W"]), int(fields[b"H"])
    size = width * height * 3 // 2
    frames = body.split(b"FRAME\n")[1:]
    return np.stack([cv2.resize(np.frombuffer(frame[:size], np.uint8)[:width * height].reshape(height, width),
                                THUMBNAIL, interpolation=cv2.INTER_AREA) for frame in frames]).astype(np.float64)


def standard(images) -> np.ndarray:
    """Each image less its mean, over its deviation: the camera's colour conversions shift and scale grey."""
    centred = images - images.mean(axis=(-2, -1), keepdims=True)
    return centred / centred.std(axis=(-2, -1), keepdims=True)


def posed_lines(state_path) -> list:
    """The page app's lines of the frames it handled (an unfinished last line left out)."""
    lines = []
    for line in Path(f"{state_path}.frames.jsonl").read_text().splitlines():
        try:
            lines.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return lines


def offline_agreement(lines, camera_file, clip, names) -> float:
    """Correlation of the face's lip gap as posed live in the page against animate_video of the clip.

    ``camera_file`` is the .y4m made from ``clip`` for the fake camera and
    ``names`` the page's rig's shapes. Each frame posed is matched to the
    clip frame nearest its thumbnail (the page sent it as JPEG, after the
    camera's colour conversions): a frame between two alike ones gets
    either, whose lip gaps are alike too.
    """
    posed = [line for line in lines if line[2] == "posed"]
    thumbs = camera_thumbnails(camera_file)
    seen = np.stack([np.frombuffer(base64.b64decode(line[5]), np.uint8).reshape(THUMBNAIL[::-1])
                     for line in posed]).astype(np.float64)
    index = np.argmin(((standard(seen)[:, None] - standard(thumbs)[None]) ** 2).sum(axis=(2, 3)), axis=1)
    capture = cv2.VideoCapture(str(clip))
    frames = []
    while (frame := capture.read())[0]:
        frames.append(cv2.resize(frame[1], (320, 240), interpolation=cv2.INTER_AREA))  # as write_y4m scales
    rig = datasets.load_ict_facekit(datasets.ict_facekit_path(), expressions=names, skin_only=True)
    offline = animate_video(read_video(np.stack(frames)), rig).animation.x
    offline_gap = inner_lip_gap(np.stack([rig.deform(x)[rig.landmarks] for x in offline]))
    live_gap = np.array([line[4] for line in posed])
    return float(np.corrcoef(live_gap, offline_gap[index])[0, 1])


def follow(page, state_path, frames, timeout=180):
    """Press the page's Start and wait for ``frames`` frames after its warm-up; returns (state, lines).

    The page app starts its figures again after its warm-up (25 posed
    frames, which pay for compiling and the detector's start).
    """
    page.get_by_role("button", name="Start").click()
    state = wait_for(lambda: (s := state_of(state_path))["warmed_up"] and s["received"] >= frames and s, timeout,
                     f"{frames} frames posed after the warm-up")
    return state, posed_lines(state_path)


def posed_rate(lines, last: int) -> float:
    """Frames posed a second over the ``last`` frames the kernel handled (from when each was done)."""
    done = np.array([line[6] for line in lines[-last:]])
    return float((len(done) - 1) / (done[-1] - done[0])) if len(done) > 1 and done[-1] > done[0] else 0.0


def figures(state, lines, uploads=None) -> dict:
    """The page's and the kernel's figures of one run, JSON-ready (milliseconds, frames a second).

    The rate is over the frames since the page's figures started again
    (``state["received"]``, after the warm-up).
    """
    posed = [line for line in lines if line[2] == "posed"]
    return {
        "frames_posed_a_second": posed_rate(lines, state["received"]),
        "seconds": float(lines[-1][6] - lines[-state["received"]][6]) if state["received"] > 1 else 0.0,
        "shapes": state["shapes"], "vertices": state["n_vertices"], "frames_posed": state["frames_posed"],
        "frames_sent": state["sent"], "frames_dropped": state["dropped"], "frames_missed": state["missed"],
        "capture_to_mesh_median_ms": state["mesh_latency_median"],
        "capture_to_mesh_p95_ms": state["mesh_latency_p95"], "meshes_shown": state["shown"],
        "capture_to_ack_median_ms": state["latency_median"], "capture_to_ack_p95_ms": state["latency_p95"],
        "capture_to_ack_stages_ms": state["stages"], "kernel_pose_rate": state["pose_rate"],
        "kernel_ms_median": 1000 * float(np.median([line[1] for line in posed])),
        "meshes_sent": state["sent_meshes"], "webgl_uploads": uploads, "load_average": os.getloadavg()[0],
    }
