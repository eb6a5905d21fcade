"""Compiled inner loops of posing (numba).

Posing problems are tiny (a few dozen curve points, 15 to a few hundred
parameters), so in numpy their cost is the per-call overhead of each of the
hundred-odd array operations an IRLS step needs, not arithmetic. These
kernels do the same arithmetic in one compiled pass each:

- :func:`pairing` (in :mod:`._jit_pairing`, as the next two): the re-projected correspondence of
  :mod:`sketchrig_nb.posing.correspondence` for one curve, its residual and
  closed-form Jacobian;
- :func:`curve_residuals`: eq. 2 + eq. 3 residuals of a whole posing
  problem (every reference curve and the constraint points) and their
  Jacobian, :func:`curve_jacobian`, that Jacobian later from the workspace
  a pass without it left (IRLS differentiates only the steps it takes), and
  :func:`curve_distances`, their norms for many poses (the cleanup stage);
- :func:`normal_equations`: the weighted normal equations of an IRLS step;
- :func:`linear_points`: a linear rig's curve points P0 + A x for many poses
  (:mod:`._jit_linear`), single-threaded where BLAS would spin threads;
- :func:`box_qp`: the box-constrained QP of every IRLS step (:mod:`._jit_qp`)
  (:func:`sketchrig_nb.posing.qp.solve_box_qp`), and :func:`box_qp_factored`,
  the same given the Hessian's low-rank factor, for large rigs.

The maths is documented where the Python callers are; here every loop
names the formula it computes. Kernels are cached on disk (``cache=True``,
next to this file or in numba's user cache when the package folder is
read-only). Compiling them takes tens of seconds, loading them from the
cache a fraction of a second; neither is ever waited for. Until they
are loaded, :func:`current` is the numpy kernels of :mod:`._reference`
(same results to rounding, tens of milliseconds a pose), whose first call
starts :func:`warm_up_in_background`: a child process compiles and fills
the cache, this process loads it, and problems built from then on take the
compiled set (:class:`Kernels`; a problem keeps the set it was built with).
:func:`use` picks a backend explicitly (benchmarks use ``"compiled"``);
``SKETCHRIG_KERNELS=compiled`` restores compiling on first use in the
calling thread.
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validation import InputError
from . import _reference
from ._jit_linear import _linear_points
from ._jit_pairing import (
    WORK_COLUMNS,
    _curve_distances,
    _curve_jacobian,
    _curve_residuals,
    _normal_equations,
    _pairing,
)
from ._jit_qp import _box_qp, _box_qp_factored

__all__ = ["Kernels", "current", "COMPILED_KERNELS", "REFERENCE_KERNELS", "warm_up", "warm_up_in_background",
           "ready", "use"]

def _exercise() -> None:
    """Call every compiled kernel once on a tiny problem: compiles it, or loads it from the disk cache."""
    n, d = 4, 2
    points = np.column_stack([np.linspace(-1, 1, n), np.zeros(n), np.full(n, -10.0)])
    jacobian = np.ones((n, 3, d))
    camera = (np.zeros(3), np.eye(3), np.ones(2), np.zeros(2), np.ones(2), np.zeros(2))
    knots, knot_pixels, tangents = np.array([0.0, 1.0]), np.array([[0.0, 0.0], [1.0, 0.0]]), np.zeros((2, 2))
    targets = (np.array([0, n], dtype=np.int64), np.array([0, 2], dtype=np.int64), knots, knot_pixels, tangents)
    residual, d_residual = np.empty((n, 3)), np.empty((n, 3, d))
    work, none, held = np.empty((n, WORK_COLUMNS)), np.empty((n, 3, 0)), np.empty((0, 3))
    _curve_residuals(points, jacobian, camera, targets, held, (residual, d_residual, work))
    _curve_residuals(points, none, camera, targets, held, (residual, none, work))
    _curve_jacobian(points, jacobian, camera, targets, held, (work, d_residual))
    _curve_distances(points[None].copy(), camera, targets, held)
    _pairing(points, jacobian, camera, (knots, knot_pixels, tangents), (residual, d_residual, work))
    hessian, gradient = _normal_equations(residual, d_residual, np.ones(n), 1e-10, np.arange(d), np.ones(d))
    _linear_points(points.ravel(), np.ones((d, 3 * n)), np.array([[0.0, 1.0]]))
    box = (np.full(d, -1.0), np.ones(d))
    _box_qp(hessian + np.eye(d), gradient, box, np.empty(0), 10)
    _box_qp_factored(hessian + np.eye(d), gradient, box, np.empty(0), 10, (np.eye(d), np.ones(d)))


# ------------------------------------------------------- choosing a backend
#: The compiled kernels, by public name.
COMPILED = {"pairing": _pairing, "curve_residuals": _curve_residuals, "curve_jacobian": _curve_jacobian,
            "curve_distances": _curve_distances,
            "normal_equations": _normal_equations, "linear_points": _linear_points, "box_qp": _box_qp,
            "box_qp_factored": _box_qp_factored}
_lock = threading.Lock()
_warming = None
#: "reference" (numpy, until the compiled kernels are loaded), "compiled", "pinned" (numpy by
#: ``use("reference")``) or "failed" (numba could not compile them here; numpy stays: slower, as exact).
state = "reference"
#: Why compiling failed, when state == "failed".
failure = None


@dataclass(frozen=True)
class Kernels:
    """One backend's kernels, by public name: what a :class:`~.problem.PoseProblem` poses with.

    A problem takes the backend in use when it is built (:func:`current`)
    and keeps it: every residual, Jacobian and QP of its solves comes from
    the same set, so a switch (the background warm-up) never mixes a
    compiled pass with a numpy one.
    """

    name: str
    pairing: Callable
    curve_residuals: Callable
    curve_jacobian: Callable
    curve_distances: Callable
    normal_equations: Callable
    linear_points: Callable
    box_qp: Callable
    box_qp_factored: Callable


def _starting(name):
    """The reference kernel ``name``, which first starts compiling in the background (once)."""
    reference = getattr(_reference, name)

    def kernel(*args):
        warm_up_in_background()
        return reference(*args)

    kernel.__name__, kernel.__doc__ = name, reference.__doc__
    return kernel


def ready() -> bool:
    """Whether the compiled kernels are in use (rather than the numpy reference)."""
    return state == "compiled"


def use(backend: str) -> None:
    """Pose with ``"compiled"`` kernels (compiling or loading them now, in this thread) or ``"reference"`` ones.

    ``"reference"`` also stops a background warm-up from switching later.

    Raises
    ------
    ValueError
        For another backend name.
    """
    global state
    if backend == "compiled":
        _exercise()
        with _lock:
            state = "compiled"
    elif backend == "reference":
        with _lock:
            state = "pinned"
    else:
        raise InputError(f"backend must be 'compiled' or 'reference', got {backend!r}")


def warm_up() -> None:
    """Compile (or load from the disk cache) every kernel in this thread, then pose with them."""
    global state
    _exercise()
    with _lock:
        if state != "pinned":
            state = "compiled"


def _compile_elsewhere() -> bool:
    """Compile the kernels in a child process, which fills numba's disk cache; True if it did.

    A child compiles on another core without taking this process's GIL, so
    the numpy kernels keep posing at full speed meanwhile; this process then
    only loads the cache.
    """
    package_parent = str(Path(__file__).resolve().parents[2])
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(filter(None, [package_parent, environment.get("PYTHONPATH")]))
    try:
        done = subprocess.run([sys.executable, "-c", "from sketchrig_nb.posing import _kernels; _kernels._exercise()"],
                              env=environment, capture_output=True, timeout=600, check=False)
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0


def _cached() -> bool:
    """Whether numba's disk cache has an index for every kernel (then loading here is quicker than a child)."""
    try:
        return all(Path(f._cache._cache_file._index_path).exists() for f in COMPILED.values())
    except AttributeError:                # numba internals moved: let the child find out
        return False


