"""Animating a rig from retargeted curves, frame by frame (paper §4).

Every frame is posed (§3.1, eq. 2 + eq. 3) with the previous frame's pose
as the start, so a face moves continuously and each solve starts near its
answer.

Several curves per frame (lips, brows, lids) are posed *jointly* by
default (``multi="joint"``): one :class:`~sketchrig_nb.posing.PoseProblem`
holds every reference/target pair, their eq. 2 terms add up, and parameters
shared by two curves (a jaw moves both lips) are fitted to both at once.
``multi="sequential"`` instead calls :func:`~sketchrig_nb.posing.pose` once
per pair, each warm-started from the previous pair's result (simpler, and
worse when curves share parameters).

Two anchors, one start. The search starts at the previous frame's pose, but
constraint curves (eq. 3) stay where they are in ``x0`` (the rest pose by
default) and the cleanup stage returns parameters to ``x0``, judging each
parameter by the budget of the curves it moves (``pose(..., anchor=x0)``).
Anchoring at the previous frame instead would freeze constraints at the last
frame and make every parameter stick until its change outgrows the cleanup
threshold (a staircase).

Scale-out. Frames split into chunks of ``chunk_size``; each chunk starts
from ``x0`` at its first frame, so chunks are independent and can run on
any :class:`concurrent.futures.Executor`. Chunk boundaries restart the warm
start: a chunked run equals, in order and value, the serial run *with the
same chunking* (``executor=None``), not the unchunked one.
"""
from __future__ import annotations

import inspect
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from .._validation import InputError, InputTypeError, as_float_array, as_vector
from ..camera import as_camera
from ..posing import PoseProblem, backend, pose
from ..posing.cache import PoseCache
from ..posing.prior import DEFAULT_PRIOR
from ..rigs.base import Rig
from ..rigs.blendshape import BlendShapeRig
from ..surface import SurfaceCurve
from .animation import Animation
from .retargeting import RetargetedCurves

__all__ = ["animate", "frame_job", "pose_frame", "VIDEO_PRIOR"]


# ------------------------------------------------------------ one frame
@dataclass
class _Job:
    """Everything a worker needs to pose frames; plain data, so it pickles."""

    rig: Rig
    camera: object
    references: list
    constraints: tuple
    solver: str
    multi: str
    x_start: np.ndarray
    options: dict = field(default_factory=dict)
    #: The posing kernels the caller poses with ("compiled" or "reference", :mod:`sketchrig_nb.posing.backend`);
    #: every worker poses with them too (:func:`_use_kernels`).
    kernels: str = "reference"


def _use_kernels(kernels):
    """Pose with ``kernels`` ("compiled" or "reference") in this process, if they are not already in use.

    Each process switches from the numpy stand-ins to the compiled kernels
    on its own, and the two agree to rounding, not to the bit, so a worker
    forked before its parent switched would pose slightly differently from
    the parent and from workers forked after it.
    """
    if (kernels == "compiled") != backend.ready():
        try:
            backend.use(kernels)
        except Exception:  # noqa: BLE001 - a worker where numba cannot compile: numpy poses, to rounding the same
            pass


def pose_frame(job, x_previous, targets, lost, cache):
    """Pose one frame from the previous pose: (x, energy, pixel_error, message); raises on failure.

    ``targets``: a list of (n_k, 2) pixels, one per reference; ``lost``: (K,) bool, the curves left
    out. ``animate`` takes this step per frame, the live pipeline (:mod:`~sketchrig_nb.video.live`) too.

    The search starts at ``x_previous``; constraints and cleanup are anchored
    at ``job.x_start`` (``pose(..., anchor=)``), with one cleanup budget per
    reference curve, so a parameter is judged by the curves it moves.
    """
    keep = [k for k in range(len(job.references)) if not lost[k]]
    if not keep:
        return x_previous.copy(), np.nan, np.nan, "every curve lost in this frame: pose carried"
    references, strokes = [job.references[k] for k in keep], [targets[k] for k in keep]
    # A frame's solves are long enough for the prior's eq. 2 alone solve to pay on the second core.
    common = dict({"second_core": True, **job.options}, constraints=job.constraints, solver=job.solver,
                  anchor=job.x_start, cache=cache)
    if job.multi == "sequential":
        x = x_previous
        for reference, stroke in zip(references, strokes):
            # Each pair sets the parameters it searched; the others keep the pairs' before it.
            result = pose(job.rig, job.camera, reference, stroke, x0=x, **common)
            x = x.copy()
            x[result.active] = result.x[result.active]
        # Report the frame's joint eq. 2 + eq. 3 at the sequential answer.
        problem = PoseProblem(job.rig, job.camera, references, strokes, job.constraints, job.x_start,
                              correspondence=job.options.get("correspondence", "reproject"), cache=cache)
        energy, _, pixel_error = problem.summary(x)
        return x, energy, pixel_error, "posed pair by pair"
    result = pose(job.rig, job.camera, references, strokes, x0=x_previous, **common)
    return result.x, result.energy, result.pixel_error, result.message


