"""glTF accessors read as float64 arrays: every field, span and value checked before anything is allocated."""
from __future__ import annotations

import numpy as np

from ..io.reading import check_budget
from .container import _DAMAGED, GltfFile

__all__ = ["Accessor", "locate", "read_accessor", "read_indices"]

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_UNSIGNED = (5121, 5123, 5125)
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _hashable_in(value, options) -> bool:
    """``value`` is one of ``options`` (an int or str, never a bool: JSON ``true`` is not 1)."""
    return isinstance(value, (int, str)) and not isinstance(value, bool) and value in options


class Accessor:
    """An accessor's checked fields: ``index``, ``count``, ``width``, ``dtype``, ``component``, the JSON ``entry``."""

    def __init__(self, gltf: GltfFile, index, what: str = "an accessor"):
        self.entry = gltf.entry("accessors", index, what)
        self.index = index
        component, kind = self.entry.get("componentType"), self.entry.get("type")
        if not _hashable_in(component, _COMPONENTS) or not _hashable_in(kind, _WIDTH):
            raise gltf.fail(f"accessor {index} has componentType {component!r:.40} and type {kind!r:.40}; "
                            f"expected one of {sorted(_COMPONENTS)} and of {sorted(_WIDTH)}")
        self.component, self.type = component, kind
        self.dtype, self.width = np.dtype(_COMPONENTS[component]), _WIDTH[kind]
        count = self.entry.get("count")
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise gltf.fail(f"accessor {index} has count {count!r:.40}; expected a whole number >= 0")
        self.count = count
        self.normalized = self.entry.get("normalized", False)
        if not isinstance(self.normalized, bool):
            raise gltf.fail(f"accessor {index}'s normalized must be true or false, got {self.normalized!r:.40}")

    @property
    def decoded_bytes(self) -> int:
        """Bytes of its float64 array."""
        return self.count * self.width * 8


def _span(gltf: GltfFile, view_index, offset, count: int, element: int, stride=None, what="accessor") -> tuple:
    """(buffer bytes, start, stride) of ``count`` elements of ``element`` bytes, checked to lie in their view."""
    view = gltf.entry("bufferViews", view_index, f"{what}'s bufferView")
    buffers = gltf.buffers
    buffer = buffers[gltf.index(view.get("buffer"), len(buffers), f"bufferView {view_index}'s buffer")]
    view_start = gltf.whole(view, "byteOffset", f"bufferView {view_index}'s byteOffset", default=0)
    view_length = gltf.whole(view, "byteLength", f"bufferView {view_index}'s byteLength")
    if view_start + view_length > len(buffer):
        raise gltf.fail(f"{_DAMAGED}: bufferView {view_index} spans bytes {view_start}..{view_start + view_length}, "
                        f"but its buffer holds {len(buffer)}")
    if stride is None:
        stride = gltf.whole(view, "byteStride", f"bufferView {view_index}'s byteStride", default=element, minimum=1)
    start = view_start + (offset or 0)
    needed = 0 if count == 0 else (count - 1) * stride + element
    if stride < element or start + needed > view_start + view_length:
        raise gltf.fail(f"{what} declares {count} elements of {element} bytes (stride {stride}) at byte {start}, "
                        f"more than bufferView {view_index}'s {view_length} bytes hold")
    return buffer, start, stride


def locate(gltf: GltfFile, accessor: Accessor):
    """(buffer bytes, start, stride) of an accessor's own data, checked to lie in its view; None without a view."""
    view = accessor.entry.get("bufferView")
    if view is None:
        return None
    offset = gltf.whole(accessor.entry, "byteOffset", f"accessor {accessor.index}'s byteOffset", default=0)
    element = accessor.dtype.itemsize * accessor.width
    return _span(gltf, view, offset, accessor.count, element, what=f"accessor {accessor.index}")


