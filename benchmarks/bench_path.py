"""Path independence of posing: is the pose a function of the stroke (and its anchor), not of the way to it?

Run from the repository root::

    python benchmarks/bench_path.py            # demo face, plus ICT-15 and ICT-53 when SKETCHRIG_DATA is set
    python benchmarks/bench_path.py --quick    # 4 strokes per curve instead of 12

The strokes are :mod:`bench_person_strokes`'s (its ``make_cases``, seed 0;
of its curve sets the three drawn alone: lower lip, upper lip, left brow),
made in each view: the front camera of that benchmark (``demo_camera``,
``ICT_CAMERA``) and the same camera orbited 30 degrees either way about the
vertical axis through its target (:meth:`sketchrig_nb.camera.Camera.orbit`,
a ``Camera.look_at`` around the same target). The intended poses and the
hand's errors are the same in every view (the generator's draws do not
depend on the camera). Every stroke is posed three ways, from the rest pose:

a  from the start
    ``pose(rig, camera, reference, stroke, [], x0=rest, anchor=rest)`` with
    the tool's own options (``solver=tool.solver, **tool.pose_options``),
    which is what ``PosingTool._solve`` passes.
b  after a live drag
    a headless :class:`~sketchrig_nb.widgets.PosingTool` on the same camera,
    its reference set with ``set_reference`` (the 24-point rest image of the
    feature that ``reference_curve`` projects; checked to give the same
    curve), mode ``"target"``, driven by its own stroke handlers as the
    viewport calls them: ``_on_stroke_start``, then ``_on_stroke_move`` with
    ``--partials`` growing prefixes of the stroke (the pen's positions so
    far), then ``_on_stroke_end`` with the whole stroke; the pose read is
    ``tool.x``. Each move goes to the tool's throttle, which runs it at once
    when its interval (``1 / live_rate``) has passed and the page has taken
    the last mesh, and else keeps it as pending; a pending move is then run
    by ``Throttle.flush``, which is what the throttle's own timer does when
    the wait is over (``_fire`` -> ``release`` -> ``flush``). So every partial
    is solved by ``_live_solve`` (warm-started from the previous partial, as
    in the notebook), none dropped, except those ``_live_solve`` itself skips
    (under 8 px of smoothed stroke). The page is taken to acknowledge every
    mesh at once, as in ``bench_live`` (``viewport.ack_timeout = 0``, its push
    interval 0). ``_on_stroke_end`` is given the stroke itself: the
    viewport hands the tool its smoothed capture, and the person's stroke
    stands for that.
c  from a nearby warm start
    ``pose(..., x0=x_w, anchor=rest)``, ``x_w`` = rest + a uniform step of up
    to 0.1 of each parameter's range, reflected back when it leaves the
    bounds (so every parameter is within bounds and up to 0.1 off rest).
    The artist prior (the default) is centred at the anchor, so (c) is a warm
    start of (a)'s problem (docs/engine.md). The last column of the path
    table is the same pair of starts with ``prior=None`` (eq. 2 + eq. 3
    alone, which has several minima; cleanup still returns to the anchor).

and, as a check of the whole event path, ``b'`` (column ``viewport``): the
same drag through the viewport's pointer handlers (``Viewport.drag``'s
press, every point as a move, release), the throttle flushed after the same
``--partials`` points as in (b) (it also runs, by itself, any move that
finds its interval over), against (a) on the stroke the viewport hands the
tool at the release: its ``smooth_stroke`` of the points. The tool's own
replay, ``PosingTool.stroke()``, is not used for (b): in a script it solves
at most the first move (that one runs at once, solved when its two points
are 8 px apart, skipped otherwise, and starts the throttle's interval
either way; the later moves, microseconds apart, are kept pending, there
is no event loop to run the timer, and the release cancels them).

Tables, per view (front, orbit +30, orbit -30):

path
    ``|b - a|`` and ``|c - a|``: the largest parameter difference of one
    stroke, median and max over the strokes; shapes used (parameters with
    |x - rest| > 0.05; rest is 0 in these rigs) in a, b and c, median / max;
    ``|c - a|`` with ``prior=None`` (see c).
event path
    live solves run per drag in (b) (median and fewest, of ``--partials``)
    and in (b'); ``|b' - a'|`` (the viewport drag against (a) on the
    smoothed stroke); ``|a' - a|``, what the viewport's smoothing alone
    changes in the pose; how many drags (of b and b') left the mesh on
    screen other than ``rig.deform(tool.x)``; seconds per stroke (all of
    it). A stale mesh is a tool behaviour, not the benchmark's: when the
    pose solved at the release equals the pose before the stroke (e.g. the
    rest pose again), ``_commit_pose`` assigns an equal ``pose`` list, the
    trait notifies nothing, and nothing replaces the last live preview, which
    stays on screen, and a reference drawn next is projected onto it
    (``_surface`` is built from the viewport's vertices). The benchmark puts
    the rest mesh back before the next stroke (``to_rest``) and counts it.
figures
    per pose (a, b, c), ``bench_person_strokes``' fit (mean px of the posed
    curve from the stroke, median / 90th percentile), shapes (median / max),
    opposing (poses with a named opposite pair both above 0.3), far (largest
    image motion, px, of the features far from the stroke, median / max),
    with that benchmark's definitions (``measure``, which poses by itself and
    so cannot score a given pose: the few lines scoring a pose are restated
    in ``figures``).

Then one verdict line per rig: does (b) equal (a) within 0.02 in every
parameter, over every stroke and view? It also names the stroke and
parameter of the largest |c - a|. Kernels are the compiled ones
(``backend.use``), as in ``bench_live``; the first run compiles them
(about 30 s) into numba's cache.
"""
from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import bench_person_strokes as person  # noqa: E402

