"""glTF 2.0 in and out: blend-shape faces as morph targets, animations as weights.

``export_glb`` writes a binary glTF (``.glb``) that three.js and Blender
open: one mesh (positions, normals, triangle indices), the rig's shapes as
morph targets (POSITION deltas) named in ``mesh.extras.targetNames`` (the
convention three.js and Blender read), and optionally an
:class:`~sketchrig_nb.video.Animation` as a ``weights`` channel
(LINEAR, one key per frame at ``frame / fps`` seconds).

``load_gltf_rig`` reads a ``.glb`` or ``.gltf`` face with morph targets (the
form in which ARKit-style avatar faces are shared) as a
:class:`~sketchrig_nb.rigs.BlendShapeRig`; export then import gives the same
rig back to float32 precision. ``read_gltf_weights`` reads a weights
animation back, per frame.

glTF stores float32, so a round trip is exact to float32, not float64; glTF
is an exchange format here, not one of our files (those are JSON + npz).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib

from .io import atomic_write
from .normals import vertex_normals
from .rigs.blendshape import BlendShapeRig

__all__ = ["export_glb", "load_gltf_rig", "read_gltf_weights"]

_FLOAT, _UINT16, _UINT32 = 5126, 5123, 5125
_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


# ------------------------------------------------------------------ export
class _Blob:
    """One binary buffer grown view by view, each view 4-byte aligned as glTF asks."""

    def __init__(self, gltf):
        self.gltf, self.chunks, self.size = gltf, [], 0

    def add(self, array, accessor_type, target=None, bounds=False) -> int:
        """Append ``array`` as a bufferView + accessor; returns the accessor index."""
        array = np.ascontiguousarray(array)
        data = array.tobytes()
        pad = (-len(data)) % 4
        view = pygltflib.BufferView(buffer=0, byteOffset=self.size, byteLength=len(data), target=target)
        self.chunks.append(data + b"\0" * pad)
        self.size += len(data) + pad
        self.gltf.bufferViews.append(view)
        component = {np.dtype(np.float32): _FLOAT, np.dtype(np.uint16): _UINT16,
                     np.dtype(np.uint32): _UINT32}[array.dtype]
        count = len(array) if accessor_type != "SCALAR" else array.size
        accessor = pygltflib.Accessor(bufferView=len(self.gltf.bufferViews) - 1, componentType=component,
                                      count=count, type=accessor_type)
        if bounds:
            flat = array.reshape(count, -1)
            accessor.min, accessor.max = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.gltf.accessors.append(accessor)
        return len(self.gltf.accessors) - 1

    def bytes(self) -> bytes:
        return b"".join(self.chunks)


def export_glb(path, rig, animation=None, fps: float | None = None, name: str = "face") -> Path:
    """Write a rig (and an animation of it) as binary glTF with morph targets.

    Parameters
    ----------
    path : str or Path
        The ``.glb`` file to write (atomically).
    rig : BlendShapeRig
        Its rest mesh, faces and shape deltas (world units, float32 in the
        file). Bounds go to ``mesh.extras.sketchrig.bounds`` so that
        :func:`load_gltf_rig` restores them.
    animation : Animation or (F, d) array, optional
        Per-frame weights, in the rig's parameter order.
    fps : float, optional
        Frame rate of the weights track; the animation's own by default
        (25 for a plain array).
    name : str
        Mesh and node name.

    Returns
    -------
    Path

    Raises
    ------
    TypeError
        When the rig has no shape deltas (only blend-shape rigs are linear
        in their parameters, which morph targets are).
    ValueError
        For an animation of another parameter count or a non-positive fps.
    """
    if not isinstance(rig, BlendShapeRig):
        raise TypeError(f"export_glb needs a BlendShapeRig (morph targets are blend shapes), got {type(rig).__name__}")
    weights, rate = _animation_weights(animation, rig, fps)
    gltf = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0", generator="sketchrig_nb"))
    blob = _Blob(gltf)
    vertices = rig.rest_vertices
    indices = rig.faces.astype(np.uint16 if len(vertices) <= 65535 else np.uint32).reshape(-1)
    attributes = pygltflib.Attributes(
        POSITION=blob.add(vertices.astype(np.float32), "VEC3", _ARRAY_BUFFER, bounds=True),
        NORMAL=blob.add(vertex_normals(vertices, rig.faces).astype(np.float32), "VEC3", _ARRAY_BUFFER))
    targets = [{"POSITION": blob.add(delta.astype(np.float32), "VEC3", _ARRAY_BUFFER, bounds=True)}
               for delta in rig.deltas]
    primitive = pygltflib.Primitive(attributes=attributes, indices=blob.add(indices, "SCALAR", _ELEMENT_ARRAY_BUFFER),
                                    targets=targets, mode=pygltflib.TRIANGLES)
    extras = {"targetNames": list(rig.names), "sketchrig": {"bounds": rig.bounds.tolist()}}
    gltf.meshes.append(pygltflib.Mesh(name=name, primitives=[primitive], weights=rig.rest.tolist(), extras=extras))
    gltf.nodes.append(pygltflib.Node(name=name, mesh=0))
    gltf.scenes.append(pygltflib.Scene(nodes=[0]))
    gltf.scene = 0
    if weights is not None:
        times = (np.arange(len(weights)) / rate).astype(np.float32)
        sampler = pygltflib.AnimationSampler(input=blob.add(times, "SCALAR", bounds=True),
                                             output=blob.add(weights.astype(np.float32).reshape(-1), "SCALAR"),
                                             interpolation="LINEAR")
        channel = pygltflib.AnimationChannel(sampler=0, target=pygltflib.AnimationChannelTarget(node=0, path="weights"))
        gltf.animations.append(pygltflib.Animation(name="video", samplers=[sampler], channels=[channel]))
    gltf.buffers.append(pygltflib.Buffer(byteLength=blob.size))
    gltf.set_binary_blob(blob.bytes())
    path = Path(path)
    data = b"".join(gltf.save_to_bytes())
    atomic_write(path, lambda stream: stream.write(data))
    return path


def _animation_weights(animation, rig, fps):
    if animation is None:
        return None, None
    if hasattr(animation, "x") and hasattr(animation, "names"):
        if tuple(animation.names) != tuple(rig.names):
            raise ValueError("the animation's parameter names differ from the rig's; export it with its own rig")
        weights, rate = np.asarray(animation.x, dtype=np.float64), animation.fps
    else:
        weights, rate = np.asarray(animation, dtype=np.float64), 25.0
    rate = float(rate if fps is None else fps)
    if weights.ndim != 2 or weights.shape[1] != rig.n_params or len(weights) == 0:
        raise ValueError(f"animation weights must be (F, {rig.n_params}), got shape {weights.shape}")
    if not np.all(np.isfinite(weights)):
        raise ValueError("animation weights must be finite")
    if not rate > 0:
        raise ValueError(f"fps must be positive, got {rate}")
    return weights, rate


# ------------------------------------------------------------------ import
def _load(path) -> tuple:
    """(GLTF2 with every buffer in one binary blob, the blob)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no glTF file at {path}")
    try:
        gltf = pygltflib.GLTF2().load(str(path))
    except Exception as error:  # noqa: BLE001 - pygltflib raises many kinds on malformed files
        raise ValueError(f"{path} is not a readable glTF file: {error}") from error
    if gltf is None:
        raise ValueError(f"{path} is not a readable glTF file")
    if gltf.buffers and not gltf.binary_blob():
        _check_buffer_uris(gltf, path)
        gltf.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)      # data URIs or .bin files beside it
    return gltf, gltf.binary_blob() or b""


