"""Issue 26: every ``sketchrig`` subcommand refuses wrong invocations with exit status 2 and one sentence.

Each case is one command line a person might type by mistake (or a file of
the wrong kind): strings where numbers go, ragged lists, missing files,
folders for files, bad numbers, places that cannot be written. They run in
this process through ``cli.main(argv)`` (fast); a few also run as the real
command in a subprocess. None may print a traceback or write an output.
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sketchrig_nb import cli, datasets

# ----------------------------------------------------------------------------- files the cases use


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A demo rig with its strokes and camera, a short clip, good curves, and files of the wrong kinds."""
    folder = tmp_path_factory.mktemp("cli_errors")
    assert cli.main(["export-demo-rig", str(folder / "demo")]) == 0
    clip = folder / "clip.avi"
    _write_clip(clip)
    camera = datasets.demo_camera()
    lip = datasets.demo_face().rest_vertices[datasets.demo_face_features()["lower_lip"]]
    good = {"lip": {"video": (camera.with_size(160, 120).project(lip)[0]).tolist(),
                    "mesh": camera.project(lip)[0].tolist()}}
    texts = {
        "curves.json": json.dumps(good),
        "curves_strings.json": json.dumps({"lip": {"video": [["a", "b"], ["c", "d"]], "mesh": good["lip"]["mesh"]}}),
        "curves_ragged.json": json.dumps({"lip": {"video": [[1, 2], [3]], "mesh": good["lip"]["mesh"]}}),
        "curves_nan.json": json.dumps({"lip": {"video": [[1, 2], [float("nan"), 3]],
                                               "mesh": good["lip"]["mesh"]}}),
        "curves_list.json": json.dumps([good["lip"]["video"]]),
        "curves_empty.json": "{}",
        "curves_entry_list.json": json.dumps({"lip": [[1, 2], [3, 4]]}),
        "curves_no_mesh.json": json.dumps({"lip": {"video": good["lip"]["video"]}}),
        "curves_number.json": json.dumps({"lip": {"video": 5, "mesh": good["lip"]["mesh"]}}),
        "curves_off_mesh.json": json.dumps({"lip": {"video": good["lip"]["video"], "mesh": [[1, 1], [5, 2], [9, 3]]}}),
        "curves_3d.json": json.dumps({"lip": {"video": [[1, 2, 3], [4, 5, 6]], "mesh": good["lip"]["mesh"]}}),
        "stroke_strings.json": json.dumps([["a", "b"], ["c", "d"]]),
        "stroke_corner.json": json.dumps([[1, 1], [5, 2], [9, 3]]),
        "stroke_ragged.json": json.dumps([[1, 2], [3]]),
        "stroke_dot.json": json.dumps([[1, 2]]),
        "stroke_nan.json": "[[1, 2], [NaN, 3]]",
        "stroke_huge.json": "[[1, 2], [1e999, 3]]",
        "stroke_object.json": json.dumps({"x": 1}),
        "stroke_nested.json": json.dumps([[[1, 2]], [[3, 4]]]),
        "stroke_bool.json": json.dumps(True),
        "not_json.json": "[[1, 2], [3",
        "binary.json": None,
        "camera_format.json": json.dumps({"format": 1, "position": [0, 0, 5]}),
        "camera_list.json": json.dumps([1, 2, 3]),
        "camera_strings.json": json.dumps({**camera.to_dict(), "fov": "wide"}),
        "camera_negative.json": json.dumps({**camera.to_dict(), "width": -640}),
        "camera_nan.json": json.dumps({**camera.to_dict(), "position": [0, float("nan"), 1]}),
        "rig_object.json": json.dumps({"a": 1}),
        "video.txt": "not a video",
        "video.txt.glb": "not a glTF file",
    }
    for name, text in texts.items():
        if text is None:
            (folder / name).write_bytes(bytes(range(256)) * 4)
        else:
            (folder / name).write_text(text)
    (folder / "a_folder").mkdir()
    (folder / "a_file").write_text("")
    os.mkfifo(folder / "a_fifo.json")                     # reading it would block until a writer came
    return folder


