"""Shared fixtures: the generated demo face always, the real ICT face when SKETCHRIG_DATA has it."""
import functools
import os
import threading
from pathlib import Path

import numpy as np
import pytest

from sketchrig_nb.datasets import DEMO_FIFTEEN, ICT_MOUTH_FIFTEEN


def artifacts_dir() -> Path:
    """Where tests leave pictures for people to look at (git-ignored)."""
    path = Path(os.environ.get("SKETCHRIG_ARTIFACTS", Path(__file__).resolve().parents[1] / "artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="session")
def browser_artifacts() -> Path:
    """``artifacts/browser``: the browser tests' screenshots and reports."""
    folder = artifacts_dir() / "browser"
    folder.mkdir(exist_ok=True)
    return folder


@functools.cache
def _ict_rig(names):
    from sketchrig_nb.datasets import ict_facekit_path, load_ict_facekit
    path = ict_facekit_path()
    if path is None:
        return None
    return load_ict_facekit(path, expressions=list(names) if names else None)


@pytest.fixture(scope="session")
def demo_rig():
    from sketchrig_nb.datasets import demo_face
    return demo_face()


@pytest.fixture(scope="session")
def demo15(demo_rig):
    return demo_rig.subset(DEMO_FIFTEEN)


@pytest.fixture(scope="session")
def ict15():
    rig = _ict_rig(ICT_MOUTH_FIFTEEN)
    if rig is None:
        pytest.skip("SKETCHRIG_DATA does not point at a folder holding ict-facekit/ (see README: Data)")
    return rig


@pytest.fixture(scope="session")
def ict_landmarks():
    from sketchrig_nb.datasets import ict_facekit_path, ict_landmarks
    path = ict_facekit_path()
    if path is None:
        pytest.skip("SKETCHRIG_DATA does not point at a folder holding ict-facekit/ (see README: Data)")
    return ict_landmarks(path)


@pytest.fixture
def rng():
    return np.random.default_rng(20061)


@pytest.fixture
def older_then_newer(monkeypatch):
    """Run ``write()`` on two threads, the older taking ``tool.state()`` first and the newer writing meanwhile.

    The thread named "older" takes its state (marked ``taken_by``) and then
    waits (0.5 s at most) for the "newer" one, which writes as soon as the
    older has its state: a writer that takes and writes a state under one lock
    makes the newer wait, so the last state written is the newer's. Call
    ``older_then_newer(tool, write)``; the test reads what was written.
    """
    def run(tool, write):
        taken, newer_written = threading.Event(), threading.Event()
        state = tool.state

        def slow_state():
            snapshot = dict(state(), taken_by=threading.current_thread().name)
            if snapshot["taken_by"] == "older":
                taken.set()
                newer_written.wait(0.5)  # the other thread writes meanwhile, unless the writer keeps it out
            return snapshot

        monkeypatch.setattr(tool, "state", slow_state)

        def newer():
            taken.wait(10)
            write()
            newer_written.set()

        threads = [threading.Thread(target=write, name="older"), threading.Thread(target=newer, name="newer")]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(20)

    return run


def pytest_report_header(config):
    """One line at the start of the run: whether the real data is there, and what skips without it."""
    from sketchrig_nb.datasets import grid_path, ict_facekit_path

    missing = [name for name, path in (("ict-facekit/", ict_facekit_path()), ("grid/", grid_path())) if path is None]
    if not missing:
        return f"real data: SKETCHRIG_DATA={os.environ.get('SKETCHRIG_DATA')} (ICT-FaceKit and GRID tests run)"
    return (f"real data: {' and '.join(missing)} not found, so the ICT-FaceKit/GRID tests skip; export "
            "SKETCHRIG_DATA=/path/to/data (a folder holding ict-facekit/ and grid/; .ci/run sets ../shared/data)")
