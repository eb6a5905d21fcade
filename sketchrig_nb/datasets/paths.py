"""Where the real data lives: ``$SKETCHRIG_DATA`` holds ``ict-facekit/`` and ``grid/``.

The data is never copied into the project.
"""
from __future__ import annotations

import os
from pathlib import Path

#: Environment variable naming the folder that holds ``ict-facekit/`` and ``grid/``.
DATA_ENV = "SKETCHRIG_DATA"


def data_path(name: str | None = None) -> Path | None:
    """The real-data folder named by ``$SKETCHRIG_DATA``, or one entry in it.

    Parameters
    ----------
    name : str, optional
        A sub-folder or file inside it, e.g. ``"ict-facekit"`` or ``"grid"``.

    Returns
    -------
    Path or None
        ``None`` when the variable is unset or empty or the folder (or the
        named entry) does not exist, so callers can skip or fall back to
        :func:`demo_face`.
    """
    root = os.environ.get(DATA_ENV, "").strip()
    if not root:
        return None
    folder = Path(root).expanduser()
    if not folder.is_dir():
        return None
    if name is None:
        return folder
    entry = folder / name
    return entry if entry.exists() else None


def ict_facekit_path() -> Path | None:
    """``$SKETCHRIG_DATA/ict-facekit`` when present, else ``None``."""
    return data_path("ict-facekit")


def grid_path() -> Path | None:
    """``$SKETCHRIG_DATA/grid`` (GRID corpus clips) when present, else ``None``."""
    return data_path("grid")
