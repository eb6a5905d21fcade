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
parameter by the budget of the curves it moves. ``pose`` ties both to its
start; for animation that would freeze constraints at the last frame and
make every parameter stick until its change outgrows the cleanup threshold
(a staircase).

Scale-out. Frames split into chunks of ``chunk_size``; each chunk starts
from ``x0`` at its first frame, so chunks are independent and can run on
any :class:`concurrent.futures.Executor`. Chunk boundaries restart the warm
start: a chunked run equals, in order and value, the serial run *with the
same chunking* (``executor=None``), not the unchunked one.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._validation import as_vector
from .camera import Camera
from .io import atomic_write, load_bundle, save_bundle
from .curves import polyline_length
from .posing import DEFAULT_CLEANUP_THRESHOLD, PoseProblem, pose
from .retarget import RetargetedCurves
from .rigs.base import Rig
from .rigs.blendshape import BlendShapeRig
from .solvers import downhill_simplex, solve_box_qp
from .surface import SurfaceCurve

__all__ = ["Animation", "animate", "smooth_poses"]


# -------------------------------------------------------------- Animation
@dataclass
class Animation:
    """One rig parameter vector per video frame.

    Attributes
    ----------
    x : (F, d) float64
        Poses (smoothed when ``smoothing`` is set; the raw poses are then in
        ``x_raw``).
    energy : (F,) float64
        Eq. 2 + eq. 3 of each raw pose (world units); NaN where no pose was
        solved.
    pixel_error : (F,) float64
        Mean image distance (pixels) of posed reference points to targets.
    time : (F,) float64
        Seconds spent posing each frame.
    names : tuple of d str
    fps : float
    failed : (F,) bool
        Frames whose solve raised; they carry the previous pose.
    lost : (F,) bool
        Frames in which at least one tracked curve was lost (those curves
        were left out of the frame's problem; all lost: pose carried).
    messages : tuple of F str
        Solver message or the error text, per frame.
    chunk_starts : tuple of int
        First frame of every chunk (warm starts restart there).
    """

    x: np.ndarray
    energy: np.ndarray
    pixel_error: np.ndarray
    time: np.ndarray
    names: tuple
    fps: float = 25.0
    failed: np.ndarray = None
    lost: np.ndarray = None
    messages: tuple = ()
    chunk_starts: tuple = (0,)
    x_raw: np.ndarray | None = None
    smoothing: dict | None = None

    def __post_init__(self):
        self.x = np.asarray(self.x, dtype=np.float64)
        frames = len(self.x)
        for name in ("energy", "pixel_error", "time"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.float64).reshape(frames))
        for name in ("failed", "lost"):
            value = getattr(self, name)
            setattr(self, name, np.zeros(frames, bool) if value is None else np.asarray(value, bool).reshape(frames))
        self.names = tuple(str(n) for n in self.names)
        self.messages = tuple(self.messages) if self.messages else ("",) * frames
        self.chunk_starts = tuple(int(c) for c in self.chunk_starts)
        if self.x.ndim != 2 or self.x.shape[1] != len(self.names):
            raise ValueError(f"x must be (F, {len(self.names)}), got shape {self.x.shape}")

    @property
    def n_frames(self) -> int:
        return len(self.x)

    @property
    def times(self) -> np.ndarray:
        """(F,) seconds of each frame in the video: frame / fps."""
        return np.arange(self.n_frames) / self.fps

    def parameter(self, name) -> np.ndarray:
        """(F,) values of one parameter, by name."""
        return self.x[:, self.names.index(name)]

    def frame_vertices(self, rig: Rig, frame: int) -> np.ndarray:
        """(V, 3) posed vertices of ``rig`` at ``frame`` (for playback)."""
        if tuple(rig.names) != self.names:
            raise ValueError("this animation was made for a rig with other parameter names")
        return rig.deform(self.x[int(frame)])

    def smoothed(self, bounds=None, **options) -> "Animation":
        """A copy with :func:`smooth_poses` applied to the raw poses."""
        raw = self.x if self.x_raw is None else self.x_raw
        copy = Animation(**{**self.__dict__})
        copy.x_raw, copy.smoothing = raw.copy(), dict(options)
        copy.x = smooth_poses(raw, bounds=bounds, **options)
        return copy

    def __repr__(self):
        solved = int((~self.failed).sum())
        return (f"Animation({self.n_frames} frames x {len(self.names)} parameters at {self.fps:g} fps, "
                f"{solved} posed, {int(self.failed.sum())} failed, {int(self.lost.sum())} with lost curves)")

    # ---------------------------------------------------------------- files
    def save(self, path):
        """Write path.json + path.npz (no pickle); :meth:`load` restores it exactly."""
        arrays = {k: getattr(self, k) for k in ("x", "energy", "pixel_error", "time", "failed", "lost")}
        if self.x_raw is not None:
            arrays["x_raw"] = self.x_raw
        meta = {"names": list(self.names), "fps": self.fps, "messages": list(self.messages),
                "chunk_starts": list(self.chunk_starts), "smoothing": self.smoothing}
        return save_bundle(path, "animation", meta, arrays)

    @classmethod
    def load(cls, path) -> "Animation":
        meta, arrays = load_bundle(path, "animation")
        return cls(arrays["x"], arrays["energy"], arrays["pixel_error"], arrays["time"], meta["names"], meta["fps"],
                   arrays["failed"], arrays["lost"], meta["messages"], meta["chunk_starts"], arrays.get("x_raw"),
                   meta.get("smoothing"))

    def to_csv(self, path):
        """Per-frame parameters as CSV: header ``frame,time_s,<names...>``, one row per frame."""
        lines = [",".join(["frame", "time_s", *self.names])]
        for f, (t, row) in enumerate(zip(self.times, self.x)):
            lines.append(",".join([str(f), f"{t:.6g}", *(f"{v:.9g}" for v in row)]))
        text = ("\n".join(lines) + "\n").encode()
        atomic_write(path, lambda stream: stream.write(text))
        return path


