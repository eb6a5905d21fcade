"""Our files: JSON + npz, exact round trips, no pickle."""
import hashlib
import io as _bytes_io
import json
import os
import shutil
import zipfile

import numpy as np
import pytest

from sketchrig_nb.io import (
    FileFormatError,
    atomic_write,
    load_bundle,
    load_curves,
    load_rig,
    save_bundle,
    save_curves,
    save_rig,
)
from sketchrig_nb.rigs import BlendShapeRig
from sketchrig_nb.surface import SurfaceCurve


def small_rig(seed=0):
    rng = np.random.default_rng(seed)
    return BlendShapeRig(rng.normal(size=(6, 3)), rng.normal(size=(2, 6, 3)), [[0, 1, 2], [3, 4, 5]],
                         ["jawOpen", "smile"], [[0, 1], [-1, 2]])


def test_rig_round_trip_is_exact(tmp_path):
    rig = small_rig()
    path = save_rig(tmp_path / "face", rig)
    assert path.suffix == ".json" and (tmp_path / "face.npz").exists()
    meta = json.loads(path.read_text())
    assert meta["format"] == 2 and meta["kind"] == "blendshape"
    back = load_rig(tmp_path / "face.json")
    assert back.names == rig.names
    for name in ("rest_vertices", "deltas", "faces", "bounds"):
        np.testing.assert_array_equal(getattr(back, name), getattr(rig, name))
    x = np.array([0.3, -0.7])
    np.testing.assert_array_equal(back.deform(x), rig.deform(x))


def test_curves_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(1)
    bary = rng.uniform(size=(5, 3))
    bary /= bary.sum(axis=1, keepdims=True)
    curve = SurfaceCurve(rng.integers(0, 6, size=(5, 3)), bary, np.arange(5), rng.uniform(size=(9, 2)))
    save_curves(tmp_path / "curves", {"upper lip": curve})
    back = load_curves(tmp_path / "curves")["upper lip"]
    np.testing.assert_array_equal(back.corners, curve.corners)
    np.testing.assert_array_equal(back.barycentric, curve.barycentric)
    np.testing.assert_array_equal(back.stroke, curve.stroke)


