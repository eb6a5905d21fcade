"""Issue 26: ``sketchrig animate --workers 2`` leaves no worker behind when it is killed, and a rerun is exact.

Each round starts the real command, waits for its two pool workers to
appear (the event, polled in /proc, not a fixed sleep), SIGKILLs the
command and then requires every worker gone within 2 s. A rerun into the
same ``--out`` then gives the files an uninterrupted run gives.
"""
import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from sketchrig_nb import cli, datasets

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc (Linux)")

KILLS = 10
FRAMES = 40


def children(pid) -> list:
    """Pids whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            # The fields after the parenthesised command: state, ppid, ...
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry))
    return found


def alive(pids) -> list:
    """Those of ``pids`` that still run (zombies count as ended)."""
    running = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            running.append(pid)
    return running


def none_alive(pids) -> bool:
    return not alive(pids)


def pool_of(pid):
    """The children of ``pid`` once there are two of them (its pool's workers), else an empty list."""
    found = children(pid)
    return found if len(found) >= 2 else []


def wait_for(condition, timeout, interval=0.01):
    """Poll ``condition()`` until it returns something true or ``timeout`` s pass; returns its last value."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(interval)


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    """A 40-frame clip of the demo face opening its jaw, its rig and curves: the animate command line."""
    import json

    import cv2

    from sketchrig_nb import video as vid

    folder = tmp_path_factory.mktemp("workers")
    assert cli.main(["export-demo-rig", str(folder / "demo")]) == 0
    rig, camera = datasets.demo_face(), datasets.demo_camera()
    small = camera.with_size(160, 120)
    features = datasets.demo_face_features()
    poses = np.zeros((FRAMES, len(rig.names)))
    poses[:, rig.names.index("jawOpen")] = 0.2 + 0.2 * np.sin(np.linspace(0, 4 * np.pi, FRAMES))
    clip = vid.render_video(rig, small, poses, vertex_colors=vid.marked_colors(rig.rest_vertices,
                                                                               features["lower_lip"]))
    writer = cv2.VideoWriter(str(folder / "clip.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25, (160, 120))
    for frame in clip.frames:
        writer.write(frame)
    writer.release()
    lip = rig.rest_vertices[features["lower_lip"]]
    curves = {"lip": {"video": small.project(lip)[0].tolist(), "mesh": camera.project(lip)[0].tolist()}}
    (folder / "curves.json").write_text(json.dumps(curves))
    argv = ["animate", str(folder / "clip.avi"), "--rig", str(folder / "demo" / "rig.json"),
            "--curves", str(folder / "curves.json"), "--workers", "2"]
    return folder, argv


def command(argv):
    return [sys.executable, "-m", "sketchrig_nb.cli", *argv]


def test_killed_animate_leaves_no_worker_and_a_rerun_is_exact(job):
    folder, argv = job
    out = folder / "killed" / "anim"
    out.parent.mkdir()
    figures = {"kills": 0, "finished_before_the_kill": 0, "worst_seconds_to_end": 0.0}
    for round_ in range(3 * KILLS):
        if figures["kills"] == KILLS:
            break
        process = subprocess.Popen(command([*argv, "--out", str(out)]), stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
        try:
            workers = wait_for(partial(pool_of, process.pid), 120)
            assert workers, f"round {round_}: no pool workers appeared (exit {process.poll()})"
            process.send_signal(signal.SIGKILL)
            process.wait(timeout=30)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
        if process.returncode != -signal.SIGKILL:
            figures["finished_before_the_kill"] += 1
            continue
        figures["kills"] += 1
        start = time.monotonic()
        wait_for(partial(none_alive, workers), 2.0)
        left = alive(workers)
        figures["worst_seconds_to_end"] = max(figures["worst_seconds_to_end"], time.monotonic() - start)
        for pid in left:                                    # never leave them to the rest of the suite
            os.kill(pid, signal.SIGKILL)
        assert not left, f"round {round_}: workers {left} alive 2 s after the command was killed"
    print(f"\n{figures}")
    assert figures["kills"] == KILLS
    # A rerun into the same --out, to its end, equals an uninterrupted run's files.
    for target in (out, folder / "clean" / "anim"):
        target.parent.mkdir(exist_ok=True)
        result = subprocess.run(command([*argv, "--out", str(target)]), capture_output=True, text=True,
                                timeout=600)
        assert result.returncode == 0, result.stderr
    compare_runs(out, folder / "clean" / "anim")


def compare_runs(first, second):
    from sketchrig_nb.video import Animation

    a, b = Animation.load(first), Animation.load(second)
    assert a.names == b.names and a.messages == b.messages
    for field in ("x", "energy", "pixel_error", "failed", "lost"):
        assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=field in ("energy", "pixel_error"))
    for suffix in (".csv", ".glb"):
        assert first.with_suffix(suffix).read_bytes() == second.with_suffix(suffix).read_bytes()
    assert not [p.name for p in first.parent.iterdir() if p.name.startswith(".")], "debris of killed saves"


WITHOUT_PRCTL = """
import os, sys, time
from sketchrig_nb.cli import _workers
_workers._set_parent_death_signal = lambda: False        # as on a system without prctl: the watcher alone
with _workers._pool(2) as pool:
    pids = set()
    while len(pids) < 2:
        pids |= {future.result() for future in [pool.submit(os.getpid) for _ in range(8)]}
    print(*sorted(pids), flush=True)
    time.sleep(600)
"""


def test_without_prctl_the_watcher_thread_ends_the_workers():
    process = subprocess.Popen([sys.executable, "-c", WITHOUT_PRCTL], stdout=subprocess.PIPE, text=True)
    try:
        workers = [int(pid) for pid in process.stdout.readline().split()]
        assert len(workers) == 2 and alive(workers) == workers
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
        wait_for(lambda: not alive(workers), 2.0)
        left = alive(workers)
        for pid in left:
            os.kill(pid, signal.SIGKILL)
        assert not left, f"workers {left} alive 2 s after their parent was killed"
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
