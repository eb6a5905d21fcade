"""What every ``sketchrig`` command shares: reading its input files and checking its arguments."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


class UsageError(Exception):
    """Input the user can fix; reported as one line, exit status 2."""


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
    from ..camera import Camera
    from ..datasets import demo_camera

    if path is None:
        return demo_camera(width or 640, height or 480)
    data = _read_json(path, "camera")
    try:
        return Camera.from_dict(data)
    except (TypeError, ValueError, KeyError) as error:
        raise UsageError(f"camera file {path} is not a Camera.to_dict() record: {error}") from None


def _load_rig(path):
    from ..io import load_rig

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