#: The artist prior ``animate`` poses frames with unless ``prior=`` is given: the default's search
#: (one convex problem, :mod:`sketchrig_nb.posing.artist`) at a quarter of its price. Tracked
#: targets are measurements, not a hand's strokes: a lower price lets small mouth motions through
#: (``benchmarks/bench_video_shapes.py`` and ``bench_grid.py``; the site's benchmarks give the figures).
VIDEO_PRIOR = replace(DEFAULT_PRIOR, price=0.025)

#: The ``pose`` options ``animate`` passes through: its keyword-only ones (read from its
#: signature, so the two never disagree) and ``cleanup``; ``anchor`` and ``cache`` are animate's own.
_OPTIONS = frozenset(name for name, parameter in inspect.signature(pose).parameters.items()
                     if parameter.kind is parameter.KEYWORD_ONLY and name not in ("anchor", "cache")) | {"cleanup"}


def _pose_chunk(job, targets, lost, tick=None):
    """Pose consecutive frames from ``job.x_start``; failures are kept per frame, never raised.

    targets: list over curves of (f, n_k, 2); lost: (f, K). Returns a dict of arrays.
    """
    frames = len(lost)
    _use_kernels(job.kernels)
    out = {"x": np.empty((frames, job.rig.n_params)), "energy": np.full(frames, np.nan),
           "pixel_error": np.full(frames, np.nan), "time": np.zeros(frames), "failed": np.zeros(frames, bool),
           "messages": [""] * frames}
    x = job.x_start.copy()
    f = 0
    try:
        # Every frame poses the same rig, camera, curves and anchor; only the targets change, so
        # what does not depend on them is built once per chunk (the same numbers: same results).
        cache = PoseCache()
        for f in range(frames):
            started = time.perf_counter()
            try:
                x, out["energy"][f], out["pixel_error"][f], out["messages"][f] = pose_frame(
                    job, x, [t[f] for t in targets], lost[f], cache)
            except Exception as error:  # noqa: BLE001 - any solver failure is kept per frame, the run goes on
                out["failed"][f], out["messages"][f] = True, f"{type(error).__name__}: {error}"
            out["x"][f] = x
            out["time"][f] = time.perf_counter() - started
            if tick is not None:
                tick()
    except KeyboardInterrupt:
        # Keep what is posed; the interrupted frame and the rest are marked.
        out["x"][f:], out["failed"][f:] = x, True
        out["messages"][f:] = ["not posed: interrupted"] * (frames - f)
        out["interrupted"] = True
    return out


def _as_inputs(references, targets):
    """(list of SurfaceCurve, list of (F, n_k, 2), lost (F, K), fps or None)."""
    fps = None
    if isinstance(references, SurfaceCurve):
        references = [references]
    if isinstance(references, dict):
        names = list(references)
        if not hasattr(targets, "keys"):
            raise InputTypeError("references is a dict, so targets must map the same names to (F, n, 2) strokes")
        missing = [n for n in names if n not in list(targets.keys())]
        if missing:
            raise InputError(f"no targets for references {missing}")
        strokes = [as_float_array(targets[n], f"targets[{n!r}]") for n in names]
        references = [references[n] for n in names]
        index = [list(targets.keys()).index(n) for n in names]
    else:
        references = list(references)
        if hasattr(targets, "keys"):
            targets_list = list(targets.values())
        elif isinstance(targets, np.ndarray) and targets.ndim == 3:
            targets_list = [targets]                                       # one reference's (F, n, 2)
        else:
            targets_list = list(targets)
        strokes = [as_float_array(t, f"targets[{k}]") for k, t in enumerate(targets_list)]
        index = list(range(len(strokes)))
    if len(strokes) != len(references):
        raise InputError(f"need one target sequence per reference: {len(references)} references, got {len(strokes)}")
    for k, (ref, stroke) in enumerate(zip(references, strokes)):
        if not isinstance(ref, SurfaceCurve):
            raise InputTypeError(f"references[{k}] must be a SurfaceCurve, got {type(ref).__name__}")
        if stroke.ndim != 3 or stroke.shape[2] != 2 or stroke.shape[1] < 2 or not np.all(np.isfinite(stroke)):
            raise InputError(f"targets[{k}] must be finite (F, n, 2) pixels with n >= 2, got shape {stroke.shape}")
    frames = {len(s) for s in strokes}
    if len(frames) != 1:
        raise InputError(f"every target sequence needs the same number of frames, got {sorted(frames)}")
    lost = np.zeros((frames.pop(), len(strokes)), bool)
    if isinstance(targets, RetargetedCurves):
        lost, fps = targets.lost[:, index], targets.fps
    return references, strokes, lost, fps