from sketchrig_nb.posing import backend, pose  # noqa: E402
from sketchrig_nb.strokes import distance_to_polyline, resample_polyline  # noqa: E402
from sketchrig_nb.widgets import PosingTool  # noqa: E402
from sketchrig_nb.widgets._events import smooth_stroke  # noqa: E402

#: The curve sets of bench_person_strokes drawn here (one curve each).
CURVES = (("lower_lip",), ("upper_lip",), ("brow_L",))
#: Views: degrees about the vertical axis through the camera's target.
VIEWS = {"front": 0.0, "orbit +30": 30.0, "orbit -30": -30.0}
TOLERANCE = 0.02
WARM_STEP = 0.1
USED = 0.05


def cases_for(rig, camera, lines, count):
    """bench_person_strokes' cases (seed 0) for the curves in ``CURVES``, in that order."""
    cases = person.make_cases(rig, camera, lines, count, 0)
    return [case for curves in CURVES for case in cases if case[0] == curves]


def warm_start(rig, rng):
    """rest + a uniform step of up to ``WARM_STEP`` of each range, reflected back into the bounds."""
    low, high = rig.bounds[:, 0], rig.bounds[:, 1]
    step = rng.uniform(-WARM_STEP, WARM_STEP, rig.n_params) * (high - low)
    x = rig.rest + step
    outside = (x < low) | (x > high)
    x[outside] = rig.rest[outside] - step[outside]
    return np.clip(x, low, high)


def figures(rig, camera, lines, case, x):
    """bench_person_strokes.measure's fit, shapes, opposing and far for the pose ``x`` of one case."""
    _, far, references, strokes, _ = case
    fit = [distance_to_polyline(camera.project(c.points_from_subset(rig.deform(x, c.vertex_ids)))[0], s).mean()
           for c, s in zip(references, strokes)]
    far_ids = np.concatenate([lines[name] for name in far])
    moved = camera.project(rig.deform(x, far_ids))[0] - camera.project(rig.rest_vertices[far_ids])[0]
    return {"fit": float(np.mean(fit)), "shapes": int((np.abs(x - rig.rest) > USED).sum()),
            "opposing": int(any(x[i] > 0.3 and x[j] > 0.3 for i, j in person.named_opposites(rig.names))),
            "far": float(np.linalg.norm(moved, axis=1).max())}


def same_curve(a, b):
    return np.array_equal(a.corners, b.corners) and np.allclose(a.barycentric, b.barycentric, rtol=0, atol=1e-12)


def make_tool(rig, camera):
    tool = PosingTool(rig, camera=camera, width=camera.width, height=camera.height, antialias=False)
    if tool.camera != camera:
        raise RuntimeError("the tool's camera is not the benchmark's")
    tool.viewport._push.interval = 0.0
    tool.viewport.ack_timeout = 0.0          # a page that takes every mesh at once, as in bench_live
    return tool


def stale(tool):
    """How far (world units) the mesh on screen is from ``rig.deform(tool.x)``: 0 unless a live preview was left."""
    return float(np.abs(tool.viewport.vertices - tool.rig.deform(tool.x)).max())