def smooth_poses(x, method: str = "gaussian", sigma: float = 1.0, window: int = 7, order: int = 2,
                 bounds=None) -> np.ndarray:
    """Temporal smoothing of poses (F, d), each parameter on its own.

    Parameters
    ----------
    method : {"gaussian", "savgol"}
        A Gaussian of ``sigma`` frames, or a Savitzky-Golay filter of
        ``window`` frames (odd; shortened to fit) and polynomial ``order``.
        Ends are handled by repeating the edge (Gaussian) or fitting the
        end window (Savitzky-Golay), so a still start stays still.
    bounds : (d, 2) float, optional
        The result is clipped into them (smoothing can overshoot).
    """
    from scipy.ndimage import gaussian_filter1d
    from scipy.signal import savgol_filter

    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"x must be (F, d) poses, got shape {x.shape}")
    if method == "gaussian":
        if not sigma > 0:
            raise ValueError(f"sigma must be > 0 frames, got {sigma}")
        result = gaussian_filter1d(x, float(sigma), axis=0, mode="nearest")
    elif method == "savgol":
        window = min(int(window), len(x) if len(x) % 2 else len(x) - 1)
        if window <= order:
            return x.copy()
        result = savgol_filter(x, window, int(order), axis=0, mode="interp")
    else:
        raise ValueError(f"method must be 'gaussian' or 'savgol', got {method!r}")
    if bounds is not None:
        bounds = np.asarray(bounds, dtype=np.float64)
        result = np.clip(result, bounds[:, 0], bounds[:, 1])
    return result


# ------------------------------------------------------------ one frame
@dataclass
class _Job:
    """Everything a worker needs to pose frames; plain data, so it pickles.

    ``budgets`` (K,) and ``moves`` (K, d) are the per-pair cleanup budgets
    (threshold x reference length x points, at ``x_start``) and which
    parameters move each pair's curves; they do not change from frame to
    frame, so they are computed once.
    """

    rig: Rig
    camera: object
    references: list
    constraints: tuple
    solver: str
    multi: str
    x_start: np.ndarray
    options: dict = field(default_factory=dict)
    budgets: np.ndarray = None
    moves: np.ndarray = None

    def __post_init__(self):
        threshold = self.options.get("cleanup_threshold", DEFAULT_CLEANUP_THRESHOLD)
        vertices = self.rig.deform(self.x_start)
        self.budgets = np.array([threshold * max(polyline_length(r.points(vertices)), 1e-12) * len(r)
                                 for r in self.references])
        self.moves = np.stack([self.rig.influence(r.vertex_ids) > 0 for r in self.references])


