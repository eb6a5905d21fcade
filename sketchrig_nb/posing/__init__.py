"""Sketch-based posing (paper §3.1): the rig parameters that carry reference curves onto sketched targets.

The modules, in the order a pose is computed:

:mod:`.solve`
    :func:`pose`, the entry point: validation once, then one strategy.
:mod:`.problem`
    :class:`PoseProblem`, eq. 2 + eq. 3 for one set of curves: residuals,
    Jacobians and energies over only the vertices under the curves.
:mod:`.selection`
    Which parameters are searched (those that visibly move the curves).
:mod:`.pricing`
    :class:`~.pricing.Pricing`, the weights and regularisation a solve
    minimises with; the artist prior's, centred at the anchor.
:mod:`.artist`, :mod:`.prior`
    The artist prior's search and what it prefers.
:mod:`.correspondence`
    Which target point each reference point is measured against (the
    paper's fixed arc-length pairing, or the default re-projected one).
:mod:`.irls`, :mod:`.qp`
    The default solver, iteratively reweighted least squares, and the
    box-constrained QP each of its steps solves.
:mod:`.simplex`
    The paper's downhill simplex (``solver="simplex"``).
:mod:`.cleanup`
    §3.1's cleanup stage.
:mod:`.regularisation`
    Optional ``l2``/``l1`` terms towards rest, and the prior's price and ridges.
:mod:`.cache`
    :class:`PoseCache`, what poses of the same curves share, owned by the caller.
:mod:`.backend`
    Which kernels pose (compiled or numpy), for code outside this package.

``docs/engine.md`` (in the repository) is the map of the engine.
"""
from .cache import PoseCache
from .cleanup import DEFAULT_CLEANUP_THRESHOLD
from .problem import PoseProblem
from .result import PoseResult
from .solve import AUTO_ACTIVE_FRACTION, SOLVERS, pose

__all__ = ["pose", "PoseResult", "PoseProblem", "PoseCache", "SOLVERS", "DEFAULT_CLEANUP_THRESHOLD",
           "AUTO_ACTIVE_FRACTION"]
