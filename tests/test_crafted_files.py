"""Crafted files for every reader (OBJ, glTF, ICT-FaceKit folder, rig.npz, autosave): a clear error or a faithful load.

Each case runs under a timeout (SIGALRM: a hang fails the test rather than the
run), and nothing is read from outside the folder a file names. Size bombs end
in a sentence in under 2 s and under 1 GiB. Hypothesis throws 500 mutated
inputs at each reader and finds no exception but FileFormatError or InputError.
"""
import base64
import contextlib
import json
import os
import signal
import struct
import time
import tracemalloc
import zipfile
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sketchrig_nb import InputError
from sketchrig_nb.datasets import ict_landmarks, load_ict_facekit, read_obj
from sketchrig_nb.gltf import export_glb, load_gltf_rig, read_gltf_weights
from sketchrig_nb.io import FileFormatError, load_rig, save_rig
from sketchrig_nb.io.reading import MAX_READ_BYTES
from sketchrig_nb.rigs import BlendShapeRig


@contextlib.contextmanager
def within(seconds=10.0):
    """Fail (instead of hanging) when the block runs longer than ``seconds``; main thread only."""
    def expire(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")
    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def refused(call, message, seconds=10.0):
    """``call()`` raises a FileFormatError matching ``message`` within ``seconds``; returns the error text."""
    with within(seconds), pytest.raises(FileFormatError, match=message) as caught:
        call()
    return str(caught.value)


def bounded(call, seconds=2.0, memory=1 << 30):
    """``call()`` refused with a FileFormatError in under ``seconds`` and ``memory`` bytes; (error, s, peak)."""
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with within(10 * seconds), pytest.raises(FileFormatError) as caught:
            call()
        elapsed = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert elapsed < seconds and peak < memory, (elapsed, peak)
    return str(caught.value), elapsed, peak


def small_rig(shapes=2):
    """A 3x3 grid of vertices (8 triangles) with ``shapes`` random shapes."""
    rng = np.random.default_rng(3)
    xs, ys = np.meshgrid(np.arange(3.0), np.arange(3.0))
    vertices = np.c_[xs.ravel(), ys.ravel(), np.zeros(9)]
    faces = [[a, a + 1, a + 3] for a in (0, 1, 3, 4)] + [[a + 1, a + 4, a + 3] for a in (0, 1, 3, 4)]
    deltas = rng.normal(0, 0.2, (shapes, 9, 3))
    return BlendShapeRig(vertices, deltas, np.array(faces), [f"s{k}" for k in range(shapes)])


# ------------------------------------------------------------------ OBJ
def obj_file(tmp_path, content, name="m.obj"):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


@pytest.mark.parametrize("content, message", [
    ("v 1 2 3 4\nv 5 6\n", r"line 2 \(vertex record 2\) must hold 3 numbers .*got 2"),
    ("v 0 0 0\nv nan 0 0\n", r"line 2 .*not finite"),
    ("v 1e999 0 0\n", r"line 1 .*not finite"),
    ("v 0 0 0\nv 1 x 0\n", r"line 2 .*'x', which is not a number"),
    ("v\n", r"must hold 3 numbers"),
    ("# only a comment\nvt 0 0\nf 1 2 3\n", r"no vertex records"),
    ("", r"is empty \(0 bytes\)"),
    (bytes(np.random.default_rng(5).integers(0, 256, 100_000, dtype=np.uint8)), r"is not text"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", r"face corner is 0"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2.5\n", r"'2\.5', which is not a whole number"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", r"faces index vertices 1\.\.4 .* has 3 vertices"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 -2 -1\n", r"faces index vertices"),
], ids=["count", "nan", "overflow", "word", "bare-v", "no-vertices", "empty", "random-bytes", "zero-index",
        "float-index", "missing-vertex", "relative-missing"])
def test_obj_files_that_cannot_be_read_faithfully_are_refused_naming_the_line(tmp_path, content, message):
    text = refused(lambda: read_obj(obj_file(tmp_path, content)), message)
    assert "m.obj" in text


def test_obj_whitespace_tabs_crlf_and_continuations_read_as_spaces(tmp_path):
    plain = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0 1.0\nvt 0 0\nf 1/1 2/1 3/1\nf 2//1 4//1 3//1\n"
    expected = read_obj(obj_file(tmp_path, plain, "plain.obj"))
    variants = [plain.replace("v ", "v\t").replace("f ", "f\t"), plain.replace("\n", "\r\n"),
                plain.replace(" ", " \t "), "  " + plain.replace("\n", "\n  "), plain.replace("f 2//1 ", "f 2//1 \\\n")]
    for k, text in enumerate(variants):
        with within():
            vertices, faces = read_obj(obj_file(tmp_path, text, f"v{k}.obj"))
        np.testing.assert_array_equal(vertices, expected[0])
        np.testing.assert_array_equal(faces, expected[1])


def test_no_reader_blocks_on_a_fifo_or_a_device(tmp_path):
    fifo = tmp_path / "pipe.obj"
    os.mkfifo(fifo)
    refused(lambda: read_obj(fifo), "not a regular file", seconds=5)
    refused(lambda: read_obj("/dev/zero"), "not a regular file", seconds=5)
    glb = tmp_path / "pipe.glb"
    os.mkfifo(glb)
    refused(lambda: load_gltf_rig(glb), "not a regular file", seconds=5)
    folder = tmp_path / "rig"
    save_rig(folder / "rig", small_rig())
    (folder / "rig.npz").unlink()
    os.mkfifo(folder / "rig.npz")
    refused(lambda: load_rig(folder / "rig"), "not a regular file", seconds=5)
    (folder / "rig.json").unlink()
    os.mkfifo(folder / "rig.json")
    refused(lambda: load_rig(folder / "rig"), "not a regular file", seconds=5)


# ------------------------------------------------------------------ ICT-FaceKit folder
def ict_folder(tmp_path, expressions, landmarks=(0, 1)):
    """tmp/a/b/FaceXModel with a 4-vertex neutral and one shape per name; tmp/a/outside_shape.obj exists."""
    model = tmp_path / "a" / "b" / "FaceXModel"
    model.mkdir(parents=True)
    mesh = "".join(f"v {x} 0 0\n" for x in range(4)) + "f 1 2 3\nf 2 4 3\n"
    (model / "generic_neutral_mesh.obj").write_text(mesh)
    (model / "inside.obj").write_text(mesh.replace(" 0 0\n", " 1 0\n"))
    (tmp_path / "a" / "outside_shape.obj").write_text(mesh.replace(" 0 0\n", " 77.5 0\n"))
    (model / "vertex_indices.json").write_text(json.dumps(
        {"expressions": list(expressions), "idx_to_landmark_verts": list(landmarks)}))
    return model


@pytest.mark.parametrize("name", ["../../outside_shape", "../outside", "/etc/hostname", "sub/../../x", ".."])
def test_an_ict_folder_naming_a_file_outside_it_is_refused(tmp_path, name):
    model = ict_folder(tmp_path, ["inside", name])
    for call in (lambda: load_ict_facekit(model), lambda: ict_landmarks(model)):
        text = refused(call, r"vertex_indices\.json: expression 1 .*only files in that folder are read")
        assert "77.5" not in text


def test_an_ict_folder_reads_its_own_files_and_refuses_landmarks_past_its_vertices(tmp_path):
    with within():
        rig = load_ict_facekit(ict_folder(tmp_path / "good", ["inside"]))
    np.testing.assert_allclose(rig.deltas[0], [[0, 1, 0]] * 4)
    assert rig.landmarks.tolist() == [0, 1]
    for landmarks, message in (([0, 1_000_000], r"ids in 0\.\.1000000, expected ids of the 4 vertices"),
                               ([-1], r"ids in -1\.\.-1"), ([0.5], r"whole numbers"), (["a"], r"whole numbers")):
        model = ict_folder(tmp_path / str(landmarks), ["inside"], landmarks)
        for read in (load_ict_facekit, ict_landmarks):
            refused(lambda read=read, model=model: read(model), message)


# ------------------------------------------------------------------ glTF
def gltf_document(targets=1, shared=False, vertices=4, animation=None):
    """A .gltf document (dict) with one mesh of ``targets`` morph targets, its buffer as a data: URI.

    ``shared``: every target uses accessor 2. ``animation``: (interpolation, values per key) of a
    weights channel with 3 keys.
    """
    positions = np.zeros((vertices, 3), np.float32)
    positions[:, 0] = np.arange(vertices)
    positions[1::2, 1] = 1
    indices = np.array([0, 1, 2, 1, 3, 2], np.uint16)
    deltas = [np.full((vertices, 3), k + 1, np.float32) for k in range(1 if shared else targets)]
    chunks = [positions.tobytes(), indices.tobytes() + b"\0\0", *[d.tobytes() for d in deltas]]
    accessors = [{"bufferView": 0, "componentType": 5126, "count": vertices, "type": "VEC3"},
                 {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}]
    accessors += [{"bufferView": 2 + k, "componentType": 5126, "count": vertices, "type": "VEC3"}
                  for k in range(len(deltas))]
    if animation is not None:
        interpolation, per_key = animation
        values = np.linspace(0, 1, 3 * per_key, dtype=np.float32)
        chunks += [np.array([0, 0.5, 1], np.float32).tobytes(), values.tobytes()]
        accessors += [{"bufferView": len(chunks) - 2, "componentType": 5126, "count": 3, "type": "SCALAR"},
                      {"bufferView": len(chunks) - 1, "componentType": 5126, "count": 3 * per_key, "type": "SCALAR"}]
    offsets = np.cumsum([0] + [len(c) for c in chunks])
    data = b"".join(chunks)
    document = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": [0, 0, 1]}],
        "meshes": [{"name": "head", "extras": {"targetNames": [f"t{k}" for k in range(targets)]},
                    "primitives": [{"attributes": {"POSITION": 0}, "indices": 1,
                                    "targets": [{"POSITION": 2 if shared else 2 + k} for k in range(targets)]}]}],
        "accessors": accessors,
        "bufferViews": [{"buffer": 0, "byteOffset": int(offsets[k]), "byteLength": len(c)}
                        for k, c in enumerate(chunks)],
        "buffers": [{"byteLength": len(data),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}],
    }
    if animation is not None:
        document["animations"] = [{"samplers": [{"input": len(accessors) - 2, "output": len(accessors) - 1,
                                                 "interpolation": interpolation}],
                                   "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}]
    return document


def gltf_file(tmp_path, document, name="head.gltf"):
    path = tmp_path / name
    path.write_text(json.dumps(document))
    return path


def changed(change, **kwargs):
    document = gltf_document(**kwargs)
    change(document)
    return document


def test_a_plain_gltf_loads_faithfully(tmp_path):
    with within():
        rig = load_gltf_rig(gltf_file(tmp_path, gltf_document(targets=2)))
    assert rig.names == ("t0", "t1") and rig.faces.tolist() == [[0, 1, 2], [1, 3, 2]]
    np.testing.assert_allclose(rig.rest_vertices[3], [3, 1, 1])
    np.testing.assert_allclose(rig.deltas[1], 2)


@pytest.mark.parametrize("change, message", [
    (lambda d: d["nodes"][0].update(children=[0]), r"node 0 is its own ancestor: the node hierarchy has a cycle"),
    (lambda d: d["nodes"].extend([{"children": [2]}, {"children": [1]}]), r"node \d is its own ancestor"),
    (lambda d: d["nodes"][0].update(children=[7]), r"node 0's child is 7, but the file has 1"),
    (lambda d: d["nodes"].extend([{"children": [0]}, {"children": [0]}]), r"node 0 is a child of both node 1 and 2"),
    (lambda d: d["nodes"][0].update(translation=[0, "a", 0]), r"node 0's translation must be 3 finite numbers"),
    (lambda d: d["meshes"][0]["primitives"][0].update(indices=1.0), r"integer index into accessors, got float"),
    (lambda d: d["accessors"][1].update(componentType=5126, count=3), r"indices \(accessor 1\) have componentType 5126"
                                                                       r" and type SCALAR; expected unsigned integer"),
    (lambda d: d["meshes"][0]["primitives"][0]["targets"][0].update(POSITION=2.7), r"integer index .*got float 2\.7"),
    (lambda d: d["accessors"][0].update(count=4.0), r"accessor 0 has count 4\.0"),
    (lambda d: d["bufferViews"][0].update(buffer=True), r"bufferView 0's buffer must be an integer index, got bool"),
    (lambda d: d["buffers"][0].update(byteLength=10**6), r"truncated or damaged: buffer 0 declares 1000000"),
    (lambda d: d["bufferViews"][2].update(byteOffset=10**6), r"the file is truncated or damaged: bufferView 2 spans"),
    (lambda d: d["buffers"][0].update(uri="data:application/octet-stream;base64,@@@"), r"not valid base64"),
    (lambda d: d.update(asset={"version": "1.0"}), r"only glTF 2\.0"),
], ids=["own-child", "two-node-cycle", "missing-child", "two-parents", "bad-translation", "float-index-field",
        "float-indices", "float-target", "float-count", "bool-index", "short-buffer", "view-past-buffer", "base64",
        "version"])
def test_gltf_fields_that_cannot_be_read_faithfully_are_refused(tmp_path, change, message):
    refused(lambda: load_gltf_rig(gltf_file(tmp_path, changed(change))), message, seconds=5)


def test_damaged_glb_bytes_say_the_file_is_truncated_or_damaged(tmp_path):
    data = export_glb(tmp_path / "face.glb", small_rig(3), np.zeros((4, 3))).read_bytes()
    for cut in (len(data) - 100, len(data) // 2, 30, 13):
        (tmp_path / "cut.glb").write_bytes(data[:cut])
        refused(lambda: load_gltf_rig(tmp_path / "cut.glb"), "the file is truncated or damaged", seconds=5)
    header_length = struct.unpack_from("<I", data, 12)[0]
    binary = 12 + 8 + header_length + 8                        # the BIN chunk's first byte: the positions
    flipped = bytearray(data)
    flipped[binary:binary + 4] = b"\xff\xff\xff\x7f"            # a NaN where a coordinate was
    (tmp_path / "flipped.glb").write_bytes(bytes(flipped))
    refused(lambda: load_gltf_rig(tmp_path / "flipped.glb"), r"truncated or damaged: accessor 0 holds 1 NaN", seconds=5)
    flipped = bytearray(data)
    flipped[12:16] = struct.pack("<I", header_length + 4000)   # a JSON chunk longer than the file
    (tmp_path / "chunk.glb").write_bytes(bytes(flipped))
    refused(lambda: load_gltf_rig(tmp_path / "chunk.glb"), r"truncated or damaged: chunk 0 declares", seconds=5)


@pytest.mark.parametrize("interpolation, per_key, message", [
    ("CUBICSPLINE", 1, r"output holds 3 SCALAR values; expected 6 SCALARs for each of its 3 keys \(2 morph targets, "
                       r"CUBICSPLINE\)"),
    ("LINEAR", 3, r"expected 2 SCALARs for each of its 3 keys"),
    ("BEZIER", 2, r"interpolation is 'BEZIER'"),
])
def test_weights_samplers_of_the_wrong_shape_are_refused(tmp_path, interpolation, per_key, message):
    path = gltf_file(tmp_path, gltf_document(targets=2, animation=(interpolation, per_key)))
    refused(lambda: read_gltf_weights(path), message)


def test_weights_samplers_of_the_right_shape_read(tmp_path):
    for interpolation, per_key in (("LINEAR", 2), ("CUBICSPLINE", 6)):
        path = gltf_file(tmp_path, gltf_document(targets=2, animation=(interpolation, per_key)))
        with within():
            times, weights = read_gltf_weights(path)
        assert times.tolist() == [0, 0.5, 1] and weights.shape == (3, 2)
    values = np.linspace(0, 1, 18, dtype=np.float32).reshape(3, 3, 2)
    np.testing.assert_allclose(weights, values[:, 1])            # the values between the tangents


def test_gltf_buffers_outside_the_folder_are_never_read(tmp_path):
    model = tmp_path / "model"
    model.mkdir()
    document = gltf_document()
    data = base64.b64decode(document["buffers"][0]["uri"].split(",", 1)[1])
    (tmp_path / "x.bin").write_bytes(data)
    (model / "x.bin").write_bytes(data)
    outside = ["../x.bin", str(tmp_path / "x.bin"), "sub/../../x.bin", "%2E%2E/x.bin", "file:///etc/hostname",
               "//host/share/x.bin"]
    for uri in outside:
        document["buffers"][0]["uri"] = uri
        refused(lambda: load_gltf_rig(gltf_file(model, document)), r"outside the model's folder|not absolute paths")
    document["buffers"][0]["uri"] = "x.bin"
    with within():
        assert load_gltf_rig(gltf_file(model, document)).n_vertices == 4


def test_a_gltf_whose_morph_targets_share_one_accessor_is_refused_before_allocating(tmp_path):
    path = gltf_file(tmp_path, gltf_document(targets=20_000, shared=True, vertices=25_300))
    text, elapsed, peak = bounded(lambda: load_gltf_rig(path))
    assert "asks for 11.3 GiB (20000 morph targets of 25300 vertices" in text and "MAX_READ_BYTES" in text
    print(f"\nshared-accessor glTF of {path.stat().st_size / 2**20:.2f} MiB: refused in {elapsed:.3f} s, "
          f"peak {peak / 2**20:.1f} MiB traced")
    few = gltf_file(tmp_path, gltf_document(targets=3, shared=True), "few.gltf")
    with within():
        rig = load_gltf_rig(few)                                  # a shared accessor within the budget reads
    np.testing.assert_allclose(rig.deltas, 1)


# ------------------------------------------------------------------ rig.npz
def zip_member(name: str, header: bytes, chunk: int, chunks: int) -> tuple:
    """(local header + data, central record) of a deflated member: ``header`` then ``chunks`` x ``chunk`` zeros.

    The deflate stream repeats one compressed chunk (after a full flush the
    compressor's output repeats), so 3 GiB take a few MiB without ever being
    in memory; the CRC is left 0 (the reader must refuse before it reads far
    enough to check it).
    """
    first = zlib.compressobj(9, zlib.DEFLATED, -15)
    start = first.compress(header) + first.flush(zlib.Z_FULL_FLUSH)
    zeros = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = zeros.compress(bytes(chunk)) + zeros.flush(zlib.Z_FULL_FLUSH)
    data = start + block * chunks + b"\x03\x00"
    size = len(header) + chunk * chunks
    fields = struct.pack("<HHHHHIIIHH", 20, 0, 8, 0, 0x21, 0, len(data), size, len(name), 0)
    local = b"PK\x03\x04" + fields + name.encode() + data
    central = b"PK\x01\x02" + struct.pack("<H", 20) + fields + struct.pack("<HHHII", 0, 0, 0, 0, 0) + name.encode()
    return local, central


def npz_bomb(path, members=("deltas", "neutral"), gib_each=3):
    """An .npz whose members each declare ``gib_each`` GiB of float64, compressed at ~1011:1 (within 1032:1)."""
    chunk = 1 << 20
    count = gib_each * (1 << 30) // 8
    header = np.lib.format.header_data_from_array_1_0(np.zeros(0))
    header["shape"] = (count,)
    stream = __import__("io").BytesIO()
    np.lib.format.write_array_header_1_0(stream, header)
    out, directory = b"", b""
    for name in members:
        local, central = zip_member(f"{name}.npy", stream.getvalue(), chunk, gib_each * 1024)
        directory += central[:42] + struct.pack("<I", len(out)) + central[46:]
        out += local
    end = struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, len(members), len(members), len(directory), len(out), 0)
    path.write_bytes(out + directory + end)
    return path


def test_a_rig_npz_within_the_deflate_ratio_asking_for_gigabytes_is_refused_before_decompressing(tmp_path):
    json_path = save_rig(tmp_path / "rig", small_rig())
    npz = npz_bomb(tmp_path / "rig.npz")
    meta = json.loads(json_path.read_text())
    meta["npz_sha256"] = __import__("hashlib").sha256(npz.read_bytes()).hexdigest()   # as an attacker would
    json_path.write_text(json.dumps(meta))
    with zipfile.ZipFile(npz) as archive:                      # the bomb is a well-formed archive
        assert sum(info.file_size for info in archive.infolist()) > 6 * 2**30
    text, elapsed, peak = bounded(lambda: load_rig(tmp_path / "rig"))
    assert "asks for 6 GiB (2 arrays decompressed from" in text
    print(f"\nnpz bomb of {npz.stat().st_size / 2**20:.2f} MiB asking for 6 GiB: refused in {elapsed:.3f} s, "
          f"peak {peak / 2**20:.1f} MiB traced")


def test_the_budget_is_a_stated_module_constant():
    assert MAX_READ_BYTES == 1 << 30


# ------------------------------------------------------------------ autosave sessions
@pytest.fixture(scope="module")
def autosave(tmp_path_factory):
    """A posing autosave folder of a small rig, and its session.json as written."""
    from sketchrig_nb.widgets import PosingTool
    folder = tmp_path_factory.mktemp("autosave")
    tool = PosingTool(small_rig(), width=200, height=150, autosave=folder, live=False)
    tool.save(folder)
    return folder, json.loads((folder / "session.json").read_text())


def with_session(folder, session):
    (folder / "session.json").write_text(json.dumps(session))
    return folder


@pytest.mark.parametrize("change, message", [
    (lambda s: s.update(pose=["a", 0]), r"'pose' must be a list of 2 finite numbers"),
    (lambda s: s.update(pose=[0.0]), r"'pose' must be a list of 2 finite numbers"),
    (lambda s: s.update(history=[[0, 0]] * 200_000), r"'history' must be a list of 1\.\.10000 poses"),
    (lambda s: s.update(history=[[0, 0], [0]]), r"'history\[1\]' must be a list of 2"),
    (lambda s: s.update(history=[[0, [1]]]), r"'history\[0\]' must be a list of 2"),
    (lambda s: s.update(position=5), r"'position' must be a whole number in 0\.\.0"),
    (lambda s: s.update(position=True), r"'position' must be a whole number"),
    (lambda s: s.update(camera={**s["camera"], "format": 1}), r"'camera' must be a camera"),
    (lambda s: s.update(camera={**s["camera"], "fov": "wide"}), r"'camera' does not hold a valid camera"),
    (lambda s: s.update(camera={**s["camera"], "width": 10**9}), r"'camera.width' must be a size in 1\.\.16384"),
    (lambda s: s.update(counts={"reference": "a"}), r"'reference' must be a whole number"),
    (lambda s: s.update(target_points=[[0, 0, 0], [1, 1]]), r"'target_points' must be a list of at most"),
    (lambda s: s.update(target_stroke=[[0, 0]] * 100_001), r"'target_stroke' must be a list of at most 100000"),
    (lambda s: s.update(names=["other", "names"]), r"'names' must be the 2 shape names of the rig"),
    (lambda s: s.update(mode="draw"), r"'mode' must be one of"),
    (lambda s: s.update(format=2), r"'format' must be 1"),
    (lambda s: s.update(energy=[1]), r"'energy' must be a finite number"),
    (lambda s: s.update(parts={"rig.json": 5}), r"'parts' must be an object of file name -> sha256"),
], ids=["string-pose", "short-pose", "huge-history", "ragged-history", "nested-history", "position", "bool-position",
        "camera-key", "camera-fov", "camera-width", "counts", "ragged-points", "long-stroke", "names", "mode",
        "format", "energy", "parts"])
def test_autosave_sessions_edited_by_someone_else_are_refused_naming_the_field(autosave, change, message):
    from sketchrig_nb.widgets import PosingTool
    folder, session = autosave
    session = json.loads(json.dumps(session))
    change(session)
    refused(lambda: PosingTool.from_autosave(with_session(folder, session)), message)


def test_an_untouched_autosave_restores(autosave):
    from sketchrig_nb.widgets import PosingTool
    folder, session = autosave
    with within(30):
        tool = PosingTool.from_autosave(with_session(folder, session), width=200, height=150)
    assert tool.message == "Restored from autosave." and tool.pose == pytest.approx(session["pose"])


# ------------------------------------------------------------------ hypothesis: no raw exception
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=8)
FAST = settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def json_paths(value, prefix=()):
    """Every path (tuple of keys and indices) into a JSON value, the value's own () first."""
    yield prefix
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
    for key, inner in items:
        if not (prefix[-1:] == ("uri",)):
            yield from json_paths(inner, prefix + (key,))


def mutated(document, data):
    """``document`` with 1-3 of its fields replaced by arbitrary JSON or removed."""
    document = json.loads(json.dumps(document))
    for _ in range(data.draw(st.integers(1, 3))):
        paths = [p for p in json_paths(document) if p]
        path = data.draw(st.sampled_from(paths))
        parent = document
        for key in path[:-1]:
            parent = parent[key]
        if isinstance(parent, dict) and data.draw(st.booleans()):
            del parent[path[-1]]
        else:
            parent[path[-1]] = data.draw(JSON_VALUES)
    return document


OBJ_LINES = st.one_of(
    st.builds(lambda xs: "v " + " ".join(xs), st.lists(st.sampled_from(["0", "1.5", "-2e3", "nan", "inf", "1e999", "x",
                                                                         "1-2", ""]), max_size=7)),
    st.builds(lambda ids: "f " + " ".join(ids), st.lists(st.sampled_from(["1", "2", "3", "-1", "0", "9", "1/1",
                                                                          "2//3", "1.5", "a"]), max_size=6)),
    st.sampled_from(["vt 0 0", "vn 0 0 1", "# c", "g x", "s off", "", "v", "f", "\\"]),
    st.text(max_size=12))


@FAST
@given(st.lists(OBJ_LINES, max_size=12), st.sampled_from(["\n", "\r\n"]), st.sampled_from([" ", "\t", " \t"]))
def test_hypothesis_obj_text_gives_a_mesh_or_a_file_format_error(tmp_path, lines, newline, space):
    path = tmp_path / "h.obj"
    path.write_bytes(newline.join(lines).replace(" ", space).encode("utf-8", "surrogatepass"))
    try:
        vertices, faces = read_obj(path)
    except FileFormatError:
        return
    assert np.isfinite(vertices).all() and vertices.shape[1] == 3 and len(vertices)
    assert faces.size == 0 or (faces.min() >= 0 and faces.max() < len(vertices))


@FAST
@given(st.data())
def test_hypothesis_gltf_json_fields_give_a_rig_or_a_file_format_error(tmp_path, data):
    document = mutated(gltf_document(targets=2, animation=("LINEAR", 2)), data)
    path = tmp_path / "h.gltf"
    path.write_text(json.dumps(document))
    for read in (load_gltf_rig, read_gltf_weights):
        try:
            with within(5):
                read(path)
        except InputError:
            pass


@pytest.fixture(scope="module")
def articulation_autosave(tmp_path_factory):
    from sketchrig_nb.widgets import ArticulationTool
    folder = tmp_path_factory.mktemp("articulation")
    tool = ArticulationTool(small_rig(), width=200, height=150, autosave=folder)
    tool.save(folder)
    return folder, json.loads((folder / "session.json").read_text())


@FAST
@given(st.data())
def test_hypothesis_session_json_gives_a_session_or_a_file_format_error(autosave, articulation_autosave, data):
    from sketchrig_nb.widgets import ArticulationTool, PosingTool
    tool, (folder, session) = data.draw(st.sampled_from([(PosingTool, autosave),
                                                         (ArticulationTool, articulation_autosave)]))
    with_session(folder, mutated(session, data))
    try:
        with within(5):
            tool._read_autosave(folder)
    except InputError:
        pass
