"""``sketchrig animate CLIP...``: many clips, one folder a clip, one after another or on a dask cluster."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ._common import UsageError, _check_out
from .animate import _animate_rig, _video_options, cmd_animate

#: Seconds to wait for a dask scheduler named by ``--scheduler``.
CONNECT_SECONDS = 30


def cmd_animate_videos(args) -> int:
    """One clip without ``--scheduler``: :func:`cmd_animate`; else :func:`cmd_animate_clips`."""
    if len(args.video) == 1 and args.scheduler is None:
        args.video = args.video[0]
        return cmd_animate(args)
    return cmd_animate_clips(args)


def cmd_animate_clips(args) -> int:
    """Animate every clip into ``OUT/<clip>/``; a clip that fails is reported and the others are written."""
    from ..video.batch import animate_clips

    if args.curves is not None:
        raise UsageError("--curves holds curves drawn on one clip's frame 0: give a single clip (without "
                         "--scheduler), or leave --curves out and the detector places them on every clip")
    out = Path(args.out or ".")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file; with several clips it is the folder that holds one folder a clip")
    _check_out(out)
    rig, _ = _animate_rig(args)
    options = _video_options(args)
    try:
        if args.scheduler is None:
            results = animate_clips(args.video, rig, out, max_frames=args.max_frames, **options)
        else:
            with _connect(args.scheduler) as client:
                results = animate_clips(args.video, rig, out, executor=client.get_executor(),
                                        max_frames=args.max_frames, **options)
    except ImportError as error:
        raise UsageError(str(error)) from None
    except ValueError as error:
        raise UsageError(str(error)) from None
    return _report(results)


def _connect(address):
    """A dask.distributed Client of the scheduler at ``address``, or a UsageError saying why not."""
    try:
        from distributed import Client
    except ImportError:
        raise UsageError("--scheduler needs dask.distributed: pip install 'sketchrig_nb[dask]'") from None
    try:
        return Client(address, timeout=CONNECT_SECONDS)
    except (OSError, ValueError, TypeError) as error:
        raise UsageError(f"cannot reach the dask scheduler at {address}: {error}") from None


def _report(results) -> int:
    """Print a line a clip; raise a UsageError naming how many failed (after the others were written)."""
    for result in results:
        if result.ok:
            print(f"{result.video}: {result.animation}; mean {np.nanmean(result.animation.pixel_error):.2f} px; "
                  f"wrote {result.out}/ ({result.seconds:.1f} s)")
        else:
            print(f"{result.video}: failed: {result.error}", file=sys.stderr)
    failed = sum(not r.ok for r in results)
    if failed:
        raise UsageError(f"{failed} of {len(results)} clips failed (listed above); the others were written")
    return 0
