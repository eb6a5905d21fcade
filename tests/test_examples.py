"""The shipped example files (datasets/examples/): the curves file's format, and `sketchrig animate --curves` on it."""
import json

import numpy as np
import pytest

from sketchrig_nb import cli, datasets
from sketchrig_nb.camera import Camera
from sketchrig_nb.datasets.examples import example_path
from sketchrig_nb.video import FEATURE_NAMES, Animation

CURVES = example_path("grid_bbaf2n_curves.json")
CAMERA = example_path("demo_camera.json")


def test_the_example_curves_file_has_the_documented_format():
    curves = json.loads(CURVES.read_text())
    assert set(curves) <= set(FEATURE_NAMES) and len(curves) == 8
    for name, entry in curves.items():
        video, mesh = np.array(entry["video"]), np.array(entry["mesh"])
        assert set(entry) == {"video", "mesh"}
        assert video.shape == mesh.shape and video.shape[1] == 2 and len(video) >= 4, name
        assert np.all((video >= 0) & (video <= [360, 288])), name       # GRID's frame
        assert np.all((mesh >= 0) & (mesh <= [640, 480])), name         # the demo camera's view
        assert video[0, 0] < video[-1, 0] and mesh[0, 0] < mesh[-1, 0]  # image-left to image-right


def test_the_example_camera_is_the_demo_camera():
    assert Camera.from_dict(json.loads(CAMERA.read_text())) == datasets.demo_camera(640, 480)


def test_example_path_takes_file_names_only():
    with pytest.raises(ValueError, match="file name"):
        example_path("../curves.py")


@pytest.mark.data
def test_animate_with_the_example_curves_on_the_demo_rig(tmp_path, capsys):
    grid = datasets.grid_path()
    if grid is None or not (grid / "bbaf2n.mpg").exists():
        pytest.skip("SKETCHRIG_DATA does not point at a folder holding grid/bbaf2n.mpg")
    assert cli.main(["export-demo-rig", str(tmp_path / "demo")]) == 0
    code = cli.main(["animate", str(grid / "bbaf2n.mpg"), "--rig", str(tmp_path / "demo" / "rig.json"),
                     "--curves", str(CURVES), "--camera", str(CAMERA), "--max-frames", "8",
                     "--out", str(tmp_path / "anim")])
    assert code == 0, capsys.readouterr().err
    animation = Animation.load(tmp_path / "anim")
    assert animation.n_frames == 8 and not animation.failed.any()
    assert np.nanmean(animation.pixel_error) < 2.0
    assert (tmp_path / "anim.csv").is_file() and (tmp_path / "anim.glb").is_file()