def _write_clip(path, frames=6, size=(160, 120)):
    import cv2

    from sketchrig_nb import video as vid

    rig, camera = datasets.demo_face(), datasets.demo_camera().with_size(*size)
    poses = np.zeros((frames, len(rig.names)))
    poses[:, rig.names.index("jawOpen")] = np.linspace(0, 0.4, frames)
    colours = vid.marked_colors(rig.rest_vertices, datasets.demo_face_features()["lower_lip"])
    clip = vid.render_video(rig, camera, poses, vertex_colors=colours)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, size)
    for frame in clip.frames:
        writer.write(frame)
    writer.release()


# ----------------------------------------------------------------------------- the cases

POSE = ["pose", "{demo}/rig.json", "--reference", "{demo}/reference.json", "--target", "{demo}/target.json",
        "--out", "{out}/result"]
ANIMATE = ["animate", "{f}/clip.avi", "--rig", "{demo}/rig.json", "--curves", "{f}/curves.json", "--out", "{out}/anim"]


def with_option(base, option, value):
    """``base`` with ``option``'s value replaced (or the option added)."""
    argv = list(base)
    if option in argv:
        argv[argv.index(option) + 1] = value
    else:
        argv += [option, value]
    return argv


def pose(option, value):
    return with_option(POSE, option, value)


def animate(option, value):
    return with_option(ANIMATE, option, value)


