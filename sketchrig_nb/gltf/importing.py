"""Reading a glTF face with morph targets as a BlendShapeRig, and a weights animation per frame."""
from __future__ import annotations

import numpy as np

from .._validation import InputError
from ..io.reading import check_budget
from ..rigs.blendshape import BlendShapeRig
from .accessors import Accessor, locate, read_accessor, read_indices
from .container import GltfFile, read_gltf_file
from .scene import mesh_of, parents, world_matrix

__all__ = ["load_gltf_rig", "read_gltf_weights"]

_TRIANGLES = 4
_INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")


def _primitives(gltf: GltfFile, mesh: dict, index: int) -> list:
    primitives = mesh.get("primitives")
    if not isinstance(primitives, list) or not primitives or not all(isinstance(p, dict) for p in primitives):
        raise gltf.fail(f"mesh {index}'s primitives must be a non-empty list of JSON objects, got {primitives!r:.60}")
    return primitives


def _targets(gltf: GltfFile, primitive: dict, what: str) -> list:
    targets = primitive.get("targets", [])
    if not isinstance(targets, list) or not all(isinstance(t, dict) for t in targets):
        raise gltf.fail(f"{what}'s targets must be a list of JSON objects, got {targets!r:.60}")
    return targets


def _pick_mesh(gltf: GltfFile, mesh) -> int:
    meshes = gltf.items("meshes")
    if not meshes:
        raise gltf.fail("the glTF file holds no mesh")
    if mesh is None:
        counts = [max((len(_targets(gltf, p, f"mesh {i}")) for p in _primitives(gltf, m, i)), default=0)
                  for i, m in enumerate(meshes)]
        return int(np.argmax(counts))
    if isinstance(mesh, str):
        names = [m.get("name") for m in meshes]
        if mesh not in names:
            raise gltf.fail(f"no mesh named {mesh!r}; the file has {names[:20]}")
        return names.index(mesh)
    if isinstance(mesh, bool) or not isinstance(mesh, (int, np.integer)) or not 0 <= int(mesh) < len(meshes):
        raise InputError(f"mesh must be a name or an index in 0..{len(meshes) - 1}, got {mesh!r}")
    return int(mesh)


def _position(gltf: GltfFile, primitive: dict, what: str):
    """The POSITION accessor index of a primitive's attributes (refused when absent)."""
    position = gltf.mapping(primitive, "attributes", f"{what}'s attributes").get("POSITION")
    if position is None:
        raise gltf.fail(f"{what} has no POSITION attribute")
    return position


def _check_budget(gltf: GltfFile, primitives: list, index: int) -> None:
    """Refuse, before reading any accessor, a mesh whose arrays would pass the read budget.

    Each use of an accessor counts: morph targets that share one accessor
    each become their own rows of the deltas.
    """
    vertices, targets, total = 0, 0, 0
    for k, primitive in enumerate(primitives):
        what = f"mesh {index} primitive {k}"
        positions = Accessor(gltf, _position(gltf, primitive, what))
        locate(gltf, positions)
        uses = _targets(gltf, primitive, what)
        for shared in _distinct([target.get("POSITION") for target in uses]):
            locate(gltf, _target_accessor(gltf, shared, positions.count))   # past its buffer: damaged, not large
        if primitive.get("indices") is not None:
            indices = Accessor(gltf, primitive["indices"])
            locate(gltf, indices)
            total += indices.count * 8
        vertices, targets = vertices + positions.count, len(uses)
        total += (1 + len(uses)) * positions.count * 3 * 8
    check_budget(total, gltf.path, f"{targets} morph targets of {vertices} vertices in mesh {index}, "
                                   f"float64")


def _distinct(indices: list) -> list:
    """The accessor indices of a primitive's targets, each once (a non-integer one kept, to be refused)."""
    odd = [i for i in indices if i is not None and (isinstance(i, bool) or not isinstance(i, int))]
    return odd[:1] + sorted({i for i in indices if i is not None and not odd})


def _target_accessor(gltf: GltfFile, index, count: int) -> Accessor:
    """A morph target's POSITION accessor, refused unless it has ``count`` elements."""
    accessor = Accessor(gltf, index)
    if accessor.count != count:
        raise gltf.fail(f"accessor {accessor.index} has {accessor.count} elements, expected {count} "
                        f"(one per vertex)")
    return accessor