class _Objective:
    """A PoseProblem's eq. 2 + eq. 3 plus pose()'s optional regularisation towards the rest pose."""

    def __init__(self, problem, rest, l2, l1):
        self.problem, self.rest, self.l2, self.l1 = problem, rest, float(l2), float(l1)
        self.weights, self.affine = problem.weights, problem.affine
        self.floor = 1e-9 * problem.scale

    def residuals(self, x, active):
        return self.problem.residuals(x, active)

    def penalties(self, poses):
        z = np.atleast_2d(poses) - self.rest
        return self.l2 * np.einsum("md,md->m", z, z) + self.l1 * np.abs(z).sum(axis=1)

    def energies(self, poses):
        return self.problem.energies(poses) + self.penalties(poses)

    def regularise(self, hessian, gradient, x, active):
        """The regularisation's majoriser; |z| >= 0.01 in it, so a parameter at rest can still leave."""
        if self.l2 == 0 and self.l1 == 0:
            return hessian, gradient
        z = x[active] - self.rest[active]
        diagonal = 2 * self.l2 + self.l1 / np.maximum(np.abs(z), 1e-2)
        return hessian + np.diag(diagonal), gradient + diagonal * z


def _irls(objective, x, lo, hi, active, tol, max_iterations):
    """IRLS on eq. 2 + eq. 3 with Levenberg-Marquardt damping, as :func:`~sketchrig_nb.posing.pose` does.

    Own copy because animation needs the search to start at the previous
    frame while constraints and cleanup refer to the rest pose; ``pose``
    ties both to ``x0``.
    """
    weights = objective.weights
    residual, jac = objective.residuals(x, active)
    norms = np.linalg.norm(residual, axis=1)
    value = float(weights @ norms) + objective.penalties(x)[0]
    damping = 0.0
    for _ in range(max_iterations):
        flat = jac.reshape(-1, jac.shape[2])
        wflat = np.repeat(weights / np.maximum(norms, objective.floor), 3)
        hessian, gradient = objective.regularise(flat.T @ (flat * wflat[:, None]),
                                                 flat.T @ (wflat * residual.reshape(-1)), x, active)
        hessian[np.diag_indices_from(hessian)] += 1e-12 * (np.trace(hessian) + 1e-300)
        while True:
            step = solve_box_qp(hessian + damping * np.diag(np.diag(hessian)), gradient,
                                lo[active] - x[active], hi[active] - x[active])
            trial = x.copy()
            trial[active] = np.clip(x[active] + step, lo[active], hi[active])
            new_residual, new_jac = objective.residuals(trial, active)
            new_norms = np.linalg.norm(new_residual, axis=1)
            new_value = float(weights @ new_norms) + objective.penalties(trial)[0]
            if objective.affine or new_value <= value or damping > 1e6:
                damping = damping / 4 if damping > 1e-6 else 0.0
                break
            damping = max(damping * 8, 1e-3)
        gain = value - new_value
        if new_value <= value:
            x, value, residual, jac, norms = trial, new_value, new_residual, new_jac, new_norms
        if value <= 1e-5 * objective.problem.scale * len(weights) or gain <= tol * value:
            break
    return x


def _cleanup(objective, x, rest, budgets, moves):
    """§3.1 cleanup towards the rest pose with one budget per reference/target pair.

    Returning a set of parameters may raise the energy by at most the summed
    budgets of the pairs they move: a brow parameter is judged by the brow
    curve's budget, not by every curve's in the frame (one shared budget
    grows with the number of curves and swallows real motion). Candidates
    (within budget alone) return cheapest first; the longest run within
    the run's budget is kept. All trials are evaluated in two batches.
    Returns (x, returned parameter ids).
    """
    solved = float(objective.energies(x[None])[0])
    changed = np.flatnonzero(x != rest)
    if changed.size == 0:
        return x, changed
    singles = np.repeat(x[None], len(changed), axis=0)
    singles[np.arange(len(changed)), changed] = rest[changed]
    slack = objective.energies(singles) - solved - moves[:, changed].T @ budgets
    candidates = changed[np.argsort(slack, kind="stable")][np.sort(slack) < 0]
    if candidates.size == 0:
        return x, candidates
    runs = np.repeat(x[None], len(candidates), axis=0)
    for j, k in enumerate(candidates):
        runs[j:, k] = rest[k]
    touched = np.logical_or.accumulate(moves[:, candidates].T, axis=0)        # (runs, K)
    within = np.flatnonzero(objective.energies(runs) - solved < touched @ budgets)
    if within.size == 0:
        return x, candidates[:0]
    return runs[within.max()].copy(), candidates[: within.max() + 1]