def to_rest(tool):
    """The tool at rest, showing the rest mesh (a left-over live preview put right), its message cleared."""
    if not np.array_equal(tool.x, tool.rig.rest):
        tool.reset()
    if stale(tool) > 0:
        # Only the benchmark does this: the tool keeps showing the preview (see the module docstring).
        tool.viewport.set_vertices(tool.rig.deform(tool.x), flush=True)
        tool._surface_cache = None
    tool.error = ""


def set_reference(tool, rig, camera, lines, case):
    """The tool's reference from the feature's 24-point rest image (what reference_curve projects)."""
    (name,) = case[0]
    pixels = resample_polyline(camera.project(rig.rest_vertices[lines[name]])[0], 24)
    tool.set_reference(pixels)
    tool.mode = "target"
    return same_curve(tool.reference, case[2][0])


def live_drag(tool, stroke, partials):
    """(b): start, ``partials`` growing prefixes through the throttle (each flushed), end. Returns (x, solves run)."""
    before = len(tool.live_solves)
    tool._on_stroke_start(*stroke[0])
    for k in range(1, partials + 1):
        tool._on_stroke_move(stroke[: max(2, int(np.ceil(k * len(stroke) / partials)))])
        if tool._live_throttle.pending:
            tool._live_throttle.flush()      # what the throttle's timer does when the gate opens
    solves = len(tool.live_solves) - before
    tool._on_stroke_end(stroke)
    return tool.x, solves


def viewport_drag(tool, points, partials):
    """(b'): Viewport.drag's events, the throttle flushed after the points where (b) has its partials."""
    viewport = tool.viewport
    before = len(tool.live_solves)
    marks = {int(np.ceil(k * len(points) / partials)) - 1 for k in range(1, partials + 1)}
    viewport.handle_mouse_down(*points[0])
    for i in range(1, len(points) - 1):
        viewport.handle_mouse_move(*points[i])
        if i in marks and tool._live_throttle.pending:
            tool._live_throttle.flush()
    solves = len(tool.live_solves) - before
    viewport.handle_mouse_up(*points[-1])
    return tool.x, solves


def run_view(rig, camera, lines, count, partials, tool):
    options = {"solver": tool.solver, **tool.pose_options}
    rng = np.random.default_rng(2)
    rows = {"ba": [], "ca": [], "viewport": [], "solves": [], "used": {"a": [], "b": [], "c": []},
            "figures": {"a": [], "b": [], "c": []}, "mismatch": 0, "errors": [], "time": [],
            "viewport_solves": [], "worst_c": [], "stale": 0, "smoothing": [],
            "ca_plain": []}
    rest = rig.rest.copy()
    for case in cases_for(rig, camera, lines, count):
        stroke = case[3][0]
        to_rest(tool)
        if not set_reference(tool, rig, camera, lines, case):
            rows["mismatch"] += 1
        reference = tool.reference
        started = time.perf_counter()
        a = pose(rig, camera, reference, stroke, [], x0=rest, anchor=rest, **options).x
        b, solves = live_drag(tool, stroke, partials)
        rows["stale"] += stale(tool) > 0
        if tool.error:
            rows["errors"].append(tool.error)
        x_warm = warm_start(rig, rng)
        c = pose(rig, camera, reference, stroke, [], x0=x_warm, anchor=rest, **options).x
        # the same two starts with eq. 2 + eq. 3 alone: an objective that does not depend on x0
        plain = {**options, "prior": None}
        a_plain = pose(rig, camera, reference, stroke, [], x0=rest, anchor=rest, **plain).x
        c_plain = pose(rig, camera, reference, stroke, [], x0=x_warm, anchor=rest, **plain).x
        rows["ca_plain"].append(float(np.abs(c_plain - a_plain).max()))
        # b': the same drag through the viewport's pointer events
        to_rest(tool)
        b_viewport, viewport_solves = viewport_drag(tool, stroke, partials)
        rows["stale"] += stale(tool) > 0
        rows["viewport_solves"].append(viewport_solves)
        if tool.error:
            rows["errors"].append(tool.error)
        a_smooth = pose(rig, camera, reference, smooth_stroke(stroke), [], x0=rest, anchor=rest, **options).x
        rows["viewport"].append(float(np.abs(b_viewport - a_smooth).max()))
        rows["smoothing"].append(float(np.abs(a_smooth - a).max()))
        rows["time"].append(time.perf_counter() - started)
        rows["ba"].append(float(np.abs(b - a).max()))
        rows["ca"].append(float(np.abs(c - a).max()))
        k = int(np.argmax(np.abs(c - a)))
        rows["worst_c"].append((rows["ca"][-1], case[0][0], rig.names[k], a[k], c[k]))
        rows["solves"].append(solves)
        for key, x in (("a", a), ("b", b), ("c", c)):
            rows["used"][key].append(int((np.abs(x - rest) > USED).sum()))
            rows["figures"][key].append(figures(rig, camera, lines, case, x))
    return rows


