"""Example files shipped with the package: curves for ``sketchrig animate --curves`` and their camera.

``grid_bbaf2n_curves.json``
    Eight feature curves (brows, lids, outer lips) as the curves file of
    ``sketchrig animate --curves`` (docs/curves.md): ``"video"`` pixels on
    frame 0 of the GRID clip the name gives (360x288; the detector's landmarks) and
    ``"mesh"`` pixels on the demo face seen by ``demo_camera.json``.
``demo_camera.json``
    ``datasets.demo_camera(640, 480).to_dict()``, the view the mesh curves
    are drawn in (``--camera``).

``python -m sketchrig_nb.datasets.examples`` prints their paths and a
command that uses them; ``examples/build_example_curves.py`` remakes them.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["EXAMPLES", "example_path"]

#: The folder holding the example files.
EXAMPLES = Path(__file__).resolve().parent


def example_path(name: str) -> Path:
    """The path of a shipped example file, e.g. ``example_path("demo_camera.json")``.

    Parameters
    ----------
    name : str
        A file name in :data:`EXAMPLES`.

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        For a name that is not a plain file name.
    """
    if not isinstance(name, str) or Path(name).name != name or name in ("", ".", ".."):
        raise ValueError(f"name must be a file name in {EXAMPLES}, got {name!r}")
    return EXAMPLES / name
