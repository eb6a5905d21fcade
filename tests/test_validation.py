"""Bad input raises InputError (a ValueError; InputTypeError is also a TypeError) naming the problem.

The first half walks the cases of issue 13 one by one (bad input that used to
pass as success); the second feeds random bad arrays to the public functions
with hypothesis and requires that nothing but an InputError escapes.
"""
import csv
import io
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import sketchrig_nb as sr
from sketchrig_nb import (
    Animation,
    BlendShapeRig,
    Camera,
    InputError,
    InputTypeError,
    Surface,
    SurfaceCurve,
    pose,
    project_stroke,
    read_video,
    track_curves,
)
from sketchrig_nb import curves as curve_tools
from sketchrig_nb._validation import as_number, as_whole
from sketchrig_nb.camera import as_camera
from sketchrig_nb.cli import main

# ------------------------------------------------------------------ a tiny rig
# A 3x3-vertex square in z = 0 seen from +z; shape 0 lifts the middle row in y.
GRID = np.array([[x, y, 0.0] for y in (-1.0, 0.0, 1.0) for x in (-1.0, 0.0, 1.0)])
FACES = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [3, 4, 7], [3, 7, 6], [4, 5, 8], [4, 8, 7]])
DELTAS = np.zeros((2, 9, 3))
DELTAS[0, 3:6, 1] = 0.3
DELTAS[1, :, 2] = 0.1
CAMERA = Camera.look_at((0, 0, 5), (0, 0, 0), width=200, height=200)


def tiny_rig(**kwargs):
    return BlendShapeRig(GRID, DELTAS, FACES, ["lift", "push"], **kwargs)


def middle_curve():
    return project_stroke(Surface(GRID, FACES), CAMERA, [[60, 100], [140, 100]], count=8)


def raises(match, error=InputError):
    return pytest.raises(error, match=match)


def test_the_classes_keep_old_excepts_working():
    assert issubclass(InputError, ValueError) and issubclass(InputTypeError, TypeError)
    assert issubclass(InputTypeError, InputError) and sr.InputError is InputError
    with pytest.raises(TypeError):
        Camera.look_at((0, 0, 5), (0, 0, 0), fov="30")


def test_usererrors_is_the_inputerror_family_only():
    from sketchrig_nb.widgets._tool import USER_ERRORS

    assert USER_ERRORS == (InputError,)


def test_as_camera_names_what_arrived():
    assert as_camera(CAMERA) is CAMERA
    with raises("camera must be a sketchrig_nb.Camera.*got dict", InputTypeError):
        as_camera(CAMERA.to_dict())
    with raises("viewer must be", InputTypeError):
        as_camera(None, "viewer")


@pytest.mark.parametrize("value, match", [(np.nan, "NaN"), (np.inf, "finite"), ("1", "number"), (None, "number"),
                                          (True, "number"), (-1, r"\[0, inf\]")])
def test_as_number_refuses(value, match):
    with raises(match):
        as_number(value, "w", low=0)


def test_as_number_and_as_whole_accept_numpy_scalars():
    assert as_number(np.float32(2.5), "w") == 2.5 and as_whole(np.int64(3), "n") == 3 and as_whole(4.0, "n") == 4
    with raises("whole number"):
        as_whole(2.5, "n")


# ---------------------------------------------------------------------- pose
@pytest.mark.parametrize("option, value, match", [
    ("l2", np.nan, r"l2 \(regularisation weight\) must be a number, got NaN"),
    ("l1", -1.0, r"l1 \(regularisation weight\) must lie in \[0"),
    ("constraint_weight", -1.0, r"constraint_weight must lie in \[0"),
    ("constraint_weight", np.nan, "constraint_weight must be a number"),
    ("tol", 0.0, r"tol must lie in \(0"),
    ("max_iterations", 0, "max_iterations must be a whole number in 1"),
    ("active", [0.7, 1.9], "active.*whole numbers"),
    ("active", [5], r"active.*0\.\.1"),
    ("active", [], "at least one parameter"),
])
def test_pose_refuses_bad_options(option, value, match):
    with raises(match):
        pose(tiny_rig(), CAMERA, middle_curve(), [[60, 90], [140, 90]], **{option: value})


