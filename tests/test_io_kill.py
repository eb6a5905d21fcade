"""Saves killed at random instants leave the old save or the new one, never a mix, and no pile of debris.

A saver subprocess imports the package once and, for every round, forks a
child that saves generation after generation (rig, Animation, or the
PosingTool autosave) until the test SIGKILLs it at a random instant (seeded).
Every generation's content encodes its number, so after a kill the test
knows which generation each pair holds and compares it, array by array,
with what that generation saved: a pair whose JSON and arrays come from
different saves is caught whether or not the loader notices. An autosave
folder must moreover be one save's as a whole (rig, curves and session of
the same generation) once settled as a restore settles it.
"""
import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from sketchrig_nb.animation import Animation

from sketchrig_nb.io import load_curves, load_rig
from sketchrig_nb.io.folder import settle_folder
from sketchrig_nb.rigs import BlendShapeRig
from sketchrig_nb.surface import SurfaceCurve

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the saver forks its children (POSIX only)")

KILLS = 40
VERTICES, SHAPES, FRAMES = 300, 6, 400


# Content of generation g: built the same way by the saver and by the checks.
def make_rig(g):
    rng = np.random.default_rng(7)
    xs = np.linspace(0, 1, VERTICES)
    neutral = np.c_[xs, np.sin(7 * xs), np.zeros(VERTICES)]
    faces = np.c_[np.arange(VERTICES - 2), np.arange(1, VERTICES - 1), np.arange(2, VERTICES)]
    deltas = rng.normal(size=(SHAPES, VERTICES, 3)) + g
    return BlendShapeRig(neutral, deltas, faces, [f"g{g}_s{i}" for i in range(SHAPES)])


def make_animation(g):
    x = np.random.default_rng(8).uniform(size=(FRAMES, SHAPES)) + g
    return Animation(x, np.full(FRAMES, float(g)), np.zeros(FRAMES), np.zeros(FRAMES),
                     [f"g{g}_p{i}" for i in range(SHAPES)], 30.0)


def make_curves(g):
    rng = np.random.default_rng(9)
    curves = {}
    for name in ("reference", "constraint_0", "constraint_1"):
        barycentric = rng.uniform(size=(40, 3))
        barycentric /= barycentric.sum(axis=1, keepdims=True)
        stroke = rng.uniform(0, 100, size=(60, 2))
        stroke[0] = [g, g]                                   # the generation, readable from the file
        curves[name] = SurfaceCurve(rng.integers(0, VERTICES, size=(40, 3)), barycentric, None, stroke)
    return curves


SAVER = textwrap.dedent("""
    import os, sys
    sys.path.insert(0, {tests!r})
    from test_io_kill import make_rig, make_animation, make_curves
    from sketchrig_nb.io import save_rig

    kind, folder = sys.argv[1], sys.argv[2]

    if kind == "posing":
        from sketchrig_nb import _kernels
        from sketchrig_nb.widgets import PosingTool
        tool = PosingTool(make_rig(0), width=160, height=120, autosave=folder, live=False)
        _kernels.warm_up_in_background().join()       # no thread may hold a lock when we fork

    def save(g):
        if kind == "rig":
            save_rig(os.path.join(folder, "rig"), make_rig(g))
        elif kind == "animation":
            make_animation(g).save(os.path.join(folder, "animation"))
        else:                                          # what PosingTool does after a change
            curves = make_curves(g)
            tool.rig = make_rig(g)
            tool.reference = curves["reference"]
            tool.constraints = [curves["constraint_0"], curves["constraint_1"]]
            tool._autosave(rig=True)

    import time
    start = time.perf_counter()
    for _ in range(3):
        save(0)
    print("ready", (time.perf_counter() - start) / 3, flush=True)
    for line in sys.stdin:
        command, *args = line.split()
        if command == "fork":
            progress, start = args[0], int(args[1])
            pid = os.fork()
            if pid == 0:                               # the child saves until it is killed
                try:
                    handle = os.open(progress, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
                    g = start
                    while True:
                        save(g)
                        os.write(handle, f"{{g}}\\n".encode())
                        g += 1
                finally:
                    os._exit(1)
            print(pid, flush=True)
        elif command == "reap":
            _, status = os.waitpid(int(args[0]), 0)
            print(status, flush=True)
        elif command == "save":
            save(int(args[0]))
            print("saved", flush=True)
""")