CASES = {
    # the command itself
    "no command": [],
    "unknown command": ["frobnicate"],
    "unknown option": ["--bogus"],
    # demo
    "demo port a word": ["demo", "--port", "abc"],
    "demo port negative": ["demo", "--port", "-1"],
    "demo port too large": ["demo", "--port", "70000"],
    "demo cull-after a word": ["demo", "--cull-after", "soon"],
    "demo cull-after negative": ["demo", "--cull-after", "-5"],
    "demo cull-after nan": ["demo", "--cull-after", "nan"],
    "demo max-kernels a word": ["demo", "--max-kernels", "many"],
    "demo max-kernels negative": ["demo", "--max-kernels", "-1"],
    "demo stray argument": ["demo", "extra"],
    # export-demo-rig
    "export no OUT": ["export-demo-rig"],
    "export width 0": ["export-demo-rig", "{out}/rig", "--width", "0"],
    "export width a word": ["export-demo-rig", "{out}/rig", "--width", "wide"],
    "export height fraction": ["export-demo-rig", "{out}/rig", "--height", "4.5"],
    "export height huge": ["export-demo-rig", "{out}/rig", "--height", "1e9"],
    "export OUT is a file": ["export-demo-rig", "{f}/a_file"],
    "export OUT under a file": ["export-demo-rig", "{f}/a_file/rig"],
    "export OUT two missing folders": ["export-demo-rig", "{out}/missing/deeper/rig"],
    "export OUT unwritable": ["export-demo-rig", "/proc/sketchrig_rig"],
    # pose
    "pose no arguments": ["pose"],
    "pose no target": ["pose", "{demo}/rig.json", "--reference", "{demo}/reference.json", "--out", "{out}/r"],
    "pose missing rig": ["pose", "{f}/nowhere.json", *POSE[2:]],
    "pose rig is a folder": ["pose", "{f}/a_folder", *POSE[2:]],
    "pose rig not a rig": ["pose", "{f}/rig_object.json", *POSE[2:]],
    "pose reference missing": pose("--reference", "{f}/nowhere.json"),
    "pose reference is a folder": pose("--reference", "{f}/a_folder"),
    "pose reference is a FIFO": pose("--reference", "{f}/a_fifo.json"),
    "pose camera is a device": pose("--camera", "/dev/zero"),
    "pose reference not JSON": pose("--reference", "{f}/not_json.json"),
    "pose reference binary": pose("--reference", "{f}/binary.json"),
    "pose reference strings": pose("--reference", "{f}/stroke_strings.json"),
    "pose reference ragged": pose("--reference", "{f}/stroke_ragged.json"),
    "pose reference one point": pose("--reference", "{f}/stroke_dot.json"),
    "pose reference NaN": pose("--reference", "{f}/stroke_nan.json"),
    "pose reference 1e999": pose("--reference", "{f}/stroke_huge.json"),
    "pose reference object": pose("--reference", "{f}/stroke_object.json"),
    "pose reference nested": pose("--reference", "{f}/stroke_nested.json"),
    "pose reference a boolean": pose("--reference", "{f}/stroke_bool.json"),
    "pose target ragged": pose("--target", "{f}/stroke_ragged.json"),
    "pose constraint strings": pose("--constraint", "{f}/stroke_strings.json"),
    "pose camera missing": pose("--camera", "{f}/nowhere.json"),
    "pose camera wrong form": pose("--camera", "{f}/camera_format.json"),
    "pose camera a list": pose("--camera", "{f}/camera_list.json"),
    "pose camera strings": pose("--camera", "{f}/camera_strings.json"),
    "pose camera negative width": pose("--camera", "{f}/camera_negative.json"),
    "pose camera NaN": pose("--camera", "{f}/camera_nan.json"),
    "pose solver unknown": pose("--solver", "magic"),
    "pose l2 a word": pose("--l2", "some"),
    "pose l2 negative": pose("--l2", "-1"),
    "pose l2 inf": pose("--l2", "inf"),
    "pose out under a file": pose("--out", "{f}/a_file/result"),
    "pose out two missing folders": pose("--out", "{out}/missing/deeper/result"),
    "pose out is a folder": pose("--out", "{f}/a_folder"),
    "pose out at the root": pose("--out", "/nonexistent_sketchrig/dir/x"),
    "pose out unwritable": pose("--out", "/proc/sketchrig_result"),
    "pose off the mesh": pose("--reference", "{f}/stroke_corner.json"),
    # animate
    "animate no rig": ["animate", "{f}/clip.avi"],
    "animate video missing": ["animate", "{f}/nowhere.avi", *ANIMATE[2:]],
    "animate video is a folder": ["animate", "{f}/a_folder", *ANIMATE[2:]],
    "animate video not a video": ["animate", "{f}/video.txt", *ANIMATE[2:]],
    "animate rig missing": animate("--rig", "{f}/nowhere.json"),
    "animate rig is a folder": animate("--rig", "{f}/a_folder"),
    "animate curves missing": animate("--curves", "{f}/nowhere.json"),
    "animate curves not JSON": animate("--curves", "{f}/not_json.json"),
    "animate curves is a FIFO": animate("--curves", "{f}/a_fifo.json"),
    "animate video is a device": ["animate", "/dev/zero", *ANIMATE[2:]],
    "animate curves strings": animate("--curves", "{f}/curves_strings.json"),
    "animate curves ragged": animate("--curves", "{f}/curves_ragged.json"),
    "animate curves NaN": animate("--curves", "{f}/curves_nan.json"),
    "animate curves a list": animate("--curves", "{f}/curves_list.json"),
    "animate curves empty": animate("--curves", "{f}/curves_empty.json"),
    "animate curves entry a list": animate("--curves", "{f}/curves_entry_list.json"),
    "animate curves no mesh": animate("--curves", "{f}/curves_no_mesh.json"),
    "animate curves a number": animate("--curves", "{f}/curves_number.json"),
    "animate curves 3-D": animate("--curves", "{f}/curves_3d.json"),
    "animate curves off the mesh": animate("--curves", "{f}/curves_off_mesh.json"),
    "animate points a word": animate("--points", "many"),
    "animate points 1": animate("--points", "1"),
    "animate points fraction": animate("--points", "2.5"),
    "animate points 30,000": animate("--points", "30000"),
    "animate points 100,000": animate("--points", "100000"),
    "animate max-frames 1": animate("--max-frames", "1"),
    "animate max-frames a word": animate("--max-frames", "all"),
    "animate reference-frame negative": animate("--reference-frame", "-1"),
    "animate reference-frame past the end": animate("--reference-frame", "999"),
    "animate smoothing negative": animate("--smoothing", "-1"),
    "animate smoothing nan": animate("--smoothing", "nan"),
    "animate workers 0": animate("--workers", "0"),
    "animate workers a word": animate("--workers", "two"),
    "animate workers 100,000": animate("--workers", "100000"),
    "animate head-motion unknown": animate("--head-motion", "wobble"),
    "animate curve-set unknown": animate("--curve-set", "ears"),
    "animate camera wrong form": animate("--camera", "{f}/camera_format.json"),
    "animate out at the root": animate("--out", "/nonexistent_sketchrig/dir/x"),
    "animate out under a file": animate("--out", "{f}/a_file/anim"),
    "animate out is a folder": animate("--out", "{f}/a_folder"),
    "animate shapes unknown": animate("--shapes", "jawOpen,noSuchShape"),
    "animate shapes empty": animate("--shapes", ","),
    "animate rig a glb that is text": animate("--rig", "{f}/video.txt.glb"),
    "animate rig a missing glb": animate("--rig", "{f}/nowhere.glb"),
}