def test_pose_still_solves_with_good_options():
    result = pose(tiny_rig(), CAMERA, middle_curve(), [[60, 90], [140, 90]], l2=0.0, constraint_weight=1)
    assert result.success and result.x[0] > 0.05  # the middle row went up (y down in pixels)


def test_a_target_far_off_the_canvas_is_refused():
    with raises("within 1e\\+06 px"):
        pose(tiny_rig(), CAMERA, middle_curve(), [[60, 90], [1e20, 90]])


def test_infinite_bounds_are_refused_at_the_rig():
    with raises("bounds must be finite.*wide range"):
        tiny_rig(bounds=[[0, np.inf], [-np.inf, 1]])


def test_a_rig_without_shapes_is_kept_but_not_posed():
    rig = BlendShapeRig(GRID, np.zeros((0, 9, 3)), FACES, [])  # just the mesh (test_blendshape)
    with raises("the rig has no parameters to pose"):
        pose(rig, CAMERA, middle_curve(), [[60, 90], [140, 90]])


def test_rig_arrays_are_all_read_only():
    rig = tiny_rig()
    for array in (rig.rest, rig.bounds, rig.rest_vertices, rig.faces):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1


# -------------------------------------------------------------------- camera
@pytest.mark.parametrize("options, match", [
    (dict(zoom=np.nan), "zoom must be a number, got NaN"), (dict(zoom=np.inf), "zoom must be finite"),
    (dict(far=np.inf), "far must be finite"), (dict(fov="30"), "fov.*must be a number, got str"),
    (dict(fov=None), "fov.*must be a number, got NoneType"), (dict(fov=180), r"fov.*\(0, 180\)"),
    (dict(near=2.0, far=1.0), "near < far"), (dict(width=0), "width.*1..32768"), (dict(height=2.5), "whole"),
    (dict(up=(0, 0, 0)), "up must be a non-zero direction"),
])
def test_camera_refuses(options, match):
    with raises(match):
        Camera.look_at((0, 0, 5), (0, 0, 0), **options)


def test_look_at_with_up_along_the_view_still_works_as_threejs():
    camera = Camera.look_at((0, 0, 5), (0, 0, 0), up=(0, 0, 3))
    np.testing.assert_allclose(camera.forward, [0, 0, -1], atol=1e-3)


# ------------------------------------------------------------- curves, video
def test_surface_curve_refuses_fractional_corners_and_weights_off_the_triangle():
    with raises("corners.*whole numbers"):
        SurfaceCurve([[0, 1, 2.5], [0, 1, 2]], [[1, 0, 0], [1, 0, 0]])
    with raises(r"weights in \[0, 1\].*\[2.0, -1.0, 0.0\]"):
        SurfaceCurve([[0, 1, 2], [0, 1, 2]], [[2, -1, 0], [1, 0, 0]])
    with raises("face_ids must be"):
        SurfaceCurve([[0, 1, 2], [0, 1, 2]], [[1, 0, 0], [1, 0, 0]], face_ids=[0])


def animation(**kwargs):
    options = dict(x=np.zeros((3, 2)), energy=np.zeros(3), pixel_error=np.zeros(3), time=np.zeros(3),
                   names=("a", "b"))
    return Animation(**{**options, **kwargs})


@pytest.mark.parametrize("options, match", [
    (dict(fps=0), r"fps.*\(0, inf\]"), (dict(fps=-25), "fps"), (dict(fps=np.nan), "fps.*NaN"),
    (dict(x=np.full((3, 2), np.nan)), "x must be finite"), (dict(energy=np.zeros(2)), "one value per frame"),
])
def test_animation_refuses(options, match):
    with raises(match):
        animation(**options)


