"""Compiled (numba) curve points of a linear rig, P0 + A x; see :mod:`._kernels`.

A linear rig's curve points are an affine function of the pose
(:class:`~sketchrig_nb.posing.problem.PoseProblem`, eq. 2's p_i(x)). As a
matrix-vector product, ``A @ x`` is 3N x d, about 770 x 23 for video's face
set (209 curve anchors and up to 48 hold samples; 15 shapes and 4 feature
offsets of 2): large enough that OpenBLAS splits it over threads, small
enough that the split costs more than it saves and leaves the threads
spinning between calls (CPU spent on the second core for no gain in wall
time). This loop is single-threaded, reads A by parameter (A^T, d x 3N) so
its inner loop is contiguous, and skips parameters at 0 (most of a rig's,
in a pose).
"""
from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _linear_points(base, by_parameter, poses):
    """P0 + A x for each pose.

    Parameters
    ----------
    base : (3N,) float64
        P0, the points at x = 0, flattened.
    by_parameter : (d, 3N) float64, C-contiguous
        A^T: row j is how the points move per unit of parameter j.
    poses : (m, d) float64

    Returns
    -------
    (m, 3N) float64
    """
    count, d = poses.shape
    n = base.shape[0]
    points = np.empty((count, n))
    for k in range(count):
        row = points[k]
        for i in range(n):
            row[i] = base[i]
        for j in range(d):
            weight = poses[k, j]
            if weight != 0.0:                 # adding 0 * A[:, j] changes no point
                column = by_parameter[j]
                for i in range(n):
                    row[i] += weight * column[i]
    return points
