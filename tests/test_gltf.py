"""Tests of gltf.py: .glb export with morph targets and a weights track, import as a BlendShapeRig."""
import base64
import json
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from sketchrig_nb.gltf import export_glb, load_gltf_rig, read_gltf_weights
from sketchrig_nb.rigs import BlendShapeRig
from sketchrig_nb.video import Animation


def small_rig(rng, shapes=3):
    """A 4x4 grid of vertices (18 triangles) with random shapes and mixed bounds."""
    xs, ys = np.meshgrid(np.arange(4.0), np.arange(4.0))
    vertices = np.c_[xs.ravel(), ys.ravel(), 0.1 * rng.normal(size=16)]
    faces = []
    for r in range(3):
        for c in range(3):
            a = 4 * r + c
            faces += [[a, a + 1, a + 4], [a + 1, a + 5, a + 4]]
    deltas = rng.normal(0, 0.3, (shapes, 16, 3))
    deltas[0, :8] = 0                                   # a shape that moves only part of the mesh
    bounds = np.tile([0.0, 1.0], (shapes, 1))
    bounds[1] = [-1.0, 1.0]
    return BlendShapeRig(vertices, deltas, np.array(faces), [f"shape{k}" for k in range(shapes)], bounds)


def an_animation(rig, rng, frames=7, fps=30.0):
    x = rng.uniform(0, 1, (frames, rig.n_params))
    return Animation(x, np.zeros(frames), np.zeros(frames), np.zeros(frames), rig.names, fps)


def test_glb_holds_mesh_morph_targets_names_and_weights(tmp_path, rng):
    rig = small_rig(rng)
    animation = an_animation(rig, rng)
    path = export_glb(tmp_path / "face.glb", rig, animation)
    assert path.read_bytes()[:4] == b"glTF"
    gltf = pygltflib.GLTF2().load(str(path))
    mesh = gltf.meshes[0]
    assert mesh.extras["targetNames"] == list(rig.names) and mesh.weights == [0.0] * 3
    primitive = mesh.primitives[0]
    assert primitive.mode == pygltflib.TRIANGLES and len(primitive.targets) == 3
    position = gltf.accessors[primitive.attributes.POSITION]
    assert position.count == 16 and position.min is not None and position.max is not None
    assert gltf.accessors[primitive.attributes.NORMAL].count == 16
    assert gltf.accessors[primitive.indices].count == 18 * 3
    # The weights track, read back per frame, is the animation (float32).
    sampler = gltf.animations[0].samplers[0]
    channel = gltf.animations[0].channels[0]
    assert sampler.interpolation == "LINEAR" and channel.target.path == "weights" and channel.target.node == 0
    times, weights = read_gltf_weights(path)
    assert np.allclose(times, np.arange(7) / 30.0, atol=1e-6)
    assert weights.shape == (7, 3)
    assert np.allclose(weights, animation.x, atol=1e-6)
    for f in range(7):
        assert np.allclose(weights[f], animation.x[f], atol=1e-6), f"frame {f}"


def test_export_then_import_gives_the_same_rig(tmp_path, rng):
    rig = small_rig(rng)
    again = load_gltf_rig(export_glb(tmp_path / "face.glb", rig))
    assert again.names == rig.names
    assert np.array_equal(again.faces, rig.faces) and np.array_equal(again.bounds, rig.bounds)
    assert np.allclose(again.rest_vertices, rig.rest_vertices, atol=1e-6)
    assert np.allclose(again.deltas, rig.deltas, atol=1e-6)
    x = rng.uniform(0, 1, 3)
    assert np.allclose(again.deform(x), rig.deform(x), atol=1e-5)


def test_demo_face_round_trip_and_plain_array_weights(tmp_path, demo_rig, rng):
    rig = demo_rig.subset(["jawOpen", "eyeBlink_L", "mouthSmile_R"])
    weights = rng.uniform(0, 1, (4, 3))
    path = export_glb(tmp_path / "demo.glb", rig, weights, fps=10)
    again = load_gltf_rig(path)
    assert again.n_vertices == rig.n_vertices and again.names == rig.names
    assert np.abs(again.deltas - rig.deltas).max() < 1e-5 * np.abs(rig.rest_vertices).max()
    times, back = read_gltf_weights(path)
    assert np.allclose(times, [0, 0.1, 0.2, 0.3]) and np.allclose(back, weights, atol=1e-6)