def _pose_frame(job, x_previous, targets, lost):
    """Pose one frame from the previous pose: (x, energy, pixel_error, message); raises on failure."""
    keep = [k for k in range(len(job.references)) if not lost[k]]
    if not keep:
        return x_previous.copy(), np.nan, np.nan, "every curve lost in this frame: pose carried"
    options = dict(job.options)
    cleanup = options.pop("cleanup", True)
    options.pop("cleanup_threshold", None)
    references, strokes = [job.references[k] for k in keep], [targets[k] for k in keep]
    problem = PoseProblem(job.rig, job.camera, references, strokes, job.constraints, job.x_start,
                          options.get("correspondence", "reproject"), options.get("constraint_weight", 1.0))
    objective = _Objective(problem, job.rig.rest, options.get("l2", 0.0), options.get("l1", 0.0))
    moves, budgets = job.moves[keep], job.budgets[keep]
    lo, hi = job.rig.bounds[:, 0], job.rig.bounds[:, 1]
    active = options.get("active", "auto")
    active = (np.flatnonzero(moves.any(axis=0)) if isinstance(active, str) else
              np.arange(job.rig.n_params) if active is None else np.unique(np.asarray(active, dtype=np.int64)))
    if active.size == 0:
        raise ValueError("no rig parameter moves the reference curves")
    tol, limit = options.get("tol"), options.get("max_evaluations")
    message = "converged"
    if job.multi == "sequential":
        x = x_previous
        for reference, stroke in zip(references, strokes):
            result = pose(job.rig, job.camera, reference, stroke, job.constraints, x0=x, solver=job.solver,
                          cleanup=False, **{k: v for k, v in options.items() if k != "active"})
            x, message = result.x, result.message
    elif job.solver == "simplex":
        def energy(sub):
            values = x_previous.copy()
            values[active] = sub
            return float(objective.energies(values[None])[0])
        sub, _, _, _, message = downhill_simplex(energy, x_previous[active], lo[active], hi[active],
                                                 0.05 if tol is None else tol, limit)
        x = x_previous.copy()
        x[active] = sub
    else:
        x = _irls(objective, x_previous.copy(), lo, hi, active, 1e-3 if tol is None else tol,
                  100 if limit is None else max(1, int(limit)))
    if cleanup:
        # No re-solve of the parameters that stay (pose() does one): the
        # next frame's solve starts here, and the returns cost less than
        # their budget by construction.
        x, _ = _cleanup(objective, x, job.x_start, budgets, moves)
    return x, float(objective.energies(x[None])[0]), problem.pixel_error(x), message


_OPTIONS = {"tol", "correspondence", "cleanup", "cleanup_threshold", "active", "constraint_weight",
            "max_evaluations", "l1", "l2"}