def test_to_csv_quotes_a_name_with_a_comma(tmp_path):
    anim = animation(names=("jaw, open", 'say "a"'), x=np.array([[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]))
    rows = list(csv.reader(io.StringIO(anim.to_csv(tmp_path / "a.csv").read_text())))
    assert rows[0] == ["frame", "time_s", "jaw, open", 'say "a"']
    assert [len(r) for r in rows] == [4] * 4 and float(rows[2][3]) == 0.4


def test_read_video_refuses_a_bad_max_frames():
    frames = np.zeros((4, 8, 8, 3), np.uint8)
    assert read_video(frames, max_frames=3).count == 3
    with raises("max_frames must be a whole number in 2"):
        read_video(frames, max_frames=-1)
    with raises("source must be", InputTypeError):
        read_video(3)


@pytest.mark.parametrize("option, value", [("fb_threshold", np.nan), ("win_size", 2.5), ("outlier", 0),
                                           ("smoothing", np.inf), ("max_level", -1)])
def test_track_curves_refuses_bad_settings(option, value):
    frames = np.zeros((3, 32, 32, 3), np.uint8)
    with raises(option):
        track_curves(frames, {"a": [[4, 4], [20, 20]]}, **{option: value})


# ---------------------------------------------------------------------- widgets
def test_posing_tool_refuses_a_zero_live_rate():
    pytest.importorskip("ipywidgets")
    from sketchrig_nb.widgets import PosingTool

    with raises(r"live_rate.*\(0, inf\]"):
        PosingTool(tiny_rig(), live_rate=0)


def test_articulation_tool_refuses_a_bad_sphere_when_built():
    pytest.importorskip("ipywidgets")
    from sketchrig_nb.widgets import ArticulationTool

    with raises("sphere 'eye'.*finite"):
        ArticulationTool((GRID, FACES), spheres={"eye": ((0, 0, np.nan), 1)})
    with raises("sphere 'eye'.*radius"):
        ArticulationTool((GRID, FACES), spheres={"eye": ((0, 0, 0), -1)})
    tool = ArticulationTool((GRID, FACES), spheres={"eye": ((0, 0, 0), 1)})
    assert tool.spheres["eye"][1] == 1.0


def test_a_refused_option_reverts_the_dropdown(monkeypatch):
    pytest.importorskip("ipywidgets")
    from sketchrig_nb.widgets import ArticulationTool

    tool = ArticulationTool((GRID, FACES), spheres={"eye": ((0, 0, 0), 1)})
    tool.target = object()  # a target exists: options rebuild the preview
    kept = tool.preview = object()

    def refuse(target):
        if tool.sphere == "eye":
            raise InputError("this sphere cannot be followed")
        return kept

    monkeypatch.setattr(tool, "_deformer", refuse)
    monkeypatch.setattr(tool, "_show_preview", lambda flush=True: None)
    tool.controls["sphere"].value = "eye"
    assert tool.sphere == "none" and tool.controls["sphere"].value == "none"
    assert tool.error == "this sphere cannot be followed" and tool.preview is kept


def test_the_tools_show_an_internal_keyerror_with_its_traceback():
    pytest.importorskip("ipywidgets")
    from sketchrig_nb.widgets import ArticulationTool

    tool = ArticulationTool((GRID, FACES))
    with tool.guarded():
        raise KeyError("oops")
    assert tool.error.startswith("KeyError")
    with tool.guarded():
        raise InputError("draw it again")
    assert tool.error == "draw it again"


# ----------------------------------------------------------------------- CLI
def run_cli(capsys, *argv):
    try:
        code = main(list(argv))
    except SystemExit as exit_:  # argparse's own errors
        code = exit_.code
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


@pytest.mark.parametrize("argv, match", [
    (["demo", "--port", "99999"], "0..65535"),
    (["export-demo-rig", "{tmp}/x", "--width", "0"], "1..32768"),
    (["export-demo-rig", "{tmp}/file"], "is a file"),
    (["export-demo-rig", "{tmp}/file/sub"], "which is a file"),
    (["pose", "{tmp}/rig.json", "--reference", "r", "--target", "t", "--out", "o", "--l2", "nan"], "finite"),
    (["pose", "{tmp}/rig.json", "--reference", "r", "--target", "t", "--out", "{tmp}/file/o"], "which is a file"),
])
def test_bad_cli_runs_exit_2_with_one_sentence(capsys, tmp_path, argv, match):
    (tmp_path / "file").write_text("x")
    code, err = run_cli(capsys, *[a.format(tmp=tmp_path) for a in argv])
    assert code == 2 and match in err[-1] and "Traceback" not in "\n".join(err)


def test_cli_pose_reports_an_inputerror_from_the_core(capsys, tmp_path):
    from sketchrig_nb.io import save_rig

    save_rig(tmp_path / "rig", tiny_rig())
    (tmp_path / "camera.json").write_text(json.dumps(CAMERA.to_dict()))
    (tmp_path / "ref.json").write_text(json.dumps([[60, 100], [140, 100]]))
    (tmp_path / "far.json").write_text(json.dumps([[60, 100], [1e9, 100]]))
    code, err = run_cli(capsys, "pose", str(tmp_path / "rig.json"), "--reference", str(tmp_path / "ref.json"),
                        "--target", str(tmp_path / "far.json"), "--camera", str(tmp_path / "camera.json"),
                        "--out", str(tmp_path / "out"))
    assert code == 2 and len(err) == 1 and "1e+06 px" in err[0]


# ------------------------------------------------------ property-based fuzzing
def bad_arrays():
    """Arrays that are wrong somehow: shapes, dtypes, NaN/inf, empty, huge, or not arrays at all."""
    floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
    shapes = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4)
    numeric = hnp.arrays(st.sampled_from([np.float64, np.float32, np.int64, np.uint8, np.bool_]), shapes)
    float_arrays = hnp.arrays(np.float64, shapes, elements=floats)
    huge = hnp.arrays(np.float64, st.tuples(st.integers(0, 5), st.sampled_from([2, 3])),
                      elements=st.sampled_from([1e300, -1e300, 1e20, 0.0, np.nan, np.inf]))
    others = st.one_of(st.none(), st.text(max_size=3), st.integers(-10**30, 10**30), st.booleans(),
                       st.just({}), st.just(object()), st.lists(st.floats(), max_size=3),
                       st.just([[1, 2], [3]]), st.just(np.array(["a", "b"])), st.just(np.array([1j, 2j])))
    return st.one_of(numeric, float_arrays, huge, others)


