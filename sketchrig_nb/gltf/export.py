"""Writing a blend-shape rig, and an animation of it, as binary glTF with morph targets.

A :class:`~sketchrig_nb.rigs.SketchRig` is written as the blend shapes of
its deformers' full strokes (α = 1, :meth:`~sketchrig_nb.rigs.SketchRig.morph_targets`).
A morph target is linear: between rest and α = 1 each vertex moves on a
straight line, where a rotating deformer (and one following a sphere) moves
it on an arc. The file says so (``extras.sketchrig.note``) and gives, per
deformer, the largest distance between the two (``linear_gap``, world
units); the exact rig is our own format (:func:`sketchrig_nb.io.save_rig`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pygltflib

from .._validation import InputError, InputTypeError
from ..io import atomic_write
from ..normals import vertex_normals
from ..rigs.blendshape import BlendShapeRig
from ..rigs.sketch import SketchRig

__all__ = ["export_glb", "LINEAR_MORPH_NOTE"]

#: What a glTF of a SketchRig cannot show, written into the file.
LINEAR_MORPH_NOTE = (
    "Each morph target is a deformer's full stroke (alpha = 1). Morph targets are linear: at weights between "
    "0 and 1 a vertex moves on the straight line to its alpha = 1 place, where a rotating deformer (or one "
    "following a sphere) moves it on an arc, so a bending lid or lip cuts the corner; linear_gap gives the "
    "largest distance between the two per target (world units). The exact rig is the sketchrig rig file.")

_FLOAT, _UINT16, _UINT32 = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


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
    rig : BlendShapeRig or SketchRig
        Its rest mesh, faces and shape deltas (world units, float32 in the
        file). Bounds go to ``mesh.extras.sketchrig.bounds`` so that
        :func:`load_gltf_rig` restores them. A SketchRig's shapes are its
        deformers' full strokes, with a note (module docstring).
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
    sketched = {}
    if isinstance(rig, SketchRig):
        if rig.n_params == 0:
            raise InputError("the rig has no deformers to export: add one first")
        sketched = {"note": LINEAR_MORPH_NOTE, "linear_gap": rig.linear_gap().tolist()}
        rig = BlendShapeRig(rig.rest_vertices, rig.morph_targets(), rig.faces, rig.names, bounds=rig.bounds)
    if not isinstance(rig, BlendShapeRig):
        raise InputTypeError(f"export_glb needs a BlendShapeRig or a SketchRig (morph targets are blend shapes), "
                             f"got {type(rig).__name__}")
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
    extras = {"targetNames": list(rig.names), "sketchrig": {"bounds": rig.bounds.tolist(), **sketched}}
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
            raise InputError("the animation's parameter names differ from the rig's; export it with its own rig")
        weights, rate = np.asarray(animation.x, dtype=np.float64), animation.fps
    else:
        weights, rate = np.asarray(animation, dtype=np.float64), 25.0
    rate = float(rate if fps is None else fps)
    if weights.ndim != 2 or weights.shape[1] != rig.n_params or len(weights) == 0:
        raise InputError(f"animation weights must be (F, {rig.n_params}), got shape {weights.shape}")
    if not np.all(np.isfinite(weights)):
        raise InputError("animation weights must be finite")
    if not rate > 0:
        raise InputError(f"fps must be positive, got {rate}")
    return weights, rate
