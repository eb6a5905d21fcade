"""``sketchrig animate``: a video to an Animation, CSV and glTF (paper §4), with or without given curves."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._common import (
    UsageError,
    _as_polyline,
    _check_out,
    _input_file,
    _load_rig,
    _output_folder,
    _read_camera,
    _read_json,
)
from ._workers import _pool


def _animate_rig(args):
    """(rig, camera or None): ``--rig`` (a rig file, a glTF face or 'ict', all 53 shapes), cut to ``--shapes``."""
    if args.rig == "ict":
        from ..datasets import ict_facekit_path, load_ict_facekit

        path = ict_facekit_path()
        if path is None:
            raise UsageError("--rig ict needs the ICT-FaceKit: set SKETCHRIG_DATA to the folder holding it")
        rig = load_ict_facekit(path)
    elif Path(args.rig).suffix.lower() in (".glb", ".gltf"):
        rig = _load_gltf_face(args.rig)
    else:
        rig = _load_rig(args.rig)
    return _chosen_shapes(rig, args.shapes), None


def _load_gltf_face(path):
    """A blend-shape rig from a glTF face's morph targets, refused in a sentence when it cannot be read."""
    from ..gltf import load_gltf_rig

    _input_file(path, "rig")
    try:
        return load_gltf_rig(path)
    except (OSError, ValueError, KeyError) as error:
        raise UsageError(f"cannot read the glTF rig {path}: {error}") from None


def _chosen_shapes(rig, shapes):
    """The rig cut to ``--shapes`` ('ict15' or comma-separated names); the whole rig without it."""
    if shapes is None:
        return rig
    from ..video.auto import ICT_VIDEO_FIFTEEN

    names = ICT_VIDEO_FIFTEEN if shapes == "ict15" else tuple(n.strip() for n in shapes.split(",") if n.strip())
    if not names or not hasattr(rig, "subset"):
        raise UsageError(f"--shapes needs shape names of a blend-shape rig, got {shapes!r}")
    return rig.subset(names)


def _head_motion(choice, default):
    """--head-motion as retarget/animate_video take it: None for 'none', the default when not given."""
    return default if choice is None else None if choice == "none" else choice


def _animate_auto(args, rig):
    """The animation with no coordinates given: detector curves, head motion removed (video.animate_video)."""
    from ..video import animate_video, read_video

    try:
        video = read_video(args.video, max_frames=args.max_frames)
        with _pool(args.workers) as executor:
            result = animate_video(video, rig, executor=executor, **_video_options(args))
    except ImportError as error:
        raise UsageError(str(error)) from None
    except ValueError as error:
        raise UsageError(str(error)) from None
    return result.animation


def _video_options(args) -> dict:
    """animate_video's options from the command line (no coordinates given)."""
    return dict(curves=args.curve_set, camera=_read_camera(args.camera) if args.camera else None,
                head_motion=_head_motion(args.head_motion, "perspective"), reference_frame=args.reference_frame,
                n_points=args.points, solver=args.solver, smoothing=args.smoothing or None)


def _output_stem(args) -> Path:
    """Where the four files go: ``--out``, or the video's name in the current folder (never beside the video)."""
    if args.out is not None:
        return _check_out(args.out)
    out = Path.cwd() / Path(args.video).stem
    _output_folder(out.parent, "the current folder", out.parent)
    return out


def _read_curves(path) -> tuple:
    """(video curves, mesh curves), name -> (n, 2) pixels, from a curves file; UsageError for any other content."""
    curves = _read_json(path, "curves")
    if not isinstance(curves, dict) or not curves:
        raise UsageError(f"curves file {path} must be a JSON object: {{name: {{\"video\": [[x, y], ...], "
                         f"\"mesh\": [[x, y], ...]}}}} (pixels on frame 0 and on the rig's camera view)")
    video_curves, mesh_curves = {}, {}
    for name, entry in curves.items():
        if not isinstance(entry, dict) or "video" not in entry or "mesh" not in entry:
            raise UsageError(f"curve {name!r} in {path} needs a \"video\" and a \"mesh\" polyline")
        for key, target in (("video", video_curves), ("mesh", mesh_curves)):
            target[name] = _as_polyline(entry[key], f"curve {name!r} {key!r} in {path}")
    return video_curves, mesh_curves


def cmd_animate(args) -> int:
    from ..surface import Surface, project_stroke
    from ..video import read_video, reference_strokes, retarget, track_curves

    out = _output_stem(args)
    _input_file(args.video, "video")
    rig, _ = _animate_rig(args)
    if args.curves is None:
        return _write_animation(out, rig, _animate_auto(args, rig))
    camera = _read_camera(args.camera)
    video_curves, mesh_curves = _read_curves(args.curves)
    try:
        video = read_video(args.video, max_frames=args.max_frames)
        tracks = track_curves(video, video_curves, n_points=args.points)
        surface = Surface(rig.deform(rig.rest), rig.faces)
        references = {name: project_stroke(surface, camera, stroke) for name, stroke in mesh_curves.items()}
        targets = retarget(tracks, reference_strokes(rig, camera, references),
                           reference_frame=args.reference_frame or 0,
                           head_motion=_head_motion(args.head_motion, "auto"))
        with _pool(args.workers) as executor:
            animation = _animate(rig, camera, references, targets, args, executor)
    except ValueError as error:
        raise UsageError(str(error)) from None
    return _write_animation(out, rig, animation)


def _animate(rig, camera, references, targets, args, executor):
    from ..video import animate

    return animate(rig, camera, references, targets, solver=args.solver, progress=False,
                   smoothing=args.smoothing or None, executor=executor)


def _write_animation(out, rig, animation) -> int:
    from ..video.batch import write_animation

    written = write_animation(out, rig, animation)       # its folder exists, or is the one _check_out allows
    print(f"{animation}; mean {np.nanmean(animation.pixel_error):.2f} px")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