def only_input_errors(call, *args, **kwargs):
    """Call; any exception but an InputError fails the test (with what raised it)."""
    try:
        call(*args, **kwargs)
    except InputError:
        pass


FUZZ = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
SURFACE = Surface(GRID, FACES)
RIG = tiny_rig()
# The whole square, then its middle: a valid pair of lassos.
REGIONS = sr.select_regions((GRID, FACES), CAMERA, [[2, 2], [198, 2], [198, 198], [2, 198]],
                            [[40, 60], [160, 60], [160, 140], [40, 140]], min_component=0)


@FUZZ
@given(bad_arrays())
def test_fuzz_camera(value):
    only_input_errors(Camera, value, (0, 0, 0, 1))
    only_input_errors(Camera, (0, 0, 5), value)
    only_input_errors(Camera.look_at, value, (0, 0, 0))
    only_input_errors(Camera.look_at, (0, 0, 5), (0, 0, 0), up=value)
    only_input_errors(Camera.look_at, (0, 0, 5), (0, 0, 0), fov=value)
    only_input_errors(Camera.look_at, (0, 0, 5), (0, 0, 0), zoom=value)
    only_input_errors(Camera.look_at, (0, 0, 5), (0, 0, 0), width=value)
    only_input_errors(CAMERA.project, value)
    only_input_errors(CAMERA.rays, value)
    only_input_errors(CAMERA.unproject, [[1, 2]], value)
    only_input_errors(CAMERA.dolly, value)


@FUZZ
@given(bad_arrays())
def test_fuzz_surface_and_curves(value):
    only_input_errors(Surface, value, FACES)
    only_input_errors(Surface, GRID, value)
    only_input_errors(SURFACE.pick, CAMERA, value)
    only_input_errors(SURFACE.pick, value, [[1, 2]])
    only_input_errors(SurfaceCurve, value, [[1, 0, 0], [1, 0, 0]])
    only_input_errors(SurfaceCurve, [[0, 1, 2], [0, 1, 2]], value)
    only_input_errors(project_stroke, SURFACE, CAMERA, value)
    only_input_errors(project_stroke, SURFACE, value, [[60, 100], [140, 100]])
    only_input_errors(project_stroke, SURFACE, CAMERA, [[60, 100], [140, 100]], count=value)
    only_input_errors(curve_tools.resample, value, 5)
    only_input_errors(curve_tools.resample, [[0, 0], [1, 1]], value)
    only_input_errors(curve_tools.polyline_length, value)
    only_input_errors(curve_tools.triangle_smooth, value, 3)
    only_input_errors(curve_tools.triangle_smooth, [[0, 0], [1, 1], [2, 0]], value)
    only_input_errors(curve_tools.closest_parameters, [[0, 0], [1, 1]], value)


