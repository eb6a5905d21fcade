"""What every ``sketchrig`` command shares: reading its input files and checking its arguments."""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np


class UsageError(Exception):
    """Input the user can fix; reported as one line, exit status 2."""


#: Largest JSON input file (strokes, curves, cameras) read, bytes: a drawn stroke is a few KiB.
MAX_JSON_BYTES = 64 * 2**20


def _input_file(path, what) -> Path:
    """``path`` as a Path, checked to be a readable regular file (not a folder, FIFO or device)."""
    path = Path(path)
    if not path.exists():
        raise UsageError(f"{what} file {path} does not exist")
    if path.is_dir():
        raise UsageError(f"{what} file {path} is a folder; give the file inside it")
    if not path.is_file():
        raise UsageError(f"{what} file {path} is not a regular file (a pipe or a device?)")
    return path


def _read_json(path, what):
    path = _input_file(path, what)
    if path.stat().st_size > MAX_JSON_BYTES:
        raise UsageError(f"{what} file {path} holds {path.stat().st_size / 2**20:.0f} MiB, more than the "
                         f"{MAX_JSON_BYTES // 2**20} MiB a {what} file may")
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        reason = getattr(error, "strerror", None) or error
        raise UsageError(f"{what} file {path} is not valid JSON: {reason}") from None


_POLYLINE_FORM = "a JSON list of at least two [x, y] pixel pairs, e.g. [[100, 200], [140, 205]]"


def _not_a_pair(data):
    """A phrase for the first entry of a JSON list that is not an [x, y] pair of numbers, or None."""
    for i, entry in enumerate(data):
        numbers = isinstance(entry, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                  for v in entry)
        if not numbers or len(entry) != 2:
            shown = json.dumps(entry)
            return f"entry {i} is {shown if len(shown) <= 40 else shown[:37] + '...'}, not an [x, y] pair of numbers"
    return None


def _as_polyline(data, what):
    """A JSON list of [x, y] pixel pairs as an (n, 2) float64 array; UsageError saying what arrived."""
    from .._validation import InputError, as_stroke

    if not isinstance(data, list):
        kind = {dict: "an object", str: "a string", bool: "true or false", type(None): "nothing"}.get(
            type(data), "a number")
        raise UsageError(f"{what} must be {_POLYLINE_FORM}; it is {kind}")
    wrong = _not_a_pair(data)
    if wrong is not None:
        raise UsageError(f"{what} must be {_POLYLINE_FORM}; its {wrong}")
    try:
        return as_stroke(data, what)
    except InputError as error:
        raise UsageError(f"{error}; write it as {_POLYLINE_FORM}") from None


def _read_stroke(path, what):
    """A stroke file: a JSON list of [x, y] pixels (or {"points": [...]})."""
    data = _read_json(path, what)
    if isinstance(data, dict) and ("points" in data or "stroke" in data):
        data = data.get("points", data.get("stroke"))
    return _as_polyline(data, f"the {what} stroke in {path}")


def _read_camera(path, width=None, height=None):
    from ..camera import Camera
    from ..datasets import demo_camera

    if path is None:
        return demo_camera(width or 640, height or 480)
    data = _read_json(path, "camera")
    expected = sorted(demo_camera().to_dict())
    if not isinstance(data, dict):
        raise UsageError(f"camera file {path} must hold a JSON object with {expected} (Camera.to_dict()), "
                         f"got a {type(data).__name__}")
    unknown = sorted(set(data) - set(expected))
    if unknown:
        raise UsageError(f"camera file {path} holds {unknown}, which a camera has not; a camera file "
                         f"(Camera.to_dict(), `sketchrig export-demo-rig` writes one) holds {expected}")
    try:
        return Camera.from_dict(data)
    except (TypeError, ValueError, KeyError, OverflowError) as error:
        raise UsageError(f"camera file {path} is not a camera: {error}") from None


def _load_rig(path):
    from ..io import load_rig

    path = Path(path)
    base = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    if path.is_dir():
        raise UsageError(f"rig {path} is a folder; give its rig.json (written by `sketchrig export-demo-rig` "
                         f"or io.save_rig)")
    if not base.with_suffix(".json").is_file():
        raise UsageError(f"rig file {base.with_suffix('.json')} does not exist (write one with "
                         f"`sketchrig export-demo-rig DIR` or io.save_rig)")
    try:
        return load_rig(base)
    except (OSError, ValueError, TypeError, KeyError, MemoryError) as error:
        raise UsageError(f"cannot read the rig {base}: {error}") from None


def _write_json(path, data):
    path = Path(path)
    path.parent.mkdir(exist_ok=True)               # _check_out checked that its parent exists
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def _probe_writable(folder: Path, what, path) -> None:
    """Refuse a folder we cannot create files in (read-only, no permission), by trying."""
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise UsageError(f"{what} {path}: cannot write in {folder}: {error.strerror or error}") from None


def _output_folder(folder, what="--out", path=None) -> Path:
    """The folder outputs go to, checked before any work: it exists, or only it is missing.

    ``--out`` creates at most its last folder: ``--out /nonexistent/dir/x``
    is refused rather than creating folders at the root.

    Parameters
    ----------
    folder : Path
        Where the files will be written (made later with ``mkdir`` of one level).
    what : str
        The option's name, for the message.
    path : str, optional
        What the user gave, for the message (``folder`` by default).

    Returns
    -------
    Path

    Raises
    ------
    UsageError
        When ``folder`` or its parent is a file, its parent is missing, or it cannot be written.
    """
    folder, path = Path(folder), folder if path is None else path
    if folder.is_dir():
        _probe_writable(folder, what, path)
        return folder
    for place in (folder, folder.parent):
        if place.exists() and not place.is_dir():
            raise UsageError(f"{what} {path} lies under {place}, which is a file, not a folder")
    if not folder.parent.is_dir():
        raise UsageError(f"{what} {path}: the folder {folder.parent} does not exist; make it first "
                         f"(only the last folder of {what} is created)")
    _probe_writable(folder.parent, what, path)
    return folder


def _check_out(path, what="--out"):
    """An output stem (``--out``, a path without extension): checked as :func:`_output_folder` checks its folder.

    Returns
    -------
    Path
        The stem, its ``.json``/``.png``/``.npz`` suffix dropped.
    """
    out = Path(path)
    if out.is_dir() or str(path).endswith(("/", "\\")):
        raise UsageError(f"{what} {path} is a folder; give a path without extension inside it, "
                         f"e.g. {out / 'result'}")
    _output_folder(out.parent, what, path)
    return out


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
