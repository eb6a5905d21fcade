"""The ``sketchrig`` command: the demo app, posing a saved rig, and the video pipeline.

``sketchrig demo``            serve the posing (and articulation) tools on the demo face with Voila
``sketchrig export-demo-rig`` write the demo face as a rig file (and example strokes) to try ``pose`` on
``sketchrig pose``            pose a saved rig from reference/target stroke files (paper §3.1)
``sketchrig animate``         track curves through a video, retarget them and animate a rig (paper §4)

Bad input exits with status 2 and a sentence on standard error saying what to fix.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np

from ._validation import InputError

__all__ = ["main", "build_parser"]


class UsageError(Exception):
    """Input the user can fix; reported as one line, exit status 2."""


# ------------------------------------------------------------------ helpers
def _read_json(path, what):
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{what} file {path} does not exist")
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise UsageError(f"{what} file {path} is not valid JSON: {error}") from None


def _read_stroke(path, what):
    """A stroke file: a JSON list of [x, y] pixels (or {"points": [...]})."""
    data = _read_json(path, what)
    if isinstance(data, dict):
        data = data.get("points", data.get("stroke"))
    try:
        stroke = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError):
        stroke = np.zeros((0,))
    if stroke.ndim != 2 or stroke.shape[1] != 2 or len(stroke) < 2 or not np.isfinite(stroke).all():
        raise UsageError(f"{what} file {path} must hold a JSON list of at least two [x, y] pixel pairs, "
                         f"e.g. [[100, 200], [140, 205]]")
    return stroke


def _read_camera(path, width=None, height=None):
    from .camera import Camera
    from .datasets import demo_camera

    if path is None:
        return demo_camera(width or 640, height or 480)
    data = _read_json(path, "camera")
    try:
        return Camera.from_dict(data)
    except (TypeError, ValueError, KeyError) as error:
        raise UsageError(f"camera file {path} is not a Camera.to_dict() record: {error}") from None


def _load_rig(path):
    from .io import load_rig

    path = Path(path)
    base = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    if not base.with_suffix(".json").is_file():
        raise UsageError(f"rig file {base.with_suffix('.json')} does not exist (write one with "
                         f"`sketchrig export-demo-rig DIR` or io.save_rig)")
    try:
        return load_rig(base)
    except (OSError, ValueError, TypeError, KeyError) as error:
        raise UsageError(f"cannot read the rig {base}: {error}") from None


def _write_json(path, data):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def _check_out(path, what="--out"):
    """Refuse an output path whose folder is a file before any work is done."""
    for parent in Path(path).absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(f"{what} {path} lies under {parent}, which is a file, not a folder")
            return


def _bounded_int(low, high=None):
    """An argparse type: a whole number in low..high (argparse reports a bad one, exit 2)."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected a whole number in {low}..{'' if high is None else high}, "
                                             f"got {value}")
        return value
    return parse