def loaded_generations(kind, folder) -> dict:
    """pair name -> the generation it holds, after checking it is exactly that generation's content."""
    if kind == "animation":
        back = Animation.load(folder / "animation")
        g = int(back.names[0][1:].split("_")[0])
        expected = make_animation(g)
        assert back.names == expected.names and np.array_equal(back.x, expected.x), "animation pair is mixed"
        assert np.array_equal(back.energy, expected.energy), "animation pair is mixed"
        return {"animation": g}
    found = {}
    if kind == "posing":
        # What a restore does first (PosingTool.from_autosave): finish a save killed after its commit.
        settle_folder(folder, ("rig.json", "curves.json"))
    rig = load_rig(folder / "rig")
    g = int(rig.names[0][1:].split("_")[0])
    assert np.array_equal(rig.deltas, make_rig(g).deltas), f"rig pair is mixed: names of {g}, other arrays"
    found["rig"] = g
    if kind == "posing":
        curves = load_curves(folder / "curves")
        g = int(curves["reference"].stroke[0, 0])
        for name, curve in make_curves(g).items():
            for field in ("corners", "barycentric", "stroke"):
                assert np.array_equal(getattr(curves[name], field), getattr(curve, field)), "curves pair is mixed"
        found["curves"] = g
        session = json.loads((folder / "session.json").read_text())
        found["session"] = int(session["names"][0][1:].split("_")[0])
        # All or nothing: the rig, the curves and the session are one save's (issue 26).
        assert len(set(found.values())) == 1, f"autosave folder mixed: {found}"
    return found


def debris(folder) -> list:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def kill_rounds(kind, folder, tests_dir, seed):
    """Run KILLS rounds; returns figures (kills, saves finished, debris seen, where kills landed)."""
    rng = np.random.default_rng(seed)
    saver = subprocess.Popen([sys.executable, "-c", SAVER.format(tests=str(tests_dir)), kind, str(folder)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
    figures = {"kills": 0, "saves": 0, "max_debris": 0, "staged_after_commit": 0, "staged_before_commit": 0,
               "temporaries": 0, "mid_save": 0}
    try:
        word, seconds = saver.stdout.readline().split()
        assert word == "ready"
        figures["save_seconds"] = round(float(seconds), 4)
        known = loaded_generations(kind, folder)                 # every pair holds generation 0
        next_generation = 1
        for round_ in range(KILLS):
            progress = folder.parent / f"progress_{kind}_{round_}"
            saver.stdin.write(f"fork {progress} {next_generation}\n")
            pid = int(saver.stdout.readline())
            # The child creates its progress file before its first save: time the kill from there, not
            # from the fork, whose start-up on a busy machine can outlast several saves (a kill then
            # lands before any save began, and too few kills cut a save short).
            started = time.perf_counter()
            while not progress.exists() and time.perf_counter() - started < 10:
                time.sleep(1e-4)
            time.sleep(rng.uniform(0.0, 3 * figures["save_seconds"]))   # anywhere in the first ~3 saves
            os.kill(pid, signal.SIGKILL)
            saver.stdin.write(f"reap {pid}\n")
            assert saver.stdout.readline()
            done = [int(line) for line in progress.read_text().split()] if progress.exists() else []
            last_done = done[-1] if done else next_generation - 1
            figures["kills"] += 1
            figures["saves"] += len(done)
            figures["mid_save"] += _classify(folder, figures)
            now = loaded_generations(kind, folder)
            for pair, g in now.items():
                # Wholly old (what it held, or a save this round finished) or wholly new (the one killed).
                allowed = {known[pair], *range(next_generation, last_done + 2)}
                assert g in allowed, f"round {round_}: {pair} holds generation {g}, expected one of {sorted(allowed)}"
            known = now
            next_generation = max(last_done, *now.values()) + 1
        saver.stdin.write(f"save {next_generation}\n")            # one save that runs to the end
        assert saver.stdout.readline().strip() == "saved"
        assert set(loaded_generations(kind, folder).values()) == {next_generation}
        figures["debris_after_a_full_save"] = len(debris(folder))
    finally:
        saver.stdin.close()
        saver.wait(timeout=30)
    return figures


def _classify(folder, figures) -> bool:
    """Where the kill landed, as the debris shows it; and how much debris there is. True: mid-save."""
    left = debris(folder)
    figures["max_debris"] = max(figures["max_debris"], len(left))
    figures["temporaries"] += sum(name.endswith(".tmp") for name in left)
    for name in left:
        if name.endswith(".staged"):
            stem = folder / name[1:-len(".npz.staged")]
            committed = json.loads(stem.with_suffix(".json").read_text()).get("npz_sha256")
            staged = hashlib.sha256((folder / name).read_bytes()).hexdigest()
            figures["staged_after_commit" if staged == committed else "staged_before_commit"] += 1
    return bool(left)


@pytest.mark.parametrize("kind, pairs", [("rig", 1), ("animation", 1), ("posing", 2)])
def test_killed_saves_leave_the_old_or_the_new_save_and_no_pile_of_debris(tmp_path, kind, pairs):
    folder = tmp_path / kind
    folder.mkdir()
    figures = kill_rounds(kind, folder, os.path.dirname(__file__), seed=1234)
    print(f"\n{kind}: {figures}")
    assert figures["kills"] == KILLS and figures["mid_save"] >= KILLS // 2   # most kills cut a save short
    # A kill leaves at most a staged .npz and one temporary per pair (plus session.json's temporary);
    # the next save removes them, so they never add up.
    assert figures["max_debris"] <= 2 * pairs + (kind == "posing")
    assert figures["debris_after_a_full_save"] == 0