def embedded_gltf(tmp_path, rng, sparse=False, transform=False, names_in="extras"):
    """A hand-written .gltf (JSON, buffer as a data URI), the form other tools write."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    delta = np.zeros((4, 3), np.float32)
    delta[3] = [0, 0, 1]
    indices = np.array([0, 1, 2, 1, 3, 2], np.uint16)
    chunks = [positions.tobytes(), indices.tobytes() + b"\0\0", delta.tobytes()]
    sparse_ids, sparse_values = np.array([3], np.uint32), np.array([[0, 0, 1]], np.float32)
    if sparse:
        chunks += [sparse_ids.tobytes(), sparse_values.tobytes()]
    data = b"".join(chunks)
    offsets = np.cumsum([0] + [len(c) for c in chunks])
    views = [{"buffer": 0, "byteOffset": int(offsets[k]), "byteLength": len(chunks[k])} for k in range(len(chunks))]
    accessors = [
        {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
        {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"},
        {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC3", "name": "smileLeft"},
    ]
    if sparse:
        accessors.append({"componentType": 5126, "count": 4, "type": "VEC3", "name": "blink",
                          "sparse": {"count": 1, "indices": {"bufferView": 3, "componentType": 5125},
                                     "values": {"bufferView": 4}}})
    targets = [{"POSITION": 2}] + ([{"POSITION": 3}] if sparse else [])
    mesh = {"name": "head", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "targets": targets}]}
    if names_in == "extras":
        mesh["extras"] = {"targetNames": [f"t{k}" for k in range(len(targets))]}
    node = {"mesh": 0, "children": []}
    nodes = [node]
    if transform:
        nodes = [{"children": [1], "translation": [0, 0, 5]}, {"mesh": 0, "scale": [2, 2, 2]}]
    document = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "scene": 0, "nodes": nodes,
                "meshes": [mesh], "accessors": accessors, "bufferViews": views,
                "buffers": [{"byteLength": len(data),
                             "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}]}
    path = tmp_path / "head.gltf"
    path.write_text(json.dumps(document))
    return path


def test_import_of_a_gltf_with_sparse_targets_names_and_transforms(tmp_path, rng):
    rig = load_gltf_rig(embedded_gltf(tmp_path, rng))
    assert rig.names == ("t0",) and rig.n_vertices == 4 and rig.faces.tolist() == [[0, 1, 2], [1, 3, 2]]
    assert np.allclose(rig.deform([1.0])[3], [1, 1, 1])
    sparse = load_gltf_rig(embedded_gltf(tmp_path, rng, sparse=True, names_in="accessors"))
    assert sparse.names == ("smileLeft", "blink")
    assert np.allclose(sparse.deltas[1], sparse.deltas[0])                # the sparse one moves vertex 3 only
    moved = load_gltf_rig(embedded_gltf(tmp_path, rng, transform=True))
    assert np.allclose(moved.rest_vertices[3], [2, 2, 5]) and np.allclose(moved.deltas[0, 3], [0, 0, 2])
    flat = load_gltf_rig(embedded_gltf(tmp_path, rng, transform=True), apply_transform=False)
    assert np.allclose(flat.rest_vertices[3], [1, 1, 0])


def test_bad_files_and_rigs(tmp_path, rng):
    with pytest.raises(FileNotFoundError):
        load_gltf_rig(tmp_path / "missing.glb")
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"not gltf")
    with pytest.raises(ValueError):
        load_gltf_rig(junk)
    rig = small_rig(rng)
    plain = pygltflib.GLTF2().load(str(export_glb(tmp_path / "a.glb", rig)))
    plain.meshes[0].primitives[0].targets = []
    plain.save(str(tmp_path / "plain.glb"))
    with pytest.raises(ValueError, match="no morph targets"):
        load_gltf_rig(tmp_path / "plain.glb")
    with pytest.raises(ValueError, match="no mesh named"):
        load_gltf_rig(tmp_path / "a.glb", mesh="nose")
    with pytest.raises(ValueError, match="animations"):
        read_gltf_weights(tmp_path / "a.glb")
    with pytest.raises(TypeError, match="BlendShapeRig"):
        export_glb(tmp_path / "b.glb", object())
    with pytest.raises(ValueError, match=r"\(F, 3\)"):
        export_glb(tmp_path / "b.glb", rig, np.zeros((4, 2)))
    other = an_animation(small_rig(rng, shapes=2), rng)
    with pytest.raises(ValueError, match="names"):
        export_glb(tmp_path / "b.glb", rig, other)
    with pytest.raises(ValueError, match="fps"):
        export_glb(tmp_path / "b.glb", rig, np.zeros((4, 3)), fps=0)


def edited(path, change, name=None):
    """A copy of the .gltf at ``path`` with ``change(document)`` applied."""
    document = json.loads(path.read_text())
    change(document)
    target = path if name is None else path.with_name(name)
    target.write_text(json.dumps(document))
    return target


def external_buffer(tmp_path, rng, uri, where):
    """head.gltf in tmp_path/model whose buffer is the file ``where`` named by ``uri``."""
    folder = tmp_path / "model"
    folder.mkdir(exist_ok=True)
    path = embedded_gltf(folder, rng)
    buffer = json.loads(path.read_text())["buffers"][0]
    where.write_bytes(base64.b64decode(buffer["uri"].split(",", 1)[1]))
    return edited(path, lambda d: d["buffers"][0].update(uri=uri))


def test_buffer_files_beside_the_model_load_and_files_elsewhere_are_refused(tmp_path, rng):
    inside = external_buffer(tmp_path, rng, "head.bin", tmp_path / "model" / "head.bin")
    assert load_gltf_rig(inside).n_vertices == 4
    for uri in ("../secret.bin", "sub/../../secret.bin", str(tmp_path / "secret.bin")):
        path = external_buffer(tmp_path, rng, uri, tmp_path / "secret.bin")
        with pytest.raises(ValueError, match="outside the model's folder|not absolute paths"):
            load_gltf_rig(path)
    path = external_buffer(tmp_path, rng, "file:///etc/hostname", tmp_path / "secret.bin")
    with pytest.raises(ValueError, match="other schemes"):
        load_gltf_rig(path)
    path = external_buffer(tmp_path, rng, "gone.bin", tmp_path / "secret.bin")
    with pytest.raises(ValueError, match="does not exist beside the model"):
        load_gltf_rig(path)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["accessors"][0].update(count=10**9), r"accessor 0 declares 1000000000 elements"),
    (lambda d: d["accessors"][2].update(count=10**9), r"accessor 2 has 1000000000 elements, expected 4"),
    (lambda d: d["bufferViews"][0].update(byteLength=10**10), r"bufferView 0 spans bytes 0\.\.10000000000"),
    (lambda d: d["accessors"][0].update(byteOffset=10**6), r"accessor 0 declares 4 elements .* at byte 1000000"),
    (lambda d: d["accessors"][1].update(componentType=1234), r"componentType 1234"),
    (lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(POSITION=99), r"accessor 99 does not exist"),
], ids=["count", "target-count", "view-length", "offset", "component", "index"])
def test_accessors_declaring_more_than_the_buffer_holds_are_refused(tmp_path, rng, change, message):
    path = edited(embedded_gltf(tmp_path, rng), change)
    with pytest.raises(ValueError, match=message):
        load_gltf_rig(path)


def test_sparse_accessors_are_checked_against_the_buffer_too(tmp_path, rng):
    path = embedded_gltf(tmp_path, rng, sparse=True)
    with pytest.raises(ValueError, match=r"10000000 sparse values; expected 0\.\.4"):
        load_gltf_rig(edited(path, lambda d: d["accessors"][3]["sparse"].update(count=10**7), "count.gltf"))
    declared = r"accessor 3's sparse values declares 1 elements of 12 bytes .* at byte 1001\d\d"
    with pytest.raises(ValueError, match=declared):
        load_gltf_rig(edited(path, lambda d: d["accessors"][3]["sparse"]["values"].update(byteOffset=10**5),
                             "offset.gltf"))


def test_a_glb_whose_accessor_count_is_absurd_is_refused(tmp_path, rng):
    gltf = pygltflib.GLTF2().load(str(export_glb(tmp_path / "a.glb", small_rig(rng))))
    gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION].count = 10**9
    gltf.save(str(tmp_path / "big.glb"))
    with pytest.raises(ValueError, match="declares 1000000000 elements"):
        load_gltf_rig(tmp_path / "big.glb")


# ------------------------------------------------------------------ sketched rigs
def validate_with_khronos(path):
    """The Khronos glTF validator's report on ``path`` (dict), or None where it is not installed.

    ``SKETCHRIG_GLTF_VALIDATOR`` names a folder holding ``node_modules/gltf-validator``
    (``npm install gltf-validator`` there); node must be on PATH.
    """
    import json
    import os
    import shutil
    import subprocess

    folder = os.environ.get("SKETCHRIG_GLTF_VALIDATOR")
    if not folder or shutil.which("node") is None or not (Path(folder) / "node_modules" / "gltf-validator").is_dir():
        return None
    script = ("const v = require('gltf-validator'); const fs = require('fs');"
              "v.validateBytes(new Uint8Array(fs.readFileSync(process.argv[1])))"
              ".then(r => console.log(JSON.stringify(r.issues)));")
    out = subprocess.run(["node", "-e", script, str(path)], cwd=folder, capture_output=True, text=True,
                         timeout=120, check=True)
    return json.loads(out.stdout)


def test_a_sketch_rig_exports_its_full_strokes_as_morph_targets(tmp_path):
    from test_sketch_rig import grid, plane_deformer

    from sketchrig_nb.rigs.sketch import SketchRig

    rig = SketchRig(*grid(), [plane_deformer(-2.0, 25, name="lift", interpolation="linear")[0],
                              plane_deformer(0.0, 30, name="bend", bend=True, interpolation="rotation")[0]])
    path = export_glb(tmp_path / "sketch.glb", rig)
    back = load_gltf_rig(path)
    assert back.names == rig.names
    for k in range(rig.n_params):
        full = np.eye(rig.n_params)[k]
        np.testing.assert_allclose(back.deform(full), rig.deform(full), atol=1e-5)   # float32 in the file
    extras = pygltflib.GLTF2().load(str(path)).meshes[0].extras["sketchrig"]
    gaps = np.array(extras["linear_gap"])
    assert "linear" in extras["note"] and gaps[0] == 0.0 and gaps[1] > 0.0
    half = np.array([0.0, 0.5])
    assert np.abs(back.deform(half) - rig.deform(half)).max() == pytest.approx(gaps[1], rel=0.3)
    with pytest.raises(ValueError, match="no deformers"):
        export_glb(tmp_path / "empty.glb", SketchRig(*grid()))
    report = validate_with_khronos(path)
    if report is not None:
        assert report["numErrors"] == 0, report["messages"]