def _check_buffer_uris(gltf, path: Path) -> None:
    """Refuse buffer URIs that would read a file outside the model's folder.

    A ``.gltf`` names its ``.bin`` files by relative URI; ``../../secret.bin``
    or an absolute path would otherwise load any file the user can read (and
    hand its bytes to whoever made the model, e.g. through an export).
    """
    folder = path.parent.resolve()
    for index, buffer in enumerate(gltf.buffers):
        uri = buffer.uri
        if uri is None or uri.startswith("data:"):
            continue
        described = f"{path}: buffer {index} names {uri!r}"
        if ":" in uri.split("/")[0] or uri.startswith(("/", "\\")) or Path(uri).is_absolute():
            raise ValueError(f"{described}; only data: URIs and files beside the model are read, "
                             f"not absolute paths or other schemes")
        target = (folder / uri).resolve()
        if not target.is_relative_to(folder):
            raise ValueError(f"{described}, which is outside the model's folder {folder}; "
                             f"only files in that folder are read")
        if not target.is_file():
            raise ValueError(f"{described}, which does not exist beside the model")


def _accessor(gltf, index):
    """Accessor ``index``, its component dtype and width, with the fields checked."""
    if not isinstance(index, int) or not 0 <= index < len(gltf.accessors):
        raise ValueError(f"accessor {index!r} does not exist: the file has {len(gltf.accessors)} accessors")
    accessor = gltf.accessors[index]
    if accessor.componentType not in _COMPONENTS or accessor.type not in _WIDTH:
        raise ValueError(f"accessor {index} has componentType {accessor.componentType!r} and type "
                         f"{accessor.type!r}; expected one of {sorted(_COMPONENTS)} and of {sorted(_WIDTH)}")
    if not isinstance(accessor.count, int) or accessor.count < 0:
        raise ValueError(f"accessor {index} has count {accessor.count!r}; expected a whole number >= 0")
    return accessor, np.dtype(_COMPONENTS[accessor.componentType]), _WIDTH[accessor.type]


