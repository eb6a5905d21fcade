"""The posing kernels' backend, for code outside :mod:`sketchrig_nb.posing`: which kernels pose, and when.

Posing runs compiled kernels (numba) once they are loaded, and numpy ones
(the same results to rounding, tens of milliseconds a pose) until then;
see :mod:`sketchrig_nb.posing._kernels` for how they are chosen.

- :func:`ready`: whether the compiled kernels are in use;
- :func:`use`: ``"compiled"`` (compile or load them now) or ``"reference"``
  (numpy, and no later switch): benchmarks and tests that must compare like
  with like;
- :func:`warm_up`: compile or load them in this thread, then pose with them;
- :func:`warm_up_in_background`: the same in a daemon thread (once a
  process); returns the thread, so a caller can wait for it (``.join()``);
- :func:`state`: ``"reference"``, ``"compiled"``, ``"pinned"`` or ``"failed"``.
"""
from __future__ import annotations

from . import _kernels

__all__ = ["ready", "use", "warm_up", "warm_up_in_background", "state"]

ready = _kernels.ready
use = _kernels.use
warm_up = _kernels.warm_up
warm_up_in_background = _kernels.warm_up_in_background


def state() -> str:
    """Which kernels pose now: "reference" (numpy, until compiled), "compiled", "pinned" (numpy by choice)
    or "failed" (numba could not compile here; numpy poses)."""
    return _kernels.state
