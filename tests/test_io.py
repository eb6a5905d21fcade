"""Our files: JSON + npz, exact round trips, no pickle."""
import json

import numpy as np
import pytest

from sketchrig_nb.io import load_curves, load_rig, save_curves, save_rig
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