def _span(gltf, blob, view_index, offset, count, element, stride=None, what="accessor") -> tuple:
    """(start, stride) in ``blob`` of ``count`` elements of ``element`` bytes, checked to lie in their view.

    Done before any array is made: a count of 1e9 in a small file must be an
    error, not a request for gigabytes.
    """
    if not isinstance(view_index, int) or not 0 <= view_index < len(gltf.bufferViews):
        raise ValueError(f"{what} uses bufferView {view_index!r}, which does not exist")
    view = gltf.bufferViews[view_index]
    view_start = view.byteOffset or 0
    view_end = view_start + (view.byteLength or 0)
    if view_start < 0 or view_end > len(blob):
        raise ValueError(f"bufferView {view_index} spans bytes {view_start}..{view_end}, but the buffer "
                         f"holds {len(blob)}")
    stride = stride or view.byteStride or element
    start = view_start + (offset or 0)
    needed = 0 if count == 0 else (count - 1) * stride + element
    if stride < element or start < view_start or start + needed > view_end:
        raise ValueError(f"{what} declares {count} elements of {element} bytes (stride {stride}) at byte "
                         f"{start}, more than bufferView {view_index}'s {view.byteLength} bytes hold")
    return start, stride


def _read_accessor(gltf, blob, index, count=None) -> np.ndarray:
    """An accessor's values as float64 (count, width) (or (count,) for SCALAR), sparse and strides handled.

    ``count``, when given, is the element count the accessor must have (a
    morph target's, that of its mesh's positions).
    """
    accessor, dtype, width = _accessor(gltf, index)
    if count is not None and accessor.count != count:
        raise ValueError(f"accessor {index} has {accessor.count} elements, expected {count} (one per vertex)")
    if accessor.bufferView is None and count is None and accessor.count > len(blob):
        # All zeros but what sparse sets: only morph targets do that, and they
        # have a count to match; a mesh's own data takes bytes per element.
        raise ValueError(f"accessor {index} declares {accessor.count} elements with no data behind them")
    values = None
    if accessor.bufferView is not None:
        start, stride = _span(gltf, blob, accessor.bufferView, accessor.byteOffset, accessor.count,
                              dtype.itemsize * width, what=f"accessor {index}")
        rows = np.ndarray((accessor.count, width), dtype=dtype, buffer=blob, offset=start,
                          strides=(stride, dtype.itemsize))
        values = rows.astype(np.float64)
        if accessor.normalized:
            values = _normalise(values, dtype)
    if values is None:
        values = np.zeros((accessor.count, width))
    if accessor.sparse is not None:
        _apply_sparse(gltf, blob, index, accessor, dtype, width, values)
    return values[:, 0] if accessor.type == "SCALAR" else values