def _mm(values, digits=3):
    values = np.asarray(values)
    return f"{np.median(values):.{digits}f} / {values.max():.{digits}f}"


def report(name, rig, camera, lines, count, partials):
    results = {}
    tools = {}
    for view, azimuth in VIEWS.items():
        view_camera = camera.orbit(azimuth) if azimuth else camera
        tools[view] = make_tool(rig, view_camera)
        results[view] = run_view(rig, view_camera, lines, count, partials, tools[view])
    strokes = len(results["front"]["ba"])
    print(f"\n### {name}: {rig.n_params} shapes, {strokes} strokes per view "
          f"({count} per curve: {', '.join(c[0] for c in CURVES)}), {partials} partials per drag\n")
    print("| view | \\|b - a\\| median / max | \\|c - a\\| median / max | shapes a median / max | "
          "shapes b | shapes c | \\|c - a\\| prior=None median / max |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for view, r in results.items():
        used = {k: _mm(v, 0) for k, v in r["used"].items()}
        print(f"| {view} | {_mm(r['ba'])} | {_mm(r['ca'])} | {used['a']} | {used['b']} | {used['c']} | "
              f"{_mm(r['ca_plain'])} |")
    print("\n| view | live solves per drag b (median, min) | in b' | viewport \\|b' - a'\\| median / max | "
          "smoothing \\|a' - a\\| median / max | stale mesh after b, b' | s per stroke |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for view, r in results.items():
        print(f"| {view} | {np.median(r['solves']):.0f}, {min(r['solves'])} | {np.median(r['viewport_solves']):.0f} | "
              f"{_mm(r['viewport'])} | {_mm(r['smoothing'])} | {r['stale']} of {2 * len(r['ba'])} | "
              f"{np.median(r['time']):.2f} |")
    print("\n| view | pose | fit px median / p90 | shapes median / max | opposing both > 0.3 | far px median / max |")
    print("| --- | --- | --- | --- | --- | --- |")
    for view, r in results.items():
        for key, label in (("a", "a: from the start"), ("b", "b: after a live drag"), ("c", "c: warm start")):
            f = {k: np.array([row[k] for row in r["figures"][key]]) for k in ("fit", "shapes", "opposing", "far")}
            print(f"| {view} | {label} | {np.median(f['fit']):.2f} / {np.percentile(f['fit'], 90):.2f} | "
                  f"{np.median(f['shapes']):.0f} / {f['shapes'].max()} | {f['opposing'].sum()} of {len(f['fit'])} | "
                  f"{np.median(f['far']):.2f} / {f['far'].max():.2f} |")
    worst = max(max(r["ba"]) for r in results.values())
    worst_c, curve, param, a_k, c_k, view = max((*w, view) for view, r in results.items() for w in r["worst_c"])
    mismatches = sum(r["mismatch"] for r in results.values())
    errors = [e for r in results.values() for e in r["errors"]]
    stale_count = sum(r["stale"] for r in results.values())
    if stale_count:
        print(f"\n{stale_count} drag(s) left the last live preview on screen (viewport vertices != rig.deform(tool.x)):"
              " the pose solved equalled the pose before the stroke, so assigning it notified nothing")
    if mismatches:
        print(f"\n{mismatches} reference(s) set through the tool differ from reference_curve's")
    if errors:
        print(f"\ntool errors ({len(errors)}): " + "; ".join(sorted(set(errors))))
    verdict = "yes" if worst <= TOLERANCE else "NO"
    print(f"\n**{name}: after a live drag equals from the start within {TOLERANCE} in every parameter: {verdict}** "
          f"(largest |b - a| {worst:.3g} over {3 * strokes} strokes in 3 views; "
          f"largest |c - a| {worst_c:.3g}: {param} {a_k:.2f} from the start, {c_k:.2f} warm, {curve}, {view})",
          flush=True)
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="4 strokes per curve instead of 12")
    parser.add_argument("--partials", type=int, default=8, help="partial strokes per live drag (8)")
    parser.add_argument("--only", choices=("demo", "ict15", "ict53"), action="append")
    args = parser.parse_args()
    count = 4 if args.quick else 12
    backend.use("compiled")
    for title, rig, camera, lines in person.selected_rigs(set(args.only or ("demo", "ict15", "ict53"))):
        report(title, rig, camera, lines, count, args.partials)


if __name__ == "__main__":
    main()
