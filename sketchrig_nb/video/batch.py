"""Many clips, one rig: :func:`animate_video` on every clip of a corpus, on any executor (paper §4).

A whole clip is the unit of work: each clip is read and animated where the
executor runs it, and only its :class:`~sketchrig_nb.video.Animation` (a few
kilobytes) comes back; its files are written by the caller, one folder a
clip (:func:`write_animation`). Any :class:`concurrent.futures.Executor`
works; for many machines use dask.distributed's (the ``dask`` extra)::

    from distributed import Client
    with Client("tcp://scheduler:8786") as client:
        results = animate_clips(paths, rig, "out", executor=client.get_executor())

With a dask executor the rig is scattered to the cluster once and every task
refers to it; other executors get it with every task. Workers must be able
to read the clips at the paths given (a shared file system on a cluster).
A clip that fails is reported in its :class:`ClipResult` and the others go on.
"""
from __future__ import annotations

import time
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path

from .._validation import InputError, InputTypeError
from ..rigs.blendshape import BlendShapeRig
from ..rigs.sketch import SketchRig
from .animation import Animation

__all__ = ["ClipResult", "animate_clips", "write_animation", "clip_folders"]


@dataclass
class ClipResult:
    """What became of one clip in :func:`animate_clips`.

    Attributes
    ----------
    video : str
        The clip's path, as given.
    out : Path
        Its output folder.
    animation : Animation or None
        None when the clip failed.
    files : list of Path
        The files written (empty when the clip failed).
    error : str or None
        A sentence saying why the clip failed; None when it was animated.
    seconds : float
        Wall seconds of reading and animating the clip where it ran (0 when it failed).
    """

    video: str
    out: Path
    animation: Animation | None = None
    files: list = field(default_factory=list)
    error: str | None = None
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True when the clip was animated and its files written."""
        return self.error is None


def write_animation(out, rig, animation) -> list:
    """Write an animation as ``sketchrig animate`` does: ``out.json`` + ``.npz``, ``.csv`` and ``.glb``.

    Parameters
    ----------
    out : str or Path
        The output path without extension; its folder is made when missing.
    rig : Rig
        The animated rig; the ``.glb`` (its mesh with the animation as morph
        target weights) is written for the rigs glTF can carry: blend shapes,
        and a SketchRig as its deformers' full strokes
        (:func:`~sketchrig_nb.gltf.export_glb`).
    animation : Animation

    Returns
    -------
    list of Path
        The files written.
    """
    from ..gltf import export_glb

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    animation.save(out)
    animation.to_csv(out.with_suffix(".csv"))
    written = [out.with_suffix(".json"), out.with_suffix(".npz"), out.with_suffix(".csv")]
    if isinstance(rig, (BlendShapeRig, SketchRig)):
        written.append(Path(export_glb(out.with_suffix(".glb"), rig, animation)))
    return written


def clip_folders(videos) -> list:
    """One distinct folder name per clip: the file's stem, led by its parent folders where stems repeat.

    Parameters
    ----------
    videos : sequence of str or Path

    Returns
    -------
    list of str
        ``["one", "two"]`` for ``a/one.mpg, b/two.mpg``;
        ``["s1_talk", "s2_talk"]`` for ``s1/talk.mpg, s2/talk.mpg``.
    """
    paths = [Path(v).absolute() for v in videos]
    names = [p.stem for p in paths]
    depth = 0
    while len(set(names)) < len(names) and depth < max(len(p.parts) for p in paths):
        depth += 1
        names = ["_".join([*p.parent.parts[-depth:], p.stem]).lstrip("/_") for p in paths]
    if len(set(names)) < len(names):
        names = [f"{n}_{k}" for k, n in enumerate(names)]
    return names


def animate_clips(videos, rig, out_folder, executor=None, max_frames: int | None = None, progress: bool = False,
                  **animate_video_options) -> list:
    """Animate a rig from many clips, one output folder a clip; a clip that fails does not stop the rest.

    Parameters
    ----------
    videos : sequence of str or Path
        Video files (any format OpenCV reads). Each is read where its task
        runs, so with a cluster every worker must reach it at that path.
    rig : Rig
        A face, as for :func:`~sketchrig_nb.video.animate_video`. Its 68
        landmark vertices are found once here when it has none
        (:func:`~sketchrig_nb.video.rig_landmarks`) and sent
        with it, so no worker looks for them again.
    out_folder : str or Path
        Clip ``name.mpg`` is written to ``out_folder/name/name.json`` (+ ``.npz``,
        ``.csv``, ``.glb``, as :func:`write_animation`); names that repeat
        are told apart by their parent folders (:func:`clip_folders`).
    executor : concurrent.futures.Executor or distributed.Client, optional
        Runs one clip a task: a process pool, or dask.distributed's
        ``Client.get_executor()`` (a ``Client`` is taken as its executor),
        on which the rig is scattered once. None: the clips run one after
        another in this process.
    max_frames : int, optional
        Read at most this many frames of each clip (:func:`~sketchrig_nb.video.read_video`).
    progress : bool
        A tqdm.auto bar over the clips.
    **animate_video_options
        Passed to :func:`~sketchrig_nb.video.animate_video` for every clip
        (``curves``, ``camera``, ``head_motion``, ``solver``, ...).

    Returns
    -------
    list of ClipResult
        One per clip, in the order given.

    Raises
    ------
    ValueError
        For no clips, or a rig the detector finds no face on (before any clip runs).
    TypeError
        For ``video=``, ``landmarks=`` or ``progress=`` among the options (they belong to one clip).
    """
    videos = [str(v) for v in ([videos] if isinstance(videos, (str, Path)) else videos)]
    if not videos:
        raise InputError("videos must name at least one clip, got none")
    for key in ("video", "landmarks", "progress"):
        if key in animate_video_options:
            raise InputTypeError(f"{key}= belongs to one clip; animate_clips takes clips, not {key}=")
    options = dict(animate_video_options)
    if options.get("landmark_vertices") is None:
        from .auto import rig_landmarks

        options["landmark_vertices"] = rig_landmarks(rig)
    out_folder = Path(out_folder)
    outs = [out_folder / name / name for name in clip_folders(videos)]
    results = [ClipResult(video, out.parent) for video, out in zip(videos, outs)]
    bar = _bar(len(videos)) if progress else None
    try:
        for index, outcome in _run(videos, rig, executor, max_frames, options):
            _finish(results[index], outs[index], rig, outcome)
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    return results


def _bar(total):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="clips", unit="clip")


def _run(videos, rig, executor, max_frames, options):
    """Yield (clip index, (animation, seconds) or the exception it raised), as clips finish."""
    executor = executor.get_executor() if hasattr(executor, "get_executor") else executor
    absolute = [str(Path(v).absolute()) for v in videos]
    if executor is None:
        for index, video in enumerate(absolute):
            try:
                yield index, _animate_clip(video, rig, max_frames, options)
            except Exception as error:  # noqa: BLE001 - a clip that fails is reported; the rest go on
                yield index, error
        return
    sent = _send(rig, executor)
    futures = {executor.submit(_animate_clip, video, sent, max_frames, options): index
               for index, video in enumerate(absolute)}
    for future in as_completed(futures):
        try:
            yield futures[future], future.result()
        except Exception as error:  # noqa: BLE001 - a clip (or its worker) that fails is reported
            yield futures[future], error


def _send(rig, executor):
    """The rig as tasks take it: scattered once on a dask executor's cluster, else the rig itself."""
    client = getattr(executor, "_client", None)          # distributed.client.ClientExecutor
    if client is None or not hasattr(client, "scatter"):
        return rig
    return client.scatter(rig, broadcast=False, hash=False)


def _animate_clip(video, rig, max_frames, options):
    """(Animation, wall seconds) of one clip; runs on the executor's worker."""
    from .auto import animate_video
    from .reading import read_video

    start = time.perf_counter()
    animation = animate_video(read_video(video, max_frames=max_frames), rig, **options).animation
    return animation, time.perf_counter() - start


def _finish(result, out, rig, outcome):
    """Fill a ClipResult from its outcome, writing the animation's files."""
    if isinstance(outcome, BaseException):
        result.error = _sentence(outcome)
        return
    animation, seconds = outcome
    try:
        result.files = write_animation(out, rig, animation)
    except (OSError, ValueError) as error:
        result.error = f"cannot write {out}: {_sentence(error)}"
        return
    result.animation, result.seconds = animation, seconds


def _sentence(error) -> str:
    """The error as one line: its own message for input a user can fix, led by its type for anything else."""
    text = " ".join(str(error).split())
    if isinstance(error, (ValueError, OSError, ImportError)) and text:
        return text
    return f"{type(error).__name__}: {text}" if text else type(error).__name__