def _apply_sparse(gltf, blob, index, accessor, dtype, width, values) -> None:
    """Overwrite ``values`` (count, width) at the sparse indices of accessor ``index``."""
    sparse = accessor.sparse
    if not isinstance(sparse.count, int) or not 0 <= sparse.count <= accessor.count:
        raise ValueError(f"accessor {index} has {sparse.count!r} sparse values; expected 0..{accessor.count}")
    if sparse.indices.componentType not in (5121, 5123, 5125):
        raise ValueError(f"accessor {index}'s sparse indices have componentType {sparse.indices.componentType!r}, "
                         f"expected an unsigned integer type (5121, 5123 or 5125)")
    ids = _read_raw(gltf, blob, sparse.indices.bufferView, sparse.indices.byteOffset, sparse.count,
                    np.dtype(_COMPONENTS[sparse.indices.componentType]), 1,
                    f"accessor {index}'s sparse indices").ravel().astype(np.int64)
    if ids.size and ids.max() >= accessor.count:
        raise ValueError(f"accessor {index}'s sparse indices reach {ids.max()}, past its {accessor.count} elements")
    changed = _read_raw(gltf, blob, sparse.values.bufferView, sparse.values.byteOffset, sparse.count, dtype,
                        width, f"accessor {index}'s sparse values").astype(np.float64)
    values[ids] = _normalise(changed, dtype) if accessor.normalized else changed


def _read_raw(gltf, blob, view_index, offset, count, dtype, width, what):
    element = dtype.itemsize * width
    start, _ = _span(gltf, blob, view_index, offset, count, element, stride=element, what=what)
    return np.frombuffer(blob, dtype=dtype, count=count * width, offset=start).reshape(count, width)


def _normalise(values, dtype):
    info = np.iinfo(dtype)
    return np.maximum(values / info.max, -1.0) if info.min < 0 else values / info.max


def _node_matrix(node) -> np.ndarray:
    """A node's local 4x4 (glTF: matrix column-major, or T * R * S)."""
    if node.matrix is not None:
        return np.asarray(node.matrix, dtype=np.float64).reshape(4, 4).T
    matrix = np.eye(4)
    x, y, z, w = node.rotation if node.rotation is not None else (0, 0, 0, 1)
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    scale = node.scale if node.scale is not None else (1, 1, 1)
    matrix[:3, :3] = rotation * np.asarray(scale, dtype=np.float64)[None, :]
    matrix[:3, 3] = node.translation if node.translation is not None else (0, 0, 0)
    return matrix


def _world_matrix(gltf, mesh_index) -> np.ndarray:
    """World transform of the first node that shows the mesh (identity when none does)."""
    parents = {child: i for i, node in enumerate(gltf.nodes) for child in (node.children or [])}
    for i, node in enumerate(gltf.nodes):
        if node.mesh == mesh_index:
            matrix = _node_matrix(node)
            while i in parents:
                i = parents[i]
                matrix = _node_matrix(gltf.nodes[i]) @ matrix
            return matrix
    return np.eye(4)


def _pick_mesh(gltf, mesh):
    if not gltf.meshes:
        raise ValueError("the glTF file holds no mesh")
    if mesh is None:
        counts = [max((len(p.targets or []) for p in m.primitives), default=0) for m in gltf.meshes]
        return int(np.argmax(counts))
    if isinstance(mesh, str):
        names = [m.name for m in gltf.meshes]
        if mesh not in names:
            raise ValueError(f"no mesh named {mesh!r}; the file has {names}")
        return names.index(mesh)
    if not 0 <= int(mesh) < len(gltf.meshes):
        raise ValueError(f"mesh index {mesh} out of range: the file has {len(gltf.meshes)} meshes")
    return int(mesh)