def animate(rig: Rig, camera, references, targets, constraints=(), x0=None, solver: str = "irls", smoothing=None,
            executor=None, chunk_size: int | None = None, progress: bool = True, multi: str = "joint",
            fps: float | None = None, **pose_kwargs) -> Animation:
    """Pose every frame of retargeted curves (paper §4), warm-starting from the previous frame.

    Parameters
    ----------
    rig, camera : Rig, Camera
        The rig, and the view the reference curves and targets are drawn in.
    references : SurfaceCurve, list or dict of SurfaceCurve
    targets : RetargetedCurves, list of (F, n_k, 2) or dict
        Target strokes per reference per frame (pixels), e.g. from
        :func:`~sketchrig_nb.video.retarget`; matched by name when ``references`` is a dict.
    constraints : sequence of SurfaceCurve
        Held where they are in ``x0`` (eq. 3), in every frame.
    x0 : (d,) float, optional
        The pose of the retargeting's reference frame (rest by default): every frame's anchor
        and every chunk's start, so a frame's pose does not depend on the frames before it.
    solver : {"irls", "simplex"}
    smoothing : None, float or dict
        Off by default; a Gaussian sigma in frames or :func:`smooth_poses` options; clipped to the bounds.
    executor : concurrent.futures.Executor, optional
        Pose chunks on it (a process or thread pool, a Dask client's ``get_executor()``).
    chunk_size : int, optional
        Frames per chunk (about four chunks a worker by default). Serial and executor runs with the
        same chunks agree exactly: every chunk poses with the caller's kernels (``animate`` waits for
        the compiled ones to load rather than switch mid-run).
    progress : bool
        A tqdm.auto bar (frames serially, chunks on an executor).
    multi : {"joint", "sequential"}
        How several references per frame are posed (module docstring).
    fps : float, optional
        Frame rate; taken from ``targets`` when it is RetargetedCurves, else 25.
    **pose_kwargs
        As for :func:`~sketchrig_nb.posing.pose` (``cleanup``, ``tol``, ``active``, ...); ``prior``
        is :data:`VIDEO_PRIOR` (the default's, at a quarter of its price) unless given.

    Returns
    -------
    Animation
        A failing frame is marked in ``failed``, its error in ``messages``, and carries the previous
        pose; KeyboardInterrupt ends the run early, keeping the frames posed so far.
    """
    if not isinstance(rig, Rig):
        raise InputTypeError(f"rig must be a Rig, got {type(rig).__name__}")
    camera = as_camera(camera)
    if multi not in ("joint", "sequential"):
        raise InputError(f"multi must be 'joint' or 'sequential', got {multi!r}")
    if solver not in ("irls", "simplex"):
        raise InputError(f"solver must be 'irls' or 'simplex', got {solver!r}")
    if set(pose_kwargs) - _OPTIONS:
        raise InputTypeError(f"unknown options {sorted(set(pose_kwargs) - _OPTIONS)}; animate takes {sorted(_OPTIONS)}")
    references, strokes, lost, target_fps = _as_inputs(references, targets)
    job = frame_job(rig, camera, references, constraints, x0, solver=solver, multi=multi, **pose_kwargs)
    frames = len(lost)
    chunks = _chunks(frames, chunk_size, executor)
    results = _run(job, strokes, lost, chunks, executor, progress)
    animation = _assemble(results, chunks, rig, lost, fps or target_fps or 25.0)
    if smoothing is not None:
        options = {"sigma": float(smoothing)} if np.isscalar(smoothing) else dict(smoothing)
        animation = animation.smoothed(bounds=rig.bounds, **options)
    return animation


def frame_job(rig: Rig, camera, references, constraints=(), x0=None, *, solver: str = "irls", multi: str = "joint",
              **pose_kwargs) -> _Job:
    """Everything that poses one frame after another from the same curves, checked and built once.

    ``animate`` poses its chunks with it, and the live pipeline
    (:mod:`~sketchrig_nb.video.live`) each frame as it comes, so both pose a
    frame the same way: the compiled kernels (waited for, never switched to
    mid-run), :data:`VIDEO_PRIOR` unless ``prior=`` is given, the anchor
    ``x0`` (rest by default), and a blend-shape rig cut down to the curves'
    vertices (:func:`_compact`). Parameters as :func:`animate`'s; references
    a list of SurfaceCurve. Raises for curves off the rig or ``x0`` off its bounds.
    """
    constraints = tuple(constraints)
    for k, curve in enumerate([*references, *constraints]):
        if not isinstance(curve, SurfaceCurve):
            raise InputTypeError(f"constraints must be SurfaceCurves, got {type(curve).__name__}")
        if curve.corners.max() >= rig.n_vertices:
            raise InputError(f"curve {k} refers to vertex {curve.corners.max()} but the rig has {rig.n_vertices}")
    x_start = rig.rest.copy() if x0 is None else as_vector(x0, rig.n_params, "x0")
    if np.any(x_start < rig.bounds[:, 0]) or np.any(x_start > rig.bounds[:, 1]):
        raise InputError("x0 must lie within the rig's bounds")
    posed_rig, references, constraints = _compact(rig, list(references), constraints)
    # One set of kernels for every frame and worker: wait for the compiled ones (from numba's disk
    # cache, or compiled the first time on a machine) rather than switch to them mid-run.
    backend.warm_up_in_background().join()
    return _Job(posed_rig, camera, references, constraints, solver, multi, x_start,
                {"prior": VIDEO_PRIOR, **pose_kwargs} if solver == "irls" else dict(pose_kwargs),
                "compiled" if backend.ready() else "reference")