def _pose_chunk(job, targets, lost, tick=None):
    """Pose consecutive frames from ``job.x_start``; failures are kept per frame, never raised.

    targets: list over curves of (f, n_k, 2); lost: (f, K). Returns a dict of arrays.
    """
    frames = len(lost)
    out = {"x": np.empty((frames, job.rig.n_params)), "energy": np.full(frames, np.nan),
           "pixel_error": np.full(frames, np.nan), "time": np.zeros(frames), "failed": np.zeros(frames, bool),
           "messages": [""] * frames}
    x = job.x_start.copy()
    f = 0
    try:
        for f in range(frames):
            started = time.perf_counter()
            try:
                x, out["energy"][f], out["pixel_error"][f], out["messages"][f] = _pose_frame(
                    job, x, [t[f] for t in targets], lost[f])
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
            raise TypeError("references is a dict, so targets must map the same names to (F, n, 2) strokes")
        missing = [n for n in names if n not in list(targets.keys())]
        if missing:
            raise ValueError(f"no targets for references {missing}")
        strokes = [np.asarray(targets[n], dtype=np.float64) for n in names]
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
        strokes = [np.asarray(t, dtype=np.float64) for t in targets_list]
        index = list(range(len(strokes)))
    if len(strokes) != len(references):
        raise ValueError(f"need one target sequence per reference: {len(references)} references, got {len(strokes)}")
    for k, (ref, stroke) in enumerate(zip(references, strokes)):
        if not isinstance(ref, SurfaceCurve):
            raise TypeError(f"references[{k}] must be a SurfaceCurve, got {type(ref).__name__}")
        if stroke.ndim != 3 or stroke.shape[2] != 2 or stroke.shape[1] < 2 or not np.all(np.isfinite(stroke)):
            raise ValueError(f"targets[{k}] must be finite (F, n, 2) pixels with n >= 2, got shape {stroke.shape}")
    frames = {len(s) for s in strokes}
    if len(frames) != 1:
        raise ValueError(f"every target sequence needs the same number of frames, got {sorted(frames)}")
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
    rig : Rig
    camera : Camera
        The view the reference curves and targets are drawn in.
    references : SurfaceCurve, list or dict of SurfaceCurve
    targets : RetargetedCurves, list of (F, n_k, 2) or dict
        Target strokes per reference per frame (pixels), e.g. from
        :func:`~sketchrig_nb.retarget.retarget`; a dict (or
        RetargetedCurves) is matched by name when ``references`` is a dict.
    constraints : sequence of SurfaceCurve
        Held where they are in ``x0`` (eq. 3), in every frame.
    x0 : (d,) float, optional
        The pose that matches the retargeting's reference frame: start of
        every chunk, anchor of constraints and cleanup; the rig's rest pose
        by default.
    solver : {"irls", "simplex"}
    smoothing : None, float or dict
        Off by default. A number is a Gaussian sigma in frames; a dict holds
        :func:`smooth_poses` options. Results are clipped to the bounds.
    executor : concurrent.futures.Executor, optional
        Pose chunks on it (a process or thread pool, a Dask client's
        ``get_executor()``); without ``chunk_size`` the frames split into
        about four chunks per worker.
    chunk_size : int, optional
        Frames per chunk; each chunk warm-starts from ``x0`` at its first
        frame. Serial and executor runs with the same chunks agree exactly.
    progress : bool
        A tqdm.auto bar (frames serially, chunks on an executor).
    multi : {"joint", "sequential"}
        How several references per frame are posed (module docstring).
    fps : float, optional
        Frame rate; taken from ``targets`` when it is RetargetedCurves, else 25.
    **pose_kwargs
        As for :func:`~sketchrig_nb.posing.pose`: ``tol``,
        ``correspondence``, ``cleanup``, ``cleanup_threshold``, ``active``,
        ``constraint_weight``, ``max_evaluations``, ``l1``, ``l2``.

    Returns
    -------
    Animation
        A failing frame is marked in ``failed`` with its error in
        ``messages`` and carries the previous pose; an interrupt
        (KeyboardInterrupt) ends the run early, keeping the frames posed so
        far and marking the rest as not posed.
    """
    if not isinstance(rig, Rig):
        raise TypeError(f"rig must be a Rig, got {type(rig).__name__}")
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a Camera, got {type(camera).__name__}")
    if multi not in ("joint", "sequential"):
        raise ValueError(f"multi must be 'joint' or 'sequential', got {multi!r}")
    if solver not in ("irls", "simplex"):
        raise ValueError(f"solver must be 'irls' or 'simplex', got {solver!r}")
    if set(pose_kwargs) - _OPTIONS:
        raise TypeError(f"unknown options {sorted(set(pose_kwargs) - _OPTIONS)}; animate takes {sorted(_OPTIONS)}")
    references, strokes, lost, target_fps = _as_inputs(references, targets)
    constraints = tuple(constraints)
    for k, curve in enumerate([*references, *constraints]):
        if not isinstance(curve, SurfaceCurve):
            raise TypeError(f"constraints must be SurfaceCurves, got {type(curve).__name__}")
        if curve.corners.max() >= rig.n_vertices:
            raise ValueError(f"curve {k} refers to vertex {curve.corners.max()} but the rig has {rig.n_vertices}")
    x_start = rig.rest.copy() if x0 is None else as_vector(x0, rig.n_params, "x0")
    if np.any(x_start < rig.bounds[:, 0]) or np.any(x_start > rig.bounds[:, 1]):
        raise ValueError("x0 must lie within the rig's bounds")
    frames = len(lost)
    posed_rig, references, constraints = _compact(rig, references, constraints)
    job = _Job(posed_rig, camera, references, constraints, solver, multi, x_start, dict(pose_kwargs))
    chunks = _chunks(frames, chunk_size, executor)
    results = _run(job, strokes, lost, chunks, executor, progress)
    animation = _assemble(results, chunks, rig, lost, fps or target_fps or 25.0)
    if smoothing is not None:
        options = {"sigma": float(smoothing)} if np.isscalar(smoothing) else dict(smoothing)
        animation = animation.smoothed(bounds=rig.bounds, **options)
    return animation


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
        raise ValueError(f"chunk_size must be a whole number >= 1, got {chunk_size}")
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
                                  "the frames posed so far are kept, the rest are marked failed")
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
                warnings.warn("animate interrupted: the chunks posed so far are kept, the rest are marked failed")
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
