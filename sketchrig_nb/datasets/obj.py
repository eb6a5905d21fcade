"""Wavefront OBJ reading that keeps the file's vertex order exactly.

Unlike ``trimesh.load``, nothing is split at UV seams, so every expression
shape of a face keeps the neutral mesh's vertex order.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _vertex_lines(data: bytes) -> list:
    """The ``v`` records of an OBJ file, without the leading ``v``."""
    first = data.find(b"v ") if data.startswith(b"v ") else data.find(b"\nv ")
    if first < 0:
        return []
    # Only the span from the first to the last v record needs splitting:
    # vt/vn/f records usually follow it and are most of the file.
    last = data.rfind(b"\nv ")
    end = data.find(b"\n", last + 1)
    block = data[first:end if end >= 0 else len(data)]
    return [line[2:] for line in block.split(b"\n") if line[:2] == b"v "]


def _parse_vertices(lines: list, source: str) -> np.ndarray:
    """``(n, 3)`` float64 from ``v x y z [w | r g b]`` records."""
    if not lines:
        return np.zeros((0, 3))
    flat = np.fromstring(b" ".join(lines), sep=" ")  # text mode: C-speed parsing
    if flat.size == 3 * len(lines):
        return flat.reshape(-1, 3)
    # Some records carry w or colours (or something unreadable): slow path.
    out = np.empty((len(lines), 3))
    for k, line in enumerate(lines):
        fields = line.split()
        try:
            out[k] = [float(value) for value in fields[:3]]
        except ValueError as error:
            raise ValueError(f"{source}: vertex record {k + 1} must hold 3 numbers, got {line!r}") from error
    return out


def _parse_faces(data: bytes, source: str) -> np.ndarray:
    """Triangles from ``f`` records, n-gons fan-triangulated, 0-based int64.

    Handles ``i``, ``i/t``, ``i//n`` and ``i/t/n`` corners and negative
    (relative) indices, which count back from the vertices read so far.
    """
    vertex_count = 0
    corners = []
    sizes = []
    for line in data.split(b"\n"):
        head = line[:2]
        if head == b"v ":
            vertex_count += 1
        elif head == b"f ":
            try:
                polygon = [int(token.split(b"/", 1)[0]) for token in line[2:].split()]
            except ValueError as error:
                raise ValueError(f"{source}: face corners must be integer vertex indices, got {line!r}") from error
            if len(polygon) < 3:
                raise ValueError(f"{source}: a face needs at least 3 corners, got {line!r}")
            # OBJ is 1-based; negative indices count back from the vertices so far.
            corners.extend(c - 1 if c > 0 else c + vertex_count for c in polygon)
            sizes.append(len(polygon))
    if not sizes:
        return np.zeros((0, 3), dtype=np.int64)
    corners = np.asarray(corners, dtype=np.int64)
    sizes = np.asarray(sizes, dtype=np.int64)
    starts = np.cumsum(sizes) - sizes
    # Fan (0, k, k+1), k = 1..n-2, keeps each polygon's winding and file order.
    per_polygon = sizes - 2
    first = np.repeat(starts, per_polygon)
    k = np.arange(per_polygon.sum()) - np.repeat(np.cumsum(per_polygon) - per_polygon, per_polygon) + 1
    return np.stack([corners[first], corners[first + k], corners[first + k + 1]], axis=1)


def read_obj(path, faces: bool = True):
    """Read the ``v`` (and ``f``) records of a Wavefront OBJ file, in file order.

    Unlike ``trimesh.load``, vertices are never split at UV seams or merged,
    so every shape of a blend-shape set keeps the same vertex order.

    Parameters
    ----------
    path : str or Path
        The ``.obj`` file.
    faces : bool
        Also read the ``f`` records (triangulated). ``False`` is faster.

    Returns
    -------
    vertices : (V, 3) float64
    faces : (F, 3) int64 or None
        0-based triangle indices, n-gons fan-triangulated; ``None`` when
        ``faces=False``.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        A record cannot be parsed or a face indexes a missing vertex.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"expected an OBJ file at {path}, found nothing there")
    data = path.read_bytes()
    vertices = _parse_vertices(_vertex_lines(data), str(path))
    if not faces:
        return vertices, None
    triangles = _parse_faces(data, str(path))
    if triangles.size and (triangles.min() < 0 or triangles.max() >= len(vertices)):
        raise ValueError(
            f"{path}: faces index vertices {triangles.min() + 1}..{triangles.max() + 1} (1-based) "
            f"but the file has {len(vertices)} vertices"
        )
    return vertices, triangles
