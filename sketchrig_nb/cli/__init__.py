"""The ``sketchrig`` command: the demo app, posing a saved rig, and the video pipeline.

``sketchrig demo``            serve the posing (and articulation) tools on the demo face with Voila
``sketchrig export-demo-rig`` write the demo face as a rig file (and example strokes) to try ``pose`` on
``sketchrig pose``            pose a saved rig from reference/target stroke files (paper §3.1)
``sketchrig animate``         track curves through a video, retarget them and animate a rig (paper §4)

Bad input exits with status 2 and a sentence on standard error saying what to fix.
"""
from __future__ import annotations

import argparse
import os
import sys
import traceback

from .._validation import InputError
from ..video.tracking import MAX_TRACKED_POINTS
from ._common import UsageError, _bounded_int, _non_negative_float
from .animate import cmd_animate  # noqa: F401
from .clips import cmd_animate_videos
from .demo import (  # noqa: F401
    CULL_AFTER,
    MAX_KERNELS,
    _copy_log,
    cmd_demo,
    demo_environment,
    demo_notebook,
    voila_command,
    voila_environment,
    voila_options,
)
from .posing import cmd_export_demo_rig, cmd_pose

__all__ = ["main", "build_parser"]


class ArgumentsError(UsageError):
    """A command line argparse refused; ``prog`` is the (sub)command it was given to."""

    def __init__(self, prog, message):
        super().__init__(message)
        self.prog = prog


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are exceptions (one sentence from :func:`main`), not usage dumps."""

    def error(self, message):
        raise ArgumentsError(self.prog, f"{message} (see `{self.prog} --help`)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="sketchrig", description="Sketch-based facial articulation and posing (Chang & Jenkins, SCA 2006).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    demo = sub.add_parser("demo", help="serve the posing and articulation tools on the demo face (Voila)",
                          description="Serve the posing and articulation tools on the demo face in a browser "
                                      "page with Voila, bound to 127.0.0.1; prints the URL.")
    demo.add_argument("--port", type=_bounded_int(0, 65535), default=None,
                      help="port to serve on (a free one by default)")
    demo.add_argument("--no-browser", action="store_true", help="do not open a browser")
    demo.add_argument("--cull-after", type=_non_negative_float, default=CULL_AFTER, metavar="SECONDS",
                      help="end a kernel no page is connected to after this many idle seconds (0: never; "
                           f"default {CULL_AFTER})")
    demo.add_argument("--max-kernels", type=_bounded_int(0, 1000), default=MAX_KERNELS, metavar="N",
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
                                         "mesh's: its own (--rig ict), or found by the same detector on renders "
                                         "of its rest face (a glTF face, a demo rig). Writes OUT.json/.npz "
                                         "(Animation), OUT.csv and OUT.glb. An example: `python -m "
                                         "sketchrig_nb.datasets.examples` prints the shipped curves file for "
                                         "GRID's bbaf2n (docs/curves.md). Several clips (or --scheduler) are "
                                         "written to OUT/<clip>/<clip>.*, one folder a clip; a clip that fails "
                                         "is reported and the others go on.")
    animate.add_argument("video", metavar="VIDEO", nargs="+",
                         help="the clip, or several (detector-placed curves on each)")
    animate.add_argument("--rig", required=True, help="a rig written by io.save_rig, a glTF face (.glb/.gltf "
                                                      "with morph targets), or 'ict' (ICT-FaceKit, all 53 shapes, "
                                                      "from SKETCHRIG_DATA)")
    animate.add_argument("--shapes", default=None,
                         help="animate only these shapes: comma-separated names, or 'ict15' (the 15 of "
                              "video.ICT_VIDEO_FIFTEEN); every shape of the rig by default")
    animate.add_argument("--curves", default=None, help="curves JSON (see above); placed automatically if omitted")
    animate.add_argument("--curve-set", choices=("face", "lips"), default="face",
                         help="without --curves: brows, lids, outer lips and the chin, or outer lips only")
    animate.add_argument("--head-motion", choices=("perspective", "auto", "similarity", "affine", "homography", "none"),
                         default=None, help="head motion removed before eq. 8: 'perspective' (a rigid 3-D head; the "
                                            "default without --curves), 'auto' (a similarity when stable points "
                                            "exist; the default with --curves), ..., 'none': the paper's raw eq. 8")
    animate.add_argument("--camera", default=None, help="camera JSON of the mesh view; demo camera by default")
    animate.add_argument("--out", default=None, help="output path without extension (default: the video's name, "
                                                     "in the current folder); with several clips, the folder for "
                                                     "their folders (default: the current folder)")
    animate.add_argument("--solver", choices=("irls", "simplex"), default="irls")
    animate.add_argument("--points", type=_bounded_int(2, MAX_TRACKED_POINTS), default=16,
                         help=f"points tracked per curve (at most {MAX_TRACKED_POINTS:,}: tracking holds "
                              "points x points matrices)")
    animate.add_argument("--workers", type=_bounded_int(1, max(64, 4 * (os.cpu_count() or 1))), default=1,
                         help="processes posing the frames (1: in this one); they end with this command")
    animate.add_argument("--max-frames", type=_bounded_int(2), default=None)
    animate.add_argument("--reference-frame", type=_bounded_int(0), default=None,
                         help="the frame the mesh curves match (0 with --curves; the most neutral frame without)")
    animate.add_argument("--smoothing", type=_non_negative_float, default=0.0, help="Gaussian sigma in frames (0: off)")
    animate.add_argument("--scheduler", default=None, metavar="ADDRESS",
                         help="animate the clips on a dask.distributed cluster (the 'dask' extra), one clip a "
                              "task: the scheduler's address, e.g. tcp://10.0.0.5:8786; the workers must read "
                              "the clips at the paths given. Without it the clips run one after another here")
    animate.set_defaults(run=cmd_animate_videos)
    return parser


def _say(prog, error) -> None:
    """One line on standard error: ``prog: error: <sentence>``."""
    text = " ".join(str(error).split()) or type(error).__name__
    print(f"{prog}: error: {text}", file=sys.stderr)


def main(argv=None) -> int:
    """Run ``sketchrig``; returns the exit status.

    Input the user can fix (a bad argument or file, a place that cannot be
    written) exits 2 with one sentence on standard error, never a
    traceback; an interrupt exits 130. Anything else is a bug: one sentence
    and status 1 (set ``SKETCHRIG_DEBUG=1`` for the traceback).
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except ArgumentsError as error:
        _say(error.prog, error)
        return 2
    except SystemExit as done:                       # --help
        return done.code if isinstance(done.code, int) else 0
    prog = f"sketchrig {args.command}"
    try:
        return int(args.run(args) or 0)
    except (UsageError, InputError) as error:
        _say(prog, error)
    except OSError as error:
        # A folder that cannot be made or a file that cannot be read or written: the user's to fix.
        where = f" {error.filename}" if error.filename else ""
        _say(prog, f"cannot use{where}: {error.strerror or error}")
    except MemoryError:
        _say(prog, "not enough memory for this input; try fewer --points or --max-frames")
    except KeyboardInterrupt:
        _say(prog, "interrupted")
        return 130
    except Exception as error:  # noqa: BLE001 - never a traceback for input; a bug says so in a sentence
        if os.environ.get("SKETCHRIG_DEBUG"):
            traceback.print_exc()
        _say(prog, f"internal error ({type(error).__name__}: {error}); please report it with the command "
                   f"line (SKETCHRIG_DEBUG=1 shows the traceback)")
        return 1
    return 2