def _background() -> None:
    global state, failure
    try:
        if os.environ.get("SKETCHRIG_COMPILE_IN_PROCESS") != "1" and not _cached():
            _compile_elsewhere()          # if it fails, warm_up compiles here instead
        warm_up()
    except Exception as error:  # noqa: BLE001 - numba could not compile here: numpy keeps posing
        with _lock:
            state, failure = "failed", f"{type(error).__name__}: {error}"


def warm_up_in_background() -> threading.Thread:
    """Start compiling (or loading) the kernels in a daemon thread (once per process) and return it.

    Until it finishes, the kernels are the numpy reference ones; then every
    later call uses the compiled ones.
    """
    global _warming
    with _lock:
        if _warming is None:
            _warming = threading.Thread(target=_background, name="sketchrig-warm-up", daemon=True)
            _warming.start()
    return _warming


#: The compiled kernels; the numpy ones; the numpy ones that first start the warm-up.
COMPILED_KERNELS = Kernels("compiled", **COMPILED)
REFERENCE_KERNELS = Kernels("reference", **{name: getattr(_reference, name) for name in COMPILED})
_STARTING_KERNELS = Kernels("reference", **{name: _starting(name) for name in COMPILED})


def current() -> Kernels:
    """The kernels a problem built now poses with: compiled once loaded, numpy (starting the warm-up) until then."""
    if state == "compiled":
        return COMPILED_KERNELS
    return REFERENCE_KERNELS if state in ("pinned", "failed") else _STARTING_KERNELS


if os.environ.get("SKETCHRIG_KERNELS", "auto") == "compiled":
    # Compiled on first use, in the calling thread (the behaviour before the numpy stand-ins).
    state = "compiled"