def test_missing_and_wrong_files_are_reported(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_rig(tmp_path / "nothing")
    save_curves(tmp_path / "c", [])
    with pytest.raises(ValueError, match="expected a 'rig'"):
        load_rig(tmp_path / "c")


def test_a_failed_save_leaves_the_previous_file(tmp_path):
    rig = small_rig()
    save_rig(tmp_path / "face", rig)
    before = (tmp_path / "face.json").read_bytes()

    class Broken:
        file_kind = "blendshape"

        def to_state(self):
            return {"names": ["a"]}, {"bad": np.array([object()], dtype=object)}

    with pytest.raises(TypeError, match="pickle"):
        save_rig(tmp_path / "face", Broken())
    assert (tmp_path / "face.json").read_bytes() == before
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


# ------------------------------------------------------------------ the pair protocol and bad files
def rehash(stem):
    """Make stem.json name the sha256 of the stem.npz now beside it (a self-consistent pair)."""
    json_path, npz_path = stem.with_suffix(".json"), stem.with_suffix(".npz")
    meta = json.loads(json_path.read_text())
    meta["npz_sha256"] = hashlib.sha256(npz_path.read_bytes()).hexdigest()
    json_path.write_text(json.dumps(meta))


def write_npz(path, members):
    """An .npz of raw members: name -> bytes (npy header + data), stored uncompressed."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def npy_bytes(array):
    stream = _bytes_io.BytesIO()
    np.lib.format.write_array(stream, np.asarray(array), allow_pickle=False)
    return stream.getvalue()


def hidden(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_json_records_the_npz_hash_and_no_debris_is_left(tmp_path):
    path = save_rig(tmp_path / "face", small_rig())
    meta = json.loads(path.read_text())
    assert meta["npz_sha256"] == hashlib.sha256((tmp_path / "face.npz").read_bytes()).hexdigest()
    assert hidden(tmp_path) == []


def test_a_mismatched_pair_is_refused(tmp_path):
    save_rig(tmp_path / "face", small_rig(0))
    old_npz = (tmp_path / "face.npz").read_bytes()
    save_rig(tmp_path / "face", small_rig(1))
    (tmp_path / "face.npz").write_bytes(old_npz)           # the new JSON beside the old arrays
    with pytest.raises(FileFormatError, match=r"face\.npz does not belong to .*face\.json.*mixed"):
        load_rig(tmp_path / "face")


def test_a_save_killed_after_its_commit_loads_as_the_new_save_and_is_finished_by_the_next(tmp_path, monkeypatch):
    old, new = small_rig(0), small_rig(1)
    save_rig(tmp_path / "new", new)
    save_rig(tmp_path / "face", old)
    # The state a kill between step 2 (JSON replaced) and step 3 (arrays renamed) leaves.
    shutil.copy(tmp_path / "new.json", tmp_path / "face.json")
    shutil.copy(tmp_path / "new.npz", tmp_path / ".face.npz.staged")
    np.testing.assert_array_equal(load_rig(tmp_path / "face").deltas, new.deltas)
    # The next save first finishes that one (rolls the staged arrays forward): even if it
    # then fails, the pair on disk is the committed save, now without the staged file.
    def broken_savez(stream, **arrays):
        raise OSError("disk full")
    monkeypatch.setattr(np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        save_rig(tmp_path / "face", small_rig(2))
    monkeypatch.undo()
    assert hidden(tmp_path) == []
    assert (tmp_path / "face.npz").read_bytes() == (tmp_path / "new.npz").read_bytes()
    np.testing.assert_array_equal(load_rig(tmp_path / "face").deltas, new.deltas)
    save_rig(tmp_path / "face", small_rig(2))
    np.testing.assert_array_equal(load_rig(tmp_path / "face").deltas, small_rig(2).deltas)


def test_a_save_killed_before_its_commit_loads_as_the_old_save(tmp_path):
    old, new = small_rig(0), small_rig(1)
    save_rig(tmp_path / "new", new)
    save_rig(tmp_path / "face", old)
    shutil.copy(tmp_path / "new.npz", tmp_path / ".face.npz.staged")          # step 1 done, no commit
    (tmp_path / ".face.json.0123abcd.tmp").write_bytes(b'{"form')             # a JSON temporary, half written
    np.testing.assert_array_equal(load_rig(tmp_path / "face").deltas, old.deltas)
    save_rig(tmp_path / "face", new)
    np.testing.assert_array_equal(load_rig(tmp_path / "face").deltas, new.deltas)
    assert hidden(tmp_path) == []


def test_stale_temporaries_of_that_path_are_removed_by_its_next_save(tmp_path):
    for name in (".face.npz.a1b2c3.tmp", ".face.json.d4e5f6.tmp", ".face.npz.tmp123.tmp", ".face.glb.x.tmp"):
        (tmp_path / name).write_bytes(b"x" * 100)
    (tmp_path / ".other.npz.a1b2c3.tmp").write_bytes(b"not ours to remove")
    save_rig(tmp_path / "face", small_rig())
    assert hidden(tmp_path) == [".face.glb.x.tmp", ".other.npz.a1b2c3.tmp"]
    atomic_write(tmp_path / "face.glb", lambda stream: stream.write(b"glTF"))
    assert hidden(tmp_path) == [".other.npz.a1b2c3.tmp"]


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o027, 0o640)])
def test_files_get_the_mode_the_umask_gives(tmp_path, umask, mode):
    previous = os.umask(umask)
    try:
        save_rig(tmp_path / "face", small_rig())
        atomic_write(tmp_path / "notes.txt", lambda stream: stream.write(b"hi"))
    finally:
        os.umask(previous)
    for name in ("face.json", "face.npz", "notes.txt"):
        assert (tmp_path / name).stat().st_mode & 0o777 == mode, name


def test_format_1_files_without_a_hash_still_load(tmp_path):
    rig = small_rig()
    save_rig(tmp_path / "face", rig)
    meta = json.loads((tmp_path / "face.json").read_text())
    del meta["npz_sha256"]
    meta["format"] = 1
    (tmp_path / "face.json").write_text(json.dumps(meta))
    np.testing.assert_array_equal(load_rig(tmp_path / "face").deltas, rig.deltas)
    meta["format"] = 3
    (tmp_path / "face.json").write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match="format 3; this version reads formats"):
        load_rig(tmp_path / "face")


@pytest.mark.parametrize("damage, message", [
    (lambda data: data[: len(data) // 2], r"face\.npz is not a readable \.npz archive"),
    (lambda data: b"", r"face\.npz is empty"),
    (lambda data: b"PK\x03\x04" + b"\0" * 40, r"face\.npz is not a readable \.npz archive"),
], ids=["truncated", "empty", "garbage"])
def test_a_corrupt_npz_is_reported_naming_the_file(tmp_path, damage, message):
    save_rig(tmp_path / "face", small_rig())
    npz = tmp_path / "face.npz"
    npz.write_bytes(damage(npz.read_bytes()))
    with pytest.raises(FileFormatError, match=message):                 # its hash no longer matches either
        load_rig(tmp_path / "face")
    rehash(tmp_path / "face")                                           # consistent but corrupt
    with pytest.raises(FileFormatError, match=message):
        load_rig(tmp_path / "face")


@pytest.mark.parametrize("text, message", [
    ("[1, 2, 3]", r"face\.json must hold a JSON object \{\.\.\.\}, got a list"),
    ('{"format": 2, "kin', r"face\.json is not valid JSON .*truncated"),
    ("", r"face\.json is not valid JSON"),
    ("[" * 100_000 + "]" * 100_000, r"face\.json nests JSON too deeply"),
    ('{"format": 2, "kind": "curves", "arrays": []}', r"lacks the sha256"),
], ids=["list", "truncated", "empty", "deep", "no-hash"])
def test_a_corrupt_json_is_reported_naming_the_file(tmp_path, text, message):
    save_curves(tmp_path / "face", [])
    (tmp_path / "face.json").write_text(text)
    with pytest.raises(FileFormatError, match=message):
        load_curves(tmp_path / "face")
    (tmp_path / "face.json").write_bytes(b"\xff\xfe")
    with pytest.raises(FileFormatError, match="not UTF-8"):
        load_curves(tmp_path / "face")


def test_missing_entries_and_wrong_arrays_are_reported_naming_the_file(tmp_path):
    save_curves(tmp_path / "curves", [])
    meta = json.loads((tmp_path / "curves.json").read_text())
    del meta["names"]
    (tmp_path / "curves.json").write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match=r"curves\.json does not hold a valid set of curves.*'names'"):
        load_curves(tmp_path / "curves")
    save_rig(tmp_path / "face", small_rig())
    meta = json.loads((tmp_path / "face.json").read_text())
    del meta["names"]
    (tmp_path / "face.json").write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match=r"face\.json does not hold a valid blendshape rig.*'names'"):
        load_rig(tmp_path / "face")
    # Arrays of the wrong shape, and of a kind our files never hold.
    rig = small_rig()
    _, arrays = rig.to_state()
    for name, bad, message in [("deltas", np.zeros((2, 5, 3)), r"deltas must be \(d, 6, 3\)"),
                               ("faces", np.array([["a", "b", "c"]]), r"dtype <U1; our files hold only numbers")]:
        save_rig(tmp_path / "face", rig)
        with zipfile.ZipFile(tmp_path / "face.npz", "w") as archive:
            for key, value in {**arrays, name: bad}.items():
                archive.writestr(f"{key}.npy", npy_bytes(value))
        rehash(tmp_path / "face")
        with pytest.raises(FileFormatError, match=rf"face\.(json|npz).*{message}"):
            load_rig(tmp_path / "face")


def test_an_array_header_declaring_absurd_sizes_is_refused_before_allocating(tmp_path):
    save_bundle(tmp_path / "big", "animation", {}, {"x": np.zeros(3)})
    header = _bytes_io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (29, 10**9, 3)})
    write_npz(tmp_path / "big.npz", {"x.npy": header.getvalue() + b"\0" * 64})
    rehash(tmp_path / "big")
    with pytest.raises(FileFormatError, match=r"big\.npz member 'x\.npy' declares shape \(29, 1000000000, 3\)"):
        load_bundle(tmp_path / "big", "animation")


def test_arrays_that_need_pickle_or_are_not_numbers_are_not_saved(tmp_path):
    with pytest.raises(TypeError, match="must hold numbers or booleans, got dtype <U"):
        save_bundle(tmp_path / "s", "animation", {}, {"names": np.array(["a", "b"])})
    assert list(tmp_path.iterdir()) == []


def test_an_animation_missing_an_entry_is_reported_naming_the_file(tmp_path):
    from sketchrig_nb.animation import Animation

    Animation(np.zeros((3, 2)), np.zeros(3), np.zeros(3), np.zeros(3), ["a", "b"], 25.0).save(tmp_path / "anim")
    meta = json.loads((tmp_path / "anim.json").read_text())
    del meta["fps"]
    (tmp_path / "anim.json").write_text(json.dumps(meta))
    with pytest.raises(FileFormatError, match=r"anim\.json does not hold a valid animation.*'fps'"):
        Animation.load(tmp_path / "anim")
