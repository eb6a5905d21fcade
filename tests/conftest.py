"""Shared fixtures: the generated demo face always, the real ICT face when SKETCHRIG_DATA has it."""
import functools
import os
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