def argv_of(case, files, out):
    return [part.format(f=files, demo=files / "demo", out=out) for part in CASES[case]]


def check_one_sentence(stderr, command=None):
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{stderr}"
    assert "Traceback" not in stderr and "internal error" not in stderr
    prefix = "sketchrig" + ("" if command is None else f" {command}")
    assert lines[0].startswith(prefix) and ": error: " in lines[0] and len(lines[0]) > 30, lines[0]


def test_there_are_at_least_50_cases_and_each_subcommand_has_some():
    assert len(CASES) >= 50
    for command in ("demo", "export-demo-rig", "pose", "animate"):
        assert sum(argv[:1] == [command] for argv in CASES.values()) >= 8


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_wrong_invocation_exits_2_with_one_sentence(case, files, tmp_path, capsys):
    argv = argv_of(case, files, tmp_path)
    start = time.perf_counter()
    code = cli.main(argv)
    seconds = time.perf_counter() - start
    captured = capsys.readouterr()
    assert code == 2, f"{case}: exit {code}\n{captured.err}"
    check_one_sentence(captured.err)
    assert seconds < 30
    assert not [p for p in tmp_path.rglob("*")], f"{case} wrote {sorted(tmp_path.rglob('*'))}"


def test_too_many_points_is_refused_in_a_sentence_under_2_seconds(files, tmp_path, capsys):
    from sketchrig_nb.video.tracking import MAX_TRACKED_POINTS

    start = time.perf_counter()
    code = cli.main(argv_of("animate points 100,000", files, tmp_path))
    assert code == 2 and time.perf_counter() - start < 2
    assert f"2..{MAX_TRACKED_POINTS}" in capsys.readouterr().err


@pytest.mark.parametrize("case", ["animate curves strings", "animate curves ragged", "pose camera wrong form",
                                  "animate out at the root", "animate points 100,000"])
def test_the_installed_command_refuses_them_too(case, files, tmp_path):
    argv = argv_of(case, files, tmp_path)
    result = subprocess.run([sys.executable, "-m", "sketchrig_nb.cli", *argv], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2, result.stderr
    check_one_sentence(result.stderr, argv[0])
    assert not Path("/nonexistent_sketchrig").exists()


def test_out_creates_only_its_last_folder(files, tmp_path):
    assert cli.main(pose_argv(files, tmp_path / "new" / "result")) == 0
    assert (tmp_path / "new" / "result.json").is_file()
    assert cli.main(["export-demo-rig", str(tmp_path / "rig_folder")]) == 0
    assert (tmp_path / "rig_folder" / "rig.json").is_file()


def pose_argv(files, out):
    demo = files / "demo"
    return ["pose", str(demo / "rig.json"), "--reference", str(demo / "reference.json"),
            "--target", str(demo / "target.json"), "--out", str(out)]


def test_animate_writes_into_the_current_folder_by_default_never_beside_the_video(files, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in files.iterdir())
    code = cli.main(["animate", str(files / "clip.avi"), "--rig", str(files / "demo" / "rig.json"),
                     "--curves", str(files / "curves.json")])
    assert code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.csv", "clip.glb", "clip.json", "clip.npz"]
    assert sorted(p.name for p in files.iterdir()) == before


def test_a_bug_is_one_sentence_with_status_1_and_an_interrupt_130(tmp_path, monkeypatch, capsys):
    """Not the user's input: still no traceback (SKETCHRIG_DEBUG=1 shows it), and a distinct status."""
    def broken(args):
        raise RuntimeError("a bug")

    def interrupted(args):
        raise KeyboardInterrupt

    real = cli.build_parser
    for run, status, words in ((broken, 1, "internal error (RuntimeError: a bug)"), (interrupted, 130, "interrupted")):
        def parser_running(run=run):
            parser = real()
            subcommands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
            subcommands.choices["export-demo-rig"].set_defaults(run=run)
            return parser

        monkeypatch.setattr(cli, "build_parser", parser_running)
        assert cli.main(["export-demo-rig", str(tmp_path / "rig")]) == status
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err and "Traceback" not in err