def _non_negative_float(text):
    """An argparse type: a finite number >= 0 (``nan`` and ``inf`` parse as floats but are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not np.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def _free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


# ----------------------------------------------------------------- commands
def demo_notebook() -> Path:
    """The notebook ``sketchrig demo`` serves (shipped as package data)."""
    return Path(__file__).resolve().parent / "demo_app" / "app.ipynb"


#: Idle seconds after which ``sketchrig demo`` ends a kernel no page is connected to.
CULL_AFTER = 120
#: Most kernels ``sketchrig demo`` keeps at once (each holds the demo face, ~400 MB).
MAX_KERNELS = 4
#: Voila log lines that every load of the packaged demo prints and that ask nothing of the user:
#: the shipped notebook carries no signature (its outputs are made on the spot, so trust has
#: nothing to protect), and the kernel talks to Voila over TCP on 127.0.0.1 only.
EXPECTED_LOG_LINES = (f"Notebook {demo_notebook().name} is not trusted",
                      "Kernel is running over TCP without encryption")


def voila_options(cull_after: float = CULL_AFTER, max_kernels: int = MAX_KERNELS) -> list:
    """Voila options the demo serves with (the browser tests serve their page with them too).

    - bound to 127.0.0.1, without the Notebook 7 lab extension (it errs under Voila);
    - the ``sketchrig`` template (:mod:`sketchrig_nb.demo_app`): no Font Awesome from a CDN;
    - a kernel no page is connected to (a closed tab that sent no shutdown, a bare HTTP GET)
      ends after ``cull_after`` idle seconds, checked every quarter of that (0: never);
    - at most ``max_kernels`` kernels (:class:`sketchrig_nb.demo_app.kernels.DemoKernelManager`).

    Parameters
    ----------
    cull_after : float
        Idle seconds before an unconnected kernel is ended; 0 turns culling off.
    max_kernels : int
        Most kernels at once; 0 means no limit.

    Returns
    -------
    list of str
        Command-line options for ``python -m voila``; the template also needs
        :func:`voila_environment`.
    """
    options = ["--Voila.ip=127.0.0.1", "--VoilaConfiguration.extension_denylist=@jupyter-notebook/lab-extension",
               "--VoilaConfiguration.template=sketchrig",
               "--VoilaConfiguration.multi_kernel_manager_class=sketchrig_nb.demo_app.kernels.DemoKernelManager",
               f"--DemoKernelManager.max_kernels={int(max_kernels)}"]
    if cull_after > 0:
        interval = max(1, min(30, int(cull_after // 4)))
        options += [f"--MappingKernelManager.cull_idle_timeout={int(max(1, round(cull_after)))}",
                    f"--MappingKernelManager.cull_interval={interval}"]
    return options


def voila_environment(environ=None) -> dict:
    """The environment Voila runs in: our template folder first on ``JUPYTER_PATH``.

    Parameters
    ----------
    environ : mapping, optional
        The environment to extend; ``os.environ`` by default.

    Returns
    -------
    dict
        A copy of ``environ`` whose ``JUPYTER_PATH`` starts with
        :data:`sketchrig_nb.demo_app.SHARE`, where Voila finds the
        ``sketchrig`` template.
    """
    from .demo_app import SHARE

    environ = dict(os.environ if environ is None else environ)
    paths = [str(SHARE)] + [p for p in environ.get("JUPYTER_PATH", "").split(os.pathsep) if p]
    environ["JUPYTER_PATH"] = os.pathsep.join(paths)
    return environ


def voila_command(port: int, no_browser: bool = True, cull_after: float = CULL_AFTER,
                  max_kernels: int = MAX_KERNELS) -> list:
    """The Voila command line ``sketchrig demo`` runs, bound to 127.0.0.1 (see :func:`voila_options`)."""
    command = [sys.executable, "-m", "voila", str(demo_notebook()), f"--port={int(port)}",
               *voila_options(cull_after, max_kernels)]
    if no_browser:
        command.append("--no-browser")
    return command


#: BLAS thread variables ``sketchrig demo`` sets to 1 for its kernel unless already set.
SINGLE_THREAD_BLAS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def demo_environment() -> dict:
    """The environment of the demo's Voila server and kernel: single-threaded BLAS unless the user chose.

    Posing's matrices are tiny (the 29-shape demo face's full-mesh deform is
    a 29 x 76,000 product): multi-threaded BLAS only adds synchronisation,
    which on a busy 2-core machine made that product 8 ms instead of 0.4 ms
    and the kernel's side of a live update miss one display frame.
    """
    environment = dict(os.environ)
    for name in SINGLE_THREAD_BLAS:
        environment.setdefault(name, "1")
    return environment


def _copy_log(stream, out, expected=EXPECTED_LOG_LINES):
    """Copy Voila's output line by line to ``out``, leaving out the lines listed in ``expected``.

    Parameters
    ----------
    stream : iterable of str
        Voila's merged standard output and error (its kernels write there too).
    out : text file
        Where the rest goes (our standard error).
    expected : sequence of str
        A line containing any of these is dropped (:data:`EXPECTED_LOG_LINES`).
    """
    for line in stream:
        if not any(text in line for text in expected):
            out.write(line)
            out.flush()


def cmd_demo(args) -> int:
    import threading

    try:
        import voila  # noqa: F401
    except ImportError:
        raise UsageError("Voila is not installed: pip install 'sketchrig_nb[demo]'") from None
    if args.cull_after < 0 or args.max_kernels < 0:
        raise UsageError("--cull-after and --max-kernels must be 0 (off) or positive")
    port = args.port or _free_port()
    command = voila_command(port, args.no_browser, args.cull_after, args.max_kernels)
    url = f"http://127.0.0.1:{port}/"
    print(f"sketchrig demo: serving {demo_notebook().name} at {url}  (Ctrl-C to stop)", flush=True)
    # Voila's output (and its kernels', which inherit it) passes through us, less the expected noise.
    process = subprocess.Popen(command, env=voila_environment(demo_environment()), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, errors="replace", bufsize=1)
    copier = threading.Thread(target=_copy_log, args=(process.stdout, sys.stderr), daemon=True)
    copier.start()
    # Stop Voila (and its kernel) on SIGTERM too, or a supervisor's stop orphans it.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        code = process.wait()
        copier.join(5)
        return code
    except KeyboardInterrupt:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
        return 0
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def cmd_export_demo_rig(args) -> int:
    from .curves import resample
    from .datasets import demo_camera, demo_face, demo_face_features
    from .io import save_rig

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"OUT {out} is a file; export-demo-rig writes a folder of files: give a folder path")
    _check_out(out, "OUT")
    out.mkdir(parents=True, exist_ok=True)
    rig = demo_face()
    camera = demo_camera(args.width, args.height)
    save_rig(out / "rig", rig)
    _write_json(out / "camera.json", camera.to_dict())
    # Example strokes: the lower lip as reference, the same 10 px lower (more in the middle) as target.
    lip = resample(camera.project(rig.rest_vertices[demo_face_features()["lower_lip"]])[0], 24)
    s = np.linspace(0, 1, len(lip))
    target = lip + np.column_stack([np.zeros_like(s), 3 + 7 * np.sin(np.pi * s)])
    _write_json(out / "reference.json", np.round(lip, 2).tolist())
    _write_json(out / "target.json", np.round(target, 2).tolist())
    print(f"wrote {out / 'rig.json'} (+ .npz), camera.json, reference.json and target.json; try:\n"
          f"  sketchrig pose {out / 'rig.json'} --reference {out / 'reference.json'} "
          f"--target {out / 'target.json'} --camera {out / 'camera.json'} --out {out / 'result'}")
    return 0


def cmd_pose(args) -> int:
    from .posing import pose
    from .surface import Surface, project_stroke

    _check_out(args.out)
    rig = _load_rig(args.rig)
    camera = _read_camera(args.camera)
    reference_stroke = _read_stroke(args.reference, "reference")
    target_stroke = _read_stroke(args.target, "target")
    constraint_strokes = [_read_stroke(p, "constraint") for p in args.constraint or ()]
    surface = Surface(rig.deform(rig.rest), rig.faces)
    try:
        reference = project_stroke(surface, camera, reference_stroke)
        constraints = [project_stroke(surface, camera, c) for c in constraint_strokes]
        result = pose(rig, camera, reference, target_stroke, constraints, solver=args.solver, l2=args.l2)
    except ValueError as error:
        raise UsageError(str(error)) from None
    out = Path(args.out)
    base = out.with_suffix("") if out.suffix in (".json", ".png") else out
    record = {
        "format": "sketchrig.pose_result/1",
        "parameters": {name: float(value) for name, value in zip(rig.names, result.x)},
        "energy": float(result.energy),
        "pixel_error": float(result.pixel_error),
        "reset": list(result.reset_names),
        "solver": args.solver,
        "message": result.message,
        "time_s": float(result.time),
    }
    params_path = _write_json(base.with_suffix(".json"), record)
    png = _write_pose_picture(base.with_suffix(".png"), rig, camera, reference, target_stroke, result,
                              constraints)
    moved = {n: round(v, 3) for n, v in record["parameters"].items() if abs(v) > 1e-3}
    print(f"posed {len(rig.names)} parameters in {result.time:.2f} s: energy {result.energy:.4g}, "
          f"{result.pixel_error:.2f} px; moved {moved}")
    print(f"wrote {params_path} and {png}")
    return 0


def _write_pose_picture(path, rig, camera, reference, target_stroke, result, constraints=()):
    """Before and after, side by side: each with the reference (green), the target stroke (blue), constraints.

    The picture ``examples/pose_demo.py`` draws: the sketch on the face at rest, then the pose found.
    """
    from PIL import Image

    from . import render

    pictures = []
    for x in (rig.rest, result.x):
        vertices = rig.deform(x)
        curves = [(reference.points(vertices), render.REFERENCE_COLOR)]
        curves += [(c.points(vertices), render.CONSTRAINT_COLOR) for c in constraints]
        pictures.append(render.snapshot(vertices, rig.faces, camera, curves=curves,
                                        strokes=[(target_stroke, render.TARGET_COLOR)]))
    labels = ["sketched: reference green, target blue", f"posed: {result.pixel_error:.1f} px from the target"]
    Image.fromarray(render.side_by_side(pictures, labels)).save(path)
    return path


def _animate_rig(args):
    """(rig, camera or None): ``--rig ict`` loads ICT-FaceKit (15 shapes) from SKETCHRIG_DATA."""
    if args.rig != "ict":
        return _load_rig(args.rig), None
    from .datasets import ict_facekit_path, load_ict_facekit
    from .video.auto import ICT_VIDEO_FIFTEEN

    path = ict_facekit_path()
    if path is None:
        raise UsageError("--rig ict needs the ICT-FaceKit: set SKETCHRIG_DATA to the folder holding it")
    return load_ict_facekit(path, ICT_VIDEO_FIFTEEN), None


def _head_motion(choice, default):
    """--head-motion as retarget/animate_video take it: None for 'none', the default when not given."""
    return default if choice is None else None if choice == "none" else choice


def _animate_auto(args, rig):
    """The animation with no coordinates given: detector curves, head motion removed (video.animate_video)."""
    from .video import animate_video, read_video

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
    from . import video as anim
    from .surface import Surface, project_stroke
    from .video import read_video, reference_strokes, retarget, track_curves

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
        animation = anim.animate(rig, camera, references, targets, solver=args.solver, progress=False,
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
        from .gltf import export_glb
    except ImportError:
        print("note: glTF export is not available in this version; skipped the .glb", file=sys.stderr)
    else:
        written.append(Path(export_glb(out.with_suffix(".glb"), rig, animation)))
    print(f"{animation}; mean {np.nanmean(animation.pixel_error):.2f} px")
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


# ------------------------------------------------------------------ parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sketchrig", description="Sketch-based facial articulation and posing (Chang & Jenkins, SCA 2006).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    demo = sub.add_parser("demo", help="serve the posing and articulation tools on the demo face (Voila)",
                          description="Serve the posing and articulation tools on the demo face in a browser "
                                      "page with Voila, bound to 127.0.0.1; prints the URL.")
    demo.add_argument("--port", type=_bounded_int(0, 65535), default=None,
                      help="port to serve on (a free one by default)")
    demo.add_argument("--no-browser", action="store_true", help="do not open a browser")
    demo.add_argument("--cull-after", type=float, default=CULL_AFTER, metavar="SECONDS",
                      help="end a kernel no page is connected to after this many idle seconds (0: never; "
                           f"default {CULL_AFTER})")
    demo.add_argument("--max-kernels", type=int, default=MAX_KERNELS, metavar="N",
                      help="most kernels kept at once, one per open page (each ~400 MB); starting one more "
                           f"ends the least recently used (0: no limit; default {MAX_KERNELS})")
    demo.set_defaults(run=cmd_demo)

    export = sub.add_parser("export-demo-rig", help="write the demo face rig, its camera and example strokes",
                            description="Write OUT/rig.json + rig.npz (the demo face), OUT/camera.json and "
                                        "example OUT/reference.json and OUT/target.json strokes.")
    export.add_argument("out", metavar="OUT", help="output folder")
    export.add_argument("--width", type=_bounded_int(1, 32768), default=640, help="camera view width, pixels")
    export.add_argument("--height", type=_bounded_int(1, 32768), default=480, help="camera view height, pixels")
    export.set_defaults(run=cmd_export_demo_rig)

    posing = sub.add_parser("pose", help="pose a saved rig from reference and target stroke files",
                            description="Pose a saved rig (io.save_rig) so that the reference stroke's curve on "
                                        "the mesh meets the target stroke (paper §3.1). Strokes are JSON lists "
                                        "of [x, y] pixels. Writes OUT.json (names -> values, energy, "
                                        "pixel_error) and OUT.png: the face at rest and posed, side by "
                                        "side, with the reference curve (green) and the target (blue).")
    posing.add_argument("rig", metavar="RIG.json", help="a rig written by io.save_rig")
    posing.add_argument("--reference", required=True, help="reference stroke JSON")
    posing.add_argument("--target", required=True, help="target stroke JSON")
    posing.add_argument("--constraint", action="append", help="constraint stroke JSON (repeatable)")
    posing.add_argument("--camera", default=None, help="camera JSON (Camera.to_dict()); datasets.demo_camera() "
                                                       "by default")
    posing.add_argument("--solver", choices=("irls", "simplex"), default="irls",
                        help="irls (default) or simplex (the paper's downhill simplex)")
    posing.add_argument("--l2", type=_non_negative_float, default=0.0,
                        help="optional pull towards the rest pose (0: off)")
    posing.add_argument("--out", required=True, help="output path without extension")
    posing.set_defaults(run=cmd_pose)

    animate = sub.add_parser("animate", help="track curves through a video and animate a rig",
                             description="Track curves drawn on frame 0 of VIDEO, retarget their changes onto "
                                         "curves on the rig (eq. 8) and pose every frame (paper §4). The curves "
                                         "file is a JSON object {name: {\"video\": [[x, y], ...], \"mesh\": "
                                         "[[x, y], ...]}}. Without --curves the face-landmark detector (the "
                                         "'video' extra) places them, and the rig's 68 landmark vertices give the "
                                         "mesh's (--rig ict). Writes OUT.json/.npz (Animation), OUT.csv and OUT.glb.")
    animate.add_argument("video", metavar="VIDEO")
    animate.add_argument("--rig", required=True, help="a rig written by io.save_rig, or 'ict' (ICT-FaceKit, 15 "
                                                      "shapes, from SKETCHRIG_DATA)")
    animate.add_argument("--curves", default=None, help="curves JSON (see above); placed automatically if omitted")
    animate.add_argument("--curve-set", choices=("face", "lips"), default="face",
                         help="without --curves: brows, lids and outer lips, or outer lips only")
    animate.add_argument("--head-motion", choices=("perspective", "auto", "similarity", "affine", "homography", "none"),
                         default=None, help="head motion removed before eq. 8: 'perspective' (a rigid 3-D head; the "
                                            "default without --curves), 'auto' (a similarity when stable points "
                                            "exist; the default with --curves), ..., 'none': the paper's raw eq. 8")
    animate.add_argument("--camera", default=None, help="camera JSON of the mesh view; demo camera by default")
    animate.add_argument("--out", default=None, help="output path without extension (default: the video's name)")
    animate.add_argument("--solver", choices=("irls", "simplex"), default="irls")
    animate.add_argument("--points", type=_bounded_int(2, 100_000), default=16, help="points tracked per curve")
    animate.add_argument("--max-frames", type=_bounded_int(2), default=None)
    animate.add_argument("--reference-frame", type=_bounded_int(0), default=None,
                         help="the frame the mesh curves match (0 with --curves; the most neutral frame without)")
    animate.add_argument("--smoothing", type=_non_negative_float, default=0.0, help="Gaussian sigma in frames (0: off)")
    animate.set_defaults(run=cmd_animate)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (UsageError, InputError) as error:
        print(f"sketchrig {args.command}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        # A folder that cannot be made or a file that cannot be written: the user's to fix.
        where = f" {error.filename}" if error.filename else ""
        print(f"sketchrig {args.command}: error: cannot write{where}: {error.strerror or error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
