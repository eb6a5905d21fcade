"""``sketchrig animate``: a video to an Animation, CSV and glTF (paper §4), with or without given curves."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ._common import UsageError, _check_out, _load_rig, _read_camera, _read_json


def _animate_rig(args):
    """(rig, camera or None): ``--rig ict`` loads ICT-FaceKit (15 shapes) from SKETCHRIG_DATA."""
    if args.rig != "ict":
        return _load_rig(args.rig), None
    from ..datasets import ict_facekit_path, load_ict_facekit
    from ..video.auto import ICT_VIDEO_FIFTEEN

    path = ict_facekit_path()
    if path is None:
        raise UsageError("--rig ict needs the ICT-FaceKit: set SKETCHRIG_DATA to the folder holding it")
    return load_ict_facekit(path, ICT_VIDEO_FIFTEEN), None


def _head_motion(choice, default):
    """--head-motion as retarget/animate_video take it: None for 'none', the default when not given."""
    return default if choice is None else None if choice == "none" else choice


def _animate_auto(args, rig):
    """The animation with no coordinates given: detector curves, head motion removed (video.animate_video)."""
    from ..video import animate_video, read_video

    if getattr(rig, "landmarks", None) is None:
        raise UsageError("without --curves the rig needs its 68 landmark vertices (e.g. --rig ict); "
                         "for another rig, give --curves")
    camera = _read_camera(args.camera) if args.camera else None
    try:
        video = read_video(args.video, max_frames=args.max_frames)
        result = animate_video(video, rig, curves=args.curve_set, camera=camera,
                               head_motion=_head_motion(args.head_motion, "perspective"),
                               reference_frame=args.reference_frame, n_points=args.points, solver=args.solver,
                               smoothing=args.smoothing or None)
    except ImportError as error:
        raise UsageError(str(error)) from None
    except ValueError as error:
        raise UsageError(str(error)) from None
    return result.animation


def cmd_animate(args) -> int:
    from ..surface import Surface, project_stroke
    from ..video import animate, read_video, reference_strokes, retarget, track_curves

    if args.out is not None:
        _check_out(args.out)
    if not Path(args.video).is_file():
        raise UsageError(f"video file {args.video} does not exist")
    rig, _ = _animate_rig(args)
    if args.curves is None:
        return _write_animation(args, rig, _animate_auto(args, rig))
    camera = _read_camera(args.camera)
    curves = _read_json(args.curves, "curves")
    if not isinstance(curves, dict) or not curves:
        raise UsageError(f"curves file {args.curves} must be a JSON object: {{name: {{\"video\": [[x, y], ...], "
                         f"\"mesh\": [[x, y], ...]}}}} (pixels on frame 0 and on the rig's camera view)")
    video_curves, mesh_curves = {}, {}
    for name, entry in curves.items():
        if not isinstance(entry, dict) or "video" not in entry or "mesh" not in entry:
            raise UsageError(f"curve {name!r} in {args.curves} needs a \"video\" and a \"mesh\" polyline")
        for key, target in (("video", video_curves), ("mesh", mesh_curves)):
            points = np.asarray(entry[key], dtype=np.float64)
            if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2:
                raise UsageError(f"curve {name!r} {key!r} must be a list of at least two [x, y] pixel pairs")
            target[name] = points
    try:
        video = read_video(args.video, max_frames=args.max_frames)
        tracks = track_curves(video, video_curves, n_points=args.points)
        surface = Surface(rig.deform(rig.rest), rig.faces)
        references = {name: project_stroke(surface, camera, stroke) for name, stroke in mesh_curves.items()}
        targets = retarget(tracks, reference_strokes(rig, camera, references),
                           reference_frame=args.reference_frame or 0,
                           head_motion=_head_motion(args.head_motion, "auto"))
        animation = animate(rig, camera, references, targets, solver=args.solver, progress=False,
                            smoothing=args.smoothing or None)
    except ValueError as error:
        raise UsageError(str(error)) from None
    return _write_animation(args, rig, animation)


def _write_animation(args, rig, animation) -> int:
    out = Path(args.out) if args.out else Path(args.video).with_suffix("")
    out.parent.mkdir(parents=True, exist_ok=True)
    animation.save(out)
    animation.to_csv(out.with_suffix(".csv"))
    written = [out.with_suffix(".json"), out.with_suffix(".npz"), out.with_suffix(".csv")]
    try:
        from ..gltf import export_glb
    except ImportError:
        print("note: glTF export is not available in this version; skipped the .glb", file=sys.stderr)
    else:
        written.append(Path(export_glb(out.with_suffix(".glb"), rig, animation)))
    print(f"{animation}; mean {np.nanmean(animation.pixel_error):.2f} px")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