def load_gltf_rig(path, mesh=None, apply_transform: bool = True) -> BlendShapeRig:
    """A blend-shape rig from a ``.glb`` / ``.gltf`` mesh with morph targets.

    Parameters
    ----------
    path : str or Path
    mesh : int or str, optional
        Which mesh; by default the one with the most morph targets. Its
        triangle primitives are merged into one vertex list.
    apply_transform : bool
        Apply the world transform of the (first) node showing the mesh to
        the positions and, without translation, to the deltas.

    Returns
    -------
    BlendShapeRig
        Shape names from ``mesh.extras.targetNames`` (or a primitive's),
        else the target POSITION accessors' names, else ``target_<k>``;
        bounds from ``mesh.extras.sketchrig.bounds`` when present, else [0, 1].

    Raises
    ------
    FileNotFoundError, ValueError
        A missing file; an unreadable one, a mesh without morph targets,
        non-triangle primitives, or primitives with different target counts;
        a buffer URI that leaves the model's folder (or is absolute); an
        accessor that declares more data than its buffer holds (checked
        before anything is allocated).
    """
    gltf, blob = _load(path)
    index = _pick_mesh(gltf, mesh)
    source = gltf.meshes[index]
    counts = {len(p.targets or []) for p in source.primitives}
    if counts == {0}:
        raise ValueError(f"mesh {source.name or index!r} has no morph targets, so it is not a blend-shape face")
    if len(counts) != 1:
        raise ValueError(f"the primitives of mesh {source.name or index!r} have different morph target counts {counts}")
    positions, faces, deltas, offset = [], [], [], 0
    for primitive in source.primitives:
        if primitive.mode not in (None, pygltflib.TRIANGLES):
            raise ValueError(f"only triangle primitives can be read (mode 4), got mode {primitive.mode}")
        points = _read_accessor(gltf, blob, primitive.attributes.POSITION)
        ids = (np.arange(len(points)) if primitive.indices is None
               else _read_accessor(gltf, blob, primitive.indices).astype(np.int64))
        positions.append(points)
        faces.append(ids.reshape(-1, 3) + offset)
        deltas.append([_read_accessor(gltf, blob, _position(t), count=len(points)) if _position(t) is not None
                       else np.zeros_like(points) for t in primitive.targets])
        offset += len(points)
    neutral = np.vstack(positions)
    stacked = np.concatenate([np.stack(d) for d in deltas], axis=1)                 # (d, V, 3)
    if apply_transform:
        matrix = _world_matrix(gltf, index)
        neutral = neutral @ matrix[:3, :3].T + matrix[:3, 3]
        stacked = stacked @ matrix[:3, :3].T
    names = _target_names(gltf, source, len(stacked))
    bounds = ((source.extras or {}).get("sketchrig") or {}).get("bounds")
    if bounds is not None and np.shape(bounds) != (len(names), 2):
        bounds = None
    return BlendShapeRig(neutral, stacked, np.vstack(faces), names, bounds)


def _position(target):
    """The POSITION accessor of a morph target (pygltflib gives dicts; accept Attributes too)."""
    return target.get("POSITION") if isinstance(target, dict) else getattr(target, "POSITION", None)


def _target_names(gltf, mesh, count) -> list:
    for extras in (mesh.extras, *(p.extras for p in mesh.primitives)):
        names = (extras or {}).get("targetNames")
        if names is not None and len(names) == count:
            return [str(n) for n in names]
    first = mesh.primitives[0].targets
    names = [gltf.accessors[_position(t)].name if _position(t) is not None else None for t in first]
    if all(names) and len(set(names)) == count:
        return names
    return [f"target_{k}" for k in range(count)]


def read_gltf_weights(path, animation: int = 0) -> tuple:
    """The morph-target weights track of a glTF animation, frame by frame.

    Returns
    -------
    times : (F,) float64 seconds
    weights : (F, d) float64
        One row per key (LINEAR or STEP; CUBICSPLINE keeps only the values).

    Raises
    ------
    ValueError
        When the file has no such animation or it has no weights channel.
    """
    gltf, blob = _load(path)
    if not 0 <= animation < len(gltf.animations):
        raise ValueError(f"the file has {len(gltf.animations)} animations, asked for number {animation}")
    clip = gltf.animations[animation]
    for channel in clip.channels:
        if channel.target.path == "weights":
            sampler = clip.samplers[channel.sampler]
            times = _read_accessor(gltf, blob, sampler.input)
            values = _read_accessor(gltf, blob, sampler.output).reshape(len(times), -1)
            if sampler.interpolation == "CUBICSPLINE":
                values = values.reshape(len(times), 3, -1)[:, 1]
            return times, values
    raise ValueError(f"animation {animation} has no morph-target weights channel")