def _read_primitive(gltf: GltfFile, primitive: dict, what: str) -> tuple:
    """(positions (n, 3), triangles (t, 3) local ids, deltas (d, n, 3)) of one triangle primitive."""
    mode = primitive.get("mode", _TRIANGLES)
    if mode != _TRIANGLES or isinstance(mode, bool):
        raise gltf.fail(f"only triangle primitives can be read (mode 4), {what} has mode {mode!r:.40}")
    points = read_accessor(gltf, _position(gltf, primitive, what))
    if points.ndim != 2 or points.shape[1] != 3:
        raise gltf.fail(f"{what}'s POSITION must be VEC3, got {points.shape[1] if points.ndim == 2 else 1} values "
                        f"a vertex")
    if primitive.get("indices") is not None:
        ids = read_indices(gltf, primitive["indices"], len(points), what)
    elif len(points) % 3:
        raise gltf.fail(f"{what} has no indices and {len(points)} vertices, not whole triangles")
    else:
        ids = np.arange(len(points)).reshape(-1, 3)
    targets = _targets(gltf, primitive, what)
    deltas = np.zeros((len(targets), len(points), 3))
    for k, target in enumerate(targets):
        position = target.get("POSITION")
        if position is None:
            continue
        if Accessor(gltf, position).width != 3:
            raise gltf.fail(f"{what}'s morph target {k} POSITION (accessor {position}) must be VEC3")
        deltas[k] = read_accessor(gltf, position, count=len(points))
    return points, ids, deltas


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
    FileNotFoundError
        No file there.
    FileFormatError
        An InputError naming the file and the field: an unreadable or
        damaged file ("the file is truncated or damaged"), a mesh without
        morph targets, non-triangle primitives, primitives with different
        target counts, float or out-of-range indices, a node hierarchy with
        a cycle or a missing child, a buffer URI that leaves the model's
        folder (or is absolute), or arrays past
        :data:`~sketchrig_nb.io.reading.MAX_READ_BYTES` (counted before
        anything is allocated, each use of a shared accessor included).
    """
    gltf = read_gltf_file(path)
    index = _pick_mesh(gltf, mesh)
    source = gltf.items("meshes")[index]
    primitives = _primitives(gltf, source, index)
    counts = {len(_targets(gltf, p, f"mesh {index}")) for p in primitives}
    if counts == {0}:
        raise gltf.fail(f"mesh {source.get('name') or index!r} has no morph targets, so it is not a blend-shape face")
    if len(counts) != 1:
        raise gltf.fail(f"the primitives of mesh {source.get('name') or index!r} have different morph target "
                        f"counts {sorted(counts)}")
    parents(gltf)
    _check_budget(gltf, primitives, index)
    parts = [_read_primitive(gltf, p, f"mesh {index} primitive {k}") for k, p in enumerate(primitives)]
    offsets = np.cumsum([0] + [len(points) for points, _, _ in parts])
    neutral = np.vstack([points for points, _, _ in parts])
    faces = np.vstack([ids + offset for (_, ids, _), offset in zip(parts, offsets)])
    stacked = np.concatenate([deltas for _, _, deltas in parts], axis=1)               # (d, V, 3)
    if apply_transform:
        matrix = world_matrix(gltf, index)
        neutral = neutral @ matrix[:3, :3].T + matrix[:3, 3]
        stacked = stacked @ matrix[:3, :3].T
    names = _target_names(gltf, source, primitives, len(stacked))
    try:
        return BlendShapeRig(neutral, stacked, faces, names, _bounds(gltf, source, len(names)))
    except InputError as error:
        raise gltf.fail(f"does not hold a valid blend-shape face: {error}") from None


def _bounds(gltf: GltfFile, mesh: dict, count: int):
    """``extras.sketchrig.bounds`` when it is (count, 2) finite numbers; None when absent or of another count."""
    extras = mesh.get("extras")
    ours = extras.get("sketchrig") if isinstance(extras, dict) else None
    bounds = ours.get("bounds") if isinstance(ours, dict) else None
    if not isinstance(bounds, list) or len(bounds) != count:
        return None
    rows = [gltf.numbers({"b": row}, "b", 2, f"extras.sketchrig.bounds[{k}]") for k, row in enumerate(bounds)]
    return np.asarray(rows).reshape(count, 2)


def _target_names(gltf: GltfFile, mesh: dict, primitives: list, count: int) -> list:
    for extras in (mesh.get("extras"), *(p.get("extras") for p in primitives)):
        names = extras.get("targetNames") if isinstance(extras, dict) else None
        if isinstance(names, list) and len(names) == count and all(isinstance(n, str) for n in names):
            return names
    names = []
    for target in _targets(gltf, primitives[0], "primitive 0"):
        position = target.get("POSITION")
        names.append(None if position is None else Accessor(gltf, position).entry.get("name"))
    if all(isinstance(n, str) and n for n in names) and len(set(names)) == count:
        return names
    return [f"target_{k}" for k in range(count)]


def read_gltf_weights(path, animation: int = 0) -> tuple:
    """The morph-target weights track of a glTF animation, frame by frame.

    Returns
    -------
    times : (F,) float64 seconds
    weights : (F, d) float64
        One row per key (LINEAR or STEP; CUBICSPLINE keeps only the values),
        d the morph targets of the animated node's mesh.

    Raises
    ------
    FileFormatError
        When the file has no such animation, it has no weights channel, or
        a sampler's times or values do not match its keys and targets.
    """
    gltf = read_gltf_file(path)
    clips = gltf.items("animations")
    if isinstance(animation, bool) or not isinstance(animation, int) or not 0 <= animation < len(clips):
        raise gltf.fail(f"the file has {len(clips)} animations, asked for number {animation!r}")
    clip = clips[animation]
    samplers = clip.get("samplers", [])
    channels = clip.get("channels", [])
    if not isinstance(samplers, list) or not isinstance(channels, list) or not all(
            isinstance(item, dict) for item in samplers + channels):
        raise gltf.fail(f"animation {animation}'s samplers and channels must be lists of JSON objects")
    for k, channel in enumerate(channels):
        target = gltf.mapping(channel, "target", f"animation {animation} channel {k}'s target")
        if target.get("path") == "weights":
            sampler = samplers[gltf.index(channel.get("sampler"), len(samplers), f"channel {k}'s sampler")]
            return _weights(gltf, sampler, target, f"animation {animation} channel {k}")
    raise gltf.fail(f"animation {animation} has no morph-target weights channel")


def _weights(gltf: GltfFile, sampler: dict, target: dict, what: str) -> tuple:
    """(times, weights) of a weights sampler, its shapes checked against its keys and the node's targets."""
    node = gltf.index(target.get("node"), len(gltf.items("nodes")), f"{what}'s target node")
    mesh = mesh_of(gltf, node)
    if mesh is None:
        raise gltf.fail(f"{what} animates the weights of node {node}, which shows no mesh")
    primitives = _primitives(gltf, gltf.items("meshes")[mesh], mesh)
    shapes = len(_targets(gltf, primitives[0], f"mesh {mesh} primitive 0"))
    interpolation = sampler.get("interpolation", "LINEAR")
    if interpolation not in _INTERPOLATIONS:
        raise gltf.fail(f"{what}'s interpolation is {interpolation!r:.40}; expected one of {list(_INTERPOLATIONS)}")
    times = read_accessor(gltf, sampler.get("input"))
    if times.ndim != 1 or np.any(np.diff(times) <= 0):
        raise gltf.fail(f"{what}'s input must be SCALAR times in increasing order")
    per_key = shapes * (3 if interpolation == "CUBICSPLINE" else 1)
    output = Accessor(gltf, sampler.get("output"))
    if output.width != 1 or output.count != len(times) * per_key:
        raise gltf.fail(f"{what}'s output holds {output.count} {output.type} values; expected {per_key} "
                        f"SCALARs for each of its {len(times)} keys ({shapes} morph targets, {interpolation})")
    values = read_accessor(gltf, sampler.get("output")).reshape(len(times), -1)
    if interpolation == "CUBICSPLINE":
        values = values.reshape(len(times), 3, shapes)[:, 1]          # (in-tangent, value, out-tangent)
    return times, values
