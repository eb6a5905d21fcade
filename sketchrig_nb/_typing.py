"""Names for the array shapes the package passes around (``numpy.typing``).

numpy's annotations cannot state shapes, so each alias names the shape and
units its docstrings use; arguments annotated ``ArrayLike`` are converted
and validated on entry (:mod:`._validation`).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ArrayLike", "NDArray", "Points", "Pixels", "Faces", "VertexIds", "Params", "Bounds", "Depths"]

#: (n, 3) float64 world points (the meshes' units, about centimetres for the faces).
Points = NDArray[np.float64]
#: (n, 2) float64 canvas pixels: origin top-left, x right, y down.
Pixels = NDArray[np.float64]
#: (f, 3) int64 vertex ids of triangles, counter-clockwise seen from outside.
Faces = NDArray[np.int64]
#: (k,) int64 vertex ids.
VertexIds = NDArray[np.int64]
#: (d,) float64 rig parameters, one per articulation dimension.
Params = NDArray[np.float64]
#: (d, 2) float64 lower and upper bound of each parameter.
Bounds = NDArray[np.float64]
#: (n,) float64 distances along the camera's view direction (world units).
Depths = NDArray[np.float64]
