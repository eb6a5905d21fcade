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

Reading checks every field it uses and every length against the bytes the
file holds (:mod:`.container`, :mod:`.accessors`, :mod:`.scene`): a
truncated or damaged file, a node hierarchy with a cycle, float indices, a
sampler of the wrong shape, a buffer URI that leaves the model's folder, or
arrays past :data:`~sketchrig_nb.io.reading.MAX_READ_BYTES` each end in a
:class:`~sketchrig_nb.io.FileFormatError` naming the file and the field.
"""
from .export import export_glb
from .importing import load_gltf_rig, read_gltf_weights

__all__ = ["export_glb", "load_gltf_rig", "read_gltf_weights"]