def _compact(rig, references, constraints):
    """For a blend-shape rig: the same rig over only the vertices under the curves.

    Posing only ever evaluates those vertices, and the rig travels to every
    worker, so a 26,719-vertex face shrinks to a few hundred vertices in
    transit. The gathered values are the very same numbers, so serial and
    executor runs (both use it) agree exactly. Other rigs are sent whole.
    """
    if not isinstance(rig, BlendShapeRig):
        return rig, references, constraints
    curves = [*references, *constraints]
    ids = np.unique(np.concatenate([c.vertex_ids for c in curves]))
    if len(ids) < 3:
        return rig, references, constraints
    faces = np.array([[0, 1, 2]])                        # a placeholder: posing never draws
    compact = BlendShapeRig(rig.rest_vertices[ids], rig.deltas[:, ids], faces, rig.names, rig.bounds)
    moved = [SurfaceCurve(np.searchsorted(ids, c.corners), c.barycentric) for c in curves]
    return compact, moved[:len(references)], tuple(moved[len(references):])


def _chunks(frames, chunk_size, executor):
    if chunk_size is None:
        workers = getattr(executor, "_max_workers", None) or 4
        chunk_size = frames if executor is None else max(1, -(-frames // (4 * workers)))
    if int(chunk_size) != chunk_size or chunk_size < 1:
        raise InputError(f"chunk_size must be a whole number >= 1, got {chunk_size}")
    return [(s, min(s + int(chunk_size), frames)) for s in range(0, frames, int(chunk_size))]


def _run(job, strokes, lost, chunks, executor, progress):
    """Results per chunk, in order; a chunk that could not run is returned as failed frames."""
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(lost) if executor is None else len(chunks), desc="posing",
                   unit="frame" if executor is None else "chunk")
    results = [None] * len(chunks)
    try:
        if executor is None:
            for i, (s, e) in enumerate(chunks):
                results[i] = _pose_chunk(job, [t[s:e] for t in strokes], lost[s:e],
                                         None if bar is None else bar.update)
                if results[i].get("interrupted"):
                    warnings.warn(f"animate interrupted at frame {s + int(np.argmax(results[i]['failed']))}: "
                                  "the frames posed so far are kept, the rest are marked failed", stacklevel=2)
                    break
        else:
            futures = [executor.submit(_pose_chunk, job, [t[s:e] for t in strokes], lost[s:e]) for s, e in chunks]
            try:
                for i, future in enumerate(futures):
                    try:
                        results[i] = future.result()
                    except Exception as error:  # noqa: BLE001 - a dead worker or unpicklable job: keep the rest
                        results[i] = _not_posed(job, chunks[i], f"chunk failed: {type(error).__name__}: {error}")
                    if bar is not None:
                        bar.update()
            except KeyboardInterrupt:
                for future in futures:
                    future.cancel()
                warnings.warn("animate interrupted: the chunks posed so far are kept, the rest are marked failed",
                              stacklevel=2)
    finally:
        if bar is not None:
            bar.close()
    return [r if r is not None else _not_posed(job, c, "not posed: interrupted") for r, c in zip(results, chunks)]


def _not_posed(job, chunk, message):
    frames = chunk[1] - chunk[0]
    return {"x": np.repeat(job.x_start[None], frames, axis=0), "energy": np.full(frames, np.nan),
            "pixel_error": np.full(frames, np.nan), "time": np.zeros(frames), "failed": np.ones(frames, bool),
            "messages": [message] * frames}


def _assemble(results, chunks, rig, lost, fps):
    def join(key):
        return np.concatenate([r[key] for r in results]) if results else np.zeros(0)
    x = np.vstack([r["x"] for r in results]) if results else np.zeros((0, rig.n_params))
    messages = [m for r in results for m in r["messages"]]
    return Animation(x, join("energy"), join("pixel_error"), join("time"), rig.names, fps, join("failed"),
                     lost.any(axis=1), messages, [s for s, _ in chunks])