@FUZZ
@given(bad_arrays())
def test_fuzz_rigs_and_pose(value):
    only_input_errors(BlendShapeRig, value, DELTAS, FACES, ["a", "b"])
    only_input_errors(BlendShapeRig, GRID, value, FACES, ["a", "b"])
    only_input_errors(BlendShapeRig, GRID, DELTAS, FACES, ["a", "b"], bounds=value)
    only_input_errors(RIG.deform, value)
    only_input_errors(RIG.deform, [0, 0], value)
    curve = middle_curve()
    target = [[60, 90], [140, 90]]
    only_input_errors(pose, RIG, CAMERA, curve, value)
    only_input_errors(pose, RIG, CAMERA, value, target)
    only_input_errors(pose, RIG, value, curve, target)
    only_input_errors(pose, RIG, CAMERA, curve, target, x0=value)
    only_input_errors(pose, RIG, CAMERA, curve, target, l2=value, max_iterations=3)
    only_input_errors(pose, RIG, CAMERA, curve, target, active=value, max_iterations=3)
    only_input_errors(sr.video.reference_strokes, RIG, CAMERA, curve, x=value)


@FUZZ
@given(bad_arrays())
def test_fuzz_articulation_render_and_video(value):
    stroke = [[20, 20], [180, 20], [180, 180], [20, 180]]
    only_input_errors(sr.select_regions, (GRID, FACES), CAMERA, value, stroke)
    only_input_errors(sr.select_regions, (GRID, FACES), value, stroke, stroke)
    only_input_errors(sr.select_regions, (value, FACES), CAMERA, stroke, stroke)
    only_input_errors(sr.estimate_reference_curve, value, REGIONS)
    only_input_errors(sr.estimate_reference_curve, GRID, REGIONS, count=value)
    only_input_errors(sr.render.snapshot, value, FACES, CAMERA)
    only_input_errors(sr.render.snapshot, GRID, FACES, CAMERA, curves=[value])
    only_input_errors(sr.render.snapshot, GRID, FACES, CAMERA, strokes=[value])
    only_input_errors(sr.render.snapshot, GRID, FACES, value)
    only_input_errors(sr.render.snapshot, GRID, FACES, CAMERA, vertex_colors=value)
    if not isinstance(value, str):  # a string is a path: FileNotFoundError, as documented
        only_input_errors(read_video, value)
    only_input_errors(track_curves, np.zeros((2, 16, 16, 3), np.uint8), {"a": value})
    only_input_errors(Animation, value, np.zeros(2), np.zeros(2), np.zeros(2), ("a",))


@FUZZ
@given(bad_arrays(), st.sampled_from(["gain", "reference_frame", "curves"]))
def test_fuzz_retarget_and_animate(value, which):
    tracks = sr.TrackedCurves(points=np.tile([[[[60.0, 100.0], [140.0, 100.0]]]], (3, 1, 1, 1)),
                              valid=np.ones((3, 1, 2), bool), names=("lip",), fps=25.0)
    curves = {"lip": [[60.0, 100.0], [140.0, 100.0]]}
    options = {"gain": 1.0, "reference_frame": 0}
    if which == "curves":
        curves = {"lip": value}
    else:
        options[which] = value
    only_input_errors(sr.retarget, tracks, curves, **options)
    only_input_errors(sr.animate, RIG, CAMERA, [middle_curve()], [value], max_iterations=2, progress=False)


def test_complex_arrays_are_refused_not_silently_cast():
    from sketchrig_nb import InputError
    from sketchrig_nb.curves import resample

    with pytest.raises(InputError, match="real numbers, got complex"):
        resample(np.array([[0, 0], [1j, 1]]), 5)


def test_strokes_checked_together_are_checked_as_one_by_one():
    from sketchrig_nb._validation import as_strokes

    strokes = [np.arange(8.0).reshape(4, 2), np.ones((4, 2), dtype=np.int32)]
    checked = as_strokes(strokes, "target")
    assert all(c.dtype == np.float64 and np.array_equal(c, s) for c, s in zip(checked, strokes))
    checked[0][0, 0] = 99.0
    assert strokes[0][0, 0] == 0.0                            # copies
    with pytest.raises(ValueError, match=r"target\[1\]"):
        as_strokes([strokes[0], np.full((4, 2), np.nan)], "target")
    with pytest.raises(ValueError, match="^target must be"):
        as_strokes([np.ones((4, 3))] * 2, "target", indexed=False)