def read_accessor(gltf: GltfFile, index, count=None) -> np.ndarray:
    """An accessor's values as float64 ``(count, width)`` (``(count,)`` for SCALAR), sparse and strides handled.

    Parameters
    ----------
    gltf : GltfFile
    index : int
    count : int, optional
        The element count it must have (a morph target's: its mesh's vertex count).

    Raises
    ------
    FileFormatError
        A field of the wrong kind, a span past its buffer, more than the
        read budget, or float values that are not finite (a damaged file).
    """
    accessor = Accessor(gltf, index)
    if count is not None and accessor.count != count:
        raise gltf.fail(f"accessor {index} has {accessor.count} elements, expected {count} (one per vertex)")
    if accessor.entry.get("bufferView") is None and count is None and accessor.entry.get("sparse") is None:
        raise gltf.fail(f"accessor {index} declares {accessor.count} elements with no data behind them")
    span = locate(gltf, accessor)
    check_budget(accessor.decoded_bytes, gltf.path, f"accessor {index}'s {accessor.count} elements")
    if span is not None:
        buffer, start, stride = span
        rows = np.ndarray((accessor.count, accessor.width), dtype=accessor.dtype, buffer=buffer, offset=start,
                          strides=(stride, accessor.dtype.itemsize))
        values = _decoded(rows, accessor)
    else:
        values = np.zeros((accessor.count, accessor.width))
    sparse = accessor.entry.get("sparse")
    if sparse is not None:
        _apply_sparse(gltf, accessor, gltf.mapping(accessor.entry, "sparse", f"accessor {index}'s sparse"), values)
    _check_finite(gltf, accessor, values)
    return values[:, 0] if accessor.type == "SCALAR" else values


def _decoded(raw: np.ndarray, accessor: Accessor) -> np.ndarray:
    values = raw.astype(np.float64)
    if accessor.normalized and accessor.dtype.kind in "iu":
        info = np.iinfo(accessor.dtype)
        values = np.maximum(values / info.max, -1.0) if info.min < 0 else values / info.max
    return values


def _check_finite(gltf: GltfFile, accessor: Accessor, values: np.ndarray) -> None:
    if accessor.dtype.kind == "f" and not np.isfinite(values).all():
        bad = int(np.count_nonzero(~np.isfinite(values)))
        raise gltf.fail(f"{_DAMAGED}: accessor {accessor.index} holds {bad} NaN or infinite values")


def _apply_sparse(gltf: GltfFile, accessor: Accessor, sparse: dict, values: np.ndarray) -> None:
    """Overwrite ``values`` (count, width) at the sparse indices of ``accessor``."""
    what = f"accessor {accessor.index}'s sparse"
    count = sparse.get("count")
    if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count <= accessor.count:
        raise gltf.fail(f"accessor {accessor.index} has {count!r:.40} sparse values; expected 0..{accessor.count}")
    indices = gltf.mapping(sparse, "indices", f"{what} indices")
    if not _hashable_in(indices.get("componentType"), _UNSIGNED):
        raise gltf.fail(f"{what} indices have componentType {indices.get('componentType')!r:.40}, expected an "
                        f"unsigned integer type (5121, 5123 or 5125)")
    ids = _read_raw(gltf, indices, count, np.dtype(_COMPONENTS[indices["componentType"]]), 1,
                    f"{what} indices").ravel().astype(np.int64)
    if ids.size and ids.max() >= accessor.count:
        raise gltf.fail(f"{what} indices reach {ids.max()}, past its {accessor.count} elements")
    changed = _read_raw(gltf, gltf.mapping(sparse, "values", f"{what} values"), count, accessor.dtype,
                        accessor.width, f"{what} values")
    values[ids] = _decoded(changed, accessor)


def _read_raw(gltf: GltfFile, entry: dict, count: int, dtype, width: int, what: str) -> np.ndarray:
    element = dtype.itemsize * width
    offset = gltf.whole(entry, "byteOffset", f"{what}' byteOffset", default=0)
    buffer, start, _ = _span(gltf, entry.get("bufferView"), offset, count, element, stride=element, what=what)
    return np.frombuffer(buffer, dtype=dtype, count=count * width, offset=start).reshape(count, width)


def read_indices(gltf: GltfFile, index, vertex_count: int, what: str) -> np.ndarray:
    """A primitive's triangle indices, ``(t, 3)`` int64: unsigned integer SCALARs below ``vertex_count``.

    Raises
    ------
    FileFormatError
        Float-typed or normalized indices (refused, never truncated), a
        count that is not a multiple of 3, or an index past the vertices.
    """
    accessor = Accessor(gltf, index)
    if accessor.component not in _UNSIGNED or accessor.type != "SCALAR" or accessor.normalized:
        raise gltf.fail(f"{what}'s indices (accessor {index}) have componentType {accessor.component} and type "
                        f"{accessor.type}; expected unsigned integer SCALARs (5121, 5123 or 5125)")
    if accessor.count % 3:
        raise gltf.fail(f"{what}'s indices (accessor {index}) hold {accessor.count} values, not whole triangles")
    ids = read_accessor(gltf, index).astype(np.int64)
    if ids.size and ids.max() >= vertex_count:
        raise gltf.fail(f"{_DAMAGED}: {what}'s indices reach vertex {ids.max()}, but it has {vertex_count}")
    return ids.reshape(-1, 3)
