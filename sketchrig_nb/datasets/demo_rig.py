"""The paper's 15-deformer face rig (§5, Figures 10, 11, 13), built from scripted strokes.

Every deformer is made the way a person makes it in the articulation tool:
a general lasso, a specific lasso, a reference stroke and a target stroke,
all in canvas pixels. Here the strokes are derived from the face's feature
polylines (vertex ids projected through the camera) instead of drawn:

    eyelids (4)   upper lids close, lower lids rise; linear, on the eyeball sphere
    eyebrows (2)  raise
    cheeks (2)    raise
    jaw (1)       open, rotating about the jaw hinge
    lips (6)      upper lip up, lower lip down, smile and frown on each side

``build_demo_rig()`` returns the rig and its camera; ``FaceFeatures.ict(path)``
gives the same for the ICT-FaceKit face. ``examples/build_demo_rig.py``
builds, saves, reloads and poses it and writes snapshots.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..articulation import make_deformer
from ..curves import resample, stroke_along
from ..rigs.sketch import SketchRig
from .demo import demo_face, demo_face_anatomy, demo_face_features
from .ict import ict_landmarks, load_ict_facekit
from .obj import read_obj
from .paths import ict_facekit_path

__all__ = ["build_demo_rig", "demo_articulation_camera", "lasso_around", "FaceFeatures"]


# --------------------------------------------------------------- strokes
def lasso_around(polylines, margin: float, camera=None) -> np.ndarray:
    """A lasso (m, 2) pixels drawn ``margin`` px around the convex hull of some pixel polylines.

    The hull grown by a disc (a Minkowski sum, again convex), traced with
    evenly spaced points, as a person circling a feature would draw it.
    """
    points = np.vstack([np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in polylines])
    t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    disc = margin * np.column_stack([np.cos(t), np.sin(t)])
    grown = (points[:, None, :] + disc[None]).reshape(-1, 2)
    hull = cv2.convexHull(grown.astype(np.float32)).reshape(-1, 2).astype(np.float64)
    return resample(np.vstack([hull, hull[:1]]), 121)[:-1]


def bump(count: int, power: float = 1.0) -> np.ndarray:
    """0 at both ends, 1 in the middle: sin(πs)^power, (count,)."""
    return np.sin(np.linspace(0, np.pi, count)) ** power


def ramp(count: int, power: float = 2.0) -> np.ndarray:
    """0 at the start rising to 1 at the end: s^power, (count,)."""
    return np.linspace(0, 1, count) ** power


class FaceFeatures:
    """What the script needs of a face: the mesh, feature polylines, eyes and parts.

    Attributes
    ----------
    vertices, faces
        The rest mesh (cm).
    lines : dict name -> (k,) vertex ids
        ``brow_L/R``, ``upper_lid_L/R``, ``lower_lid_L/R``, ``cheek_L/R``,
        ``upper_lip``, ``lower_lip``, ``mouth_line``, ``chin`` (1 id).
    eyes : dict "L"/"R" -> (center (3,), radius)
    skin, lids : (V,) bool masks, lids as dict "upper_lid_L" -> mask (or None
        when the lids are part of the skin).
    jaw_hinge : (point (3,), axis (3,))
    mouth_rows : (upper ids, lower ids)
        The vertices of the mouth line on each lip; they may sit exactly on
        top of each other, so no image-space test can tell them apart.
    lip_split : (upper (V,) bool, lower (V,) bool) or None
        The two lips near the mouth told apart by connectivity, when they can be.
    """

    def __init__(self, vertices, faces, lines, eyes, skin, lids, jaw_hinge, mouth_rows, lip_split=None):
        self.vertices, self.faces, self.lines = vertices, faces, lines
        self.eyes, self.skin, self.lids, self.jaw_hinge = eyes, skin, lids, jaw_hinge
        self.mouth_rows, self.lip_split = mouth_rows, lip_split

    @classmethod
    def demo(cls, rig=None) -> FaceFeatures:
        rig = demo_face() if rig is None else rig
        features, anatomy = demo_face_features(), demo_face_anatomy()
        count = len(rig.rest_vertices)

        def part(name):
            mask = np.zeros(count, dtype=bool)
            mask[slice(*anatomy["parts"][name])] = True
            return mask

        lines = {k: features[k] for k in ("brow_L", "brow_R", "upper_lid_L", "upper_lid_R", "lower_lid_L",
                                          "lower_lid_R", "cheek_L", "cheek_R", "upper_lip", "lower_lip")}
        lines["mouth_line"] = features["mouth_upper"]
        lines["chin"] = features["chin"]
        radius = float(anatomy["eye_radius"])
        eyes = {s: (anatomy[f"eye_center_{s}"], radius) for s in "LR"}
        lids = {name: part(name) for name in ("upper_lid_L", "upper_lid_R", "lower_lid_L", "lower_lid_R")}
        return cls(rig.rest_vertices, rig.faces, lines, eyes, part("skin"), lids,
                   (anatomy["jaw_hinge_point"], anatomy["jaw_hinge_axis"]),
                   (features["mouth_upper"][1:-1], features["mouth_lower"][1:-1]))

    @classmethod
    def ict(cls, path) -> FaceFeatures:
        """The ICT-FaceKit face (skin only), lines from its 68 Multi-PIE landmarks and its holes.

        The lid margins and the mouth are the skin's boundary loops (denser
        than the landmarks); the eyeballs are spheres fitted to ICT's scleras.
        """
        # One shape only: BlendShapeRig refuses zero shapes, and only the mesh is needed.
        rig = load_ict_facekit(path, expressions=["jawOpen"], skin_only=True)
        marks = ict_landmarks(path)
        vertices, faces = rig.rest_vertices, rig.faces
        loops = _boundary_loops(faces)
        # Multi-PIE numbering; the subject's right is the image left, x < 0.
        lines = {"brow_R": marks[17:22], "brow_L": marks[22:27], "upper_lip": marks[48:55],
                 "lower_lip": marks[[48, 59, 58, 57, 56, 55, 54]], "mouth_line": marks[[48, 61, 62, 63, 54]],
                 "chin": marks[[8]]}
        for side, (a, b) in (("R", (36, 39)), ("L", (42, 45))):
            upper, lower = _split_loop(vertices, _nearest_loop(vertices, loops, marks[[a, b]]), marks[a], marks[b])
            lines[f"upper_lid_{side}"], lines[f"lower_lid_{side}"] = upper, lower
        for side, jaw_point, eye in (("R", 3, (36, 39)), ("L", 13, (42, 45))):
            corner = vertices[marks[list(eye)]].mean(axis=0)
            below = vertices[marks[jaw_point]]
            lines[f"cheek_{side}"] = _surface_line(vertices, corner + 0.45 * (below - corner), 1.6, 9)
        full, _ = read_obj(Path(ict_facekit_path() or path) / "FaceXModel" /
                                    "generic_neutral_mesh.obj", faces=False)
        eyes = {}
        for sclera in (full[21451:22221], full[23021:23791]):
            centre, radius = _fit_sphere(sclera)
            eyes["L" if centre[0] > 0 else "R"] = (centre, radius)
        mouth = _nearest_loop(vertices, loops, marks[[48, 54]])
        split = _lip_split(vertices, faces, mouth, marks[[48, 54]], marks[51], marks[57])
        jaw = vertices[marks[[0, 16]]].mean(axis=0)
        return cls(vertices, faces, lines, eyes, np.ones(len(vertices), dtype=bool), None,
                   (jaw, np.array([1.0, 0.0, 0.0])), (marks[61:64], marks[65:68]), split)


def _surface_line(vertices, centre, half_width, count):
    """Vertex ids nearest to a horizontal line through ``centre`` on the front of the face."""
    xs = np.linspace(centre[0] - half_width, centre[0] + half_width, count)
    ids = np.flatnonzero(vertices[:, 2] > centre[2] - 2.0)
    return np.array([ids[np.argmin(np.linalg.norm(vertices[ids][:, :2] - [x, centre[1]], axis=1))] for x in xs])


def _boundary_loops(faces):
    """The mesh's holes: lists of vertex ids in order around each boundary loop."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    neighbours = {}
    for a, b in unique[counts == 1]:
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    loops, seen = [], set()
    for start in neighbours:
        if start in seen:
            continue
        loop, previous, current = [start], None, start
        seen.add(start)
        while True:
            step = [n for n in neighbours[current] if n != previous and n not in seen]
            if not step:
                break
            previous, current = current, step[0]
            loop.append(current)
            seen.add(current)
        loops.append(np.array(loop))
    return loops


def _nearest_loop(vertices, loops, ids):
    centre = vertices[ids].mean(axis=0)
    return min(loops, key=lambda loop: np.linalg.norm(vertices[loop].mean(axis=0) - centre))


def _split_loop(vertices, loop, corner_a, corner_b):
    """A closed loop cut at the vertices nearest two corners: (upper, lower) ordered by x."""
    i = int(np.argmin(np.linalg.norm(vertices[loop] - vertices[corner_a], axis=1)))
    j = int(np.argmin(np.linalg.norm(vertices[loop] - vertices[corner_b], axis=1)))
    rolled = np.roll(loop, -i)
    j = (j - i) % len(loop)
    one, two = rolled[:j + 1], np.concatenate([rolled[j:], rolled[:1]])[::-1]
    upper, lower = (one, two) if vertices[one, 1].mean() > vertices[two, 1].mean() else (two, one)
    return [line if vertices[line[0], 0] < vertices[line[-1], 0] else line[::-1] for line in (upper, lower)]


def _fit_sphere(points):
    """Least-squares sphere (centre (3,), radius) through points (n, 3)."""
    system = np.column_stack([2 * points, np.ones(len(points))])
    solution, *_ = np.linalg.lstsq(system, (points ** 2).sum(axis=1), rcond=None)
    centre = solution[:3]
    return centre, float(np.sqrt(solution[3] + centre @ centre))


def _lip_split(vertices, faces, mouth_loop, corners, upper_id, lower_id):
    """(upper, lower) masks of the lips near the mouth, told apart by connectivity, or None.

    Near the mouth, with the corners removed, the upper and lower lips are
    separate pieces of mesh when the mouth is a hole in the skin.
    """
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components
    width = np.linalg.norm(vertices[corners[0]] - vertices[corners[1]])
    centre = vertices[corners].mean(axis=0)
    near = np.linalg.norm(vertices - centre, axis=1) < 0.6 * width
    for corner in corners:
        loop_corner = mouth_loop[np.argmin(np.linalg.norm(vertices[mouth_loop] - vertices[corner], axis=1))]
        for point in (vertices[corner], vertices[loop_corner]):
            near &= np.linalg.norm(vertices - point, axis=1) > 0.12 * width
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = edges[near[edges[:, 0]] & near[edges[:, 1]]]
    graph = sparse.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(len(vertices),) * 2)
    labels = connected_components(graph, directed=False)[1]
    if labels[upper_id] == labels[lower_id]:
        return None
    upper, lower = near & (labels == labels[upper_id]), near & (labels == labels[lower_id])
    # The corners themselves go to the lip they are nearest to.
    from scipy.spatial import cKDTree
    ball = np.linalg.norm(vertices - centre, axis=1) < 0.6 * width
    labelled = np.flatnonzero(upper | lower)
    rest = np.flatnonzero(ball & ~(upper | lower))
    nearest = labelled[cKDTree(vertices[labelled]).query(vertices[rest])[1]]
    upper[rest], lower[rest] = upper[nearest], lower[nearest]
    return upper, lower


def demo_articulation_camera(features: FaceFeatures, width=640, height=480):
    """A front camera framing the face from brows to chin, as in the paper's figures."""
    from sketchrig_nb.camera import Camera
    keys = [k for k in features.lines if k != "chin"]
    points = features.vertices[np.concatenate([features.lines[k] for k in keys] + [features.lines["chin"]])]
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    extent = np.ptp(points[:, 1]) * 1.6
    distance = extent / (2 * np.tan(np.radians(15)))
    return Camera.look_at(centre + [0, 0, distance], centre, fov=30, width=width, height=height)


# ------------------------------------------------------------- the script
def _mouth_side(features, camera, side):
    """Skin vertices on one side (``"upper"``/``"lower"``) of the mouth line, for lip deformers."""
    pixels, _ = camera.project(features.vertices)
    line, _ = camera.project(features.vertices[features.lines["mouth_line"]])
    order = np.argsort(line[:, 0])
    line_y = np.interp(pixels[:, 0], line[order, 0], line[order, 1])
    within = (pixels[:, 0] > line[:, 0].min()) & (pixels[:, 0] < line[:, 0].max())
    above = pixels[:, 1] < line_y
    upper_row, lower_row = features.mouth_rows
    above[upper_row], above[lower_row] = True, False
    other = within & (~above if side == "upper" else above)
    if features.lip_split is not None:
        upper, lower = features.lip_split
        near = upper | lower
        other = (other & ~near) | (lower if side == "upper" else upper)
    return features.skin & ~other


def _specs(features: FaceFeatures, camera):
    """(name, general lasso, specific lasso, reference stroke, target stroke, options) per deformer."""
    vertices = features.vertices

    def px(name):
        """A feature as a person would trace it: projected, then smoothed (feature vertices zigzag)."""
        ids = features.lines[name]
        return camera.project(vertices[ids])[0] if len(ids) < 3 else stroke_along(camera, vertices[ids], 32, 11)

    unit = np.linalg.norm(px("upper_lid_L")[-1] - px("upper_lid_L")[0])   # an eye's width, pixels
    specs = []
    for side in "LR":
        eye_centre, eye_radius = features.eyes[side]
        sphere = (eye_centre, eye_radius)
        upper, lower = resample(px(f"upper_lid_{side}"), 24), resample(px(f"lower_lid_{side}"), 24)
        for lid, start, goal, amount in (("upper", upper, lower, 0.9), ("lower", lower, upper, 0.3)):
            name = f"{lid}_lid_{side}"
            mask = features.skin if features.lids is None else features.lids[name]
            specs.append((f"{'blink' if lid == 'upper' else 'lower_lid_up'}_{side}",
                          lasso_around([start, goal], 0.25 * unit, camera),
                          lasso_around([start], 0.08 * unit, camera), start, start + amount * (goal - start),
                          {"sphere": sphere, "interpolation": "linear", "candidates": mask}))
        brow = px(f"brow_{side}")
        lift = np.column_stack([np.zeros(len(brow)), -0.25 * unit * (0.6 + 0.4 * bump(len(brow)))])
        specs.append((f"brow_up_{side}", lasso_around([brow], 0.45 * unit, camera),
                      lasso_around([brow], 0.1 * unit, camera), brow, brow + lift, {"candidates": features.skin}))
        cheek = px(f"cheek_{side}")
        specs.append((f"cheek_up_{side}", lasso_around([cheek], 0.5 * unit, camera),
                      lasso_around([cheek], 0.15 * unit, camera), cheek, cheek - [0, 0.18 * unit],
                      {"candidates": features.skin}))
    mouth, upper_lip, lower_lip = px("mouth_line"), px("upper_lip"), px("lower_lip")
    chin = px("chin")[0]
    width = np.ptp(mouth[:, 0])
    # Jaw: a stroke from the lower lip down the chin, turned 12 degrees about the hinge.
    middle = lower_lip[np.argmin(np.abs(lower_lip[:, 0] - chin[0]))]
    jaw_stroke = np.linspace(middle + [0, 0.1 * width], chin - [0, 0.05 * width], 12)
    hinge_point, hinge_axis = features.jaw_hinge
    jaw_region = [mouth - [0, 0.1 * width], chin + [0, 0.25 * width],
                  mouth + [[-0.35 * width, 0.3 * width]], mouth + [[0.35 * width, 0.3 * width]]]
    specs.append(("jaw_open", lasso_around(jaw_region, 0.2 * width, camera),
                  lasso_around([lower_lip, chin[None]], 0.05 * width, camera), jaw_stroke,
                  ("rotate", hinge_point, hinge_axis, np.radians(12)),
                  {"candidates": _mouth_side(features, camera, "lower"), "interpolation": "rotation"}))
    lip_height = 0.18 * width
    specs.append(("upper_lip_up", lasso_around([upper_lip - [0, lip_height], mouth], 0.25 * width, camera),
                  lasso_around([upper_lip, mouth], 0.03 * width, camera), upper_lip,
                  upper_lip - np.column_stack([np.zeros(len(upper_lip)), 0.5 * lip_height * bump(len(upper_lip))]),
                  {"candidates": _mouth_side(features, camera, "upper")}))
    specs.append(("lower_lip_down", lasso_around([lower_lip + [0, lip_height], mouth], 0.25 * width, camera),
                  lasso_around([lower_lip, mouth], 0.03 * width, camera), lower_lip,
                  lower_lip + np.column_stack([np.zeros(len(lower_lip)), 0.6 * lip_height * bump(len(lower_lip))]),
                  {"candidates": _mouth_side(features, camera, "lower")}))
    for side, sign in (("L", 1), ("R", -1)):
        # Half of the mouth line from the middle out to this corner.
        half = mouth[mouth[:, 0] * sign >= chin[0] * sign] - [0, 0.02 * width]   # just onto the upper lip
        half = half[np.argsort(half[:, 0] * sign)]
        corner = half[-1]
        region = [half, corner + [[sign * 0.1 * width, -0.25 * width]], corner + [[sign * 0.1 * width, 0.25 * width]]]
        for motion, up in (("smile", -1), ("frown", 1)):
            move = np.column_stack([sign * 0.08 * width * ramp(len(half)), up * 0.15 * width * ramp(len(half))])
            # Linear, overriding the paper's automatic choice: turning about the
            # corner would swing the cheek beyond it (Figure 6b).
            specs.append((f"{motion}_{side}", lasso_around(region, 0.3 * width, camera),
                          lasso_around([corner[None]], 0.06 * width, camera), half, half + move,
                          {"candidates": features.skin, "interpolation": "linear"}))
    return specs


def _rotated_target(reference, camera, hinge_point, hinge_axis, angle):
    """Pixels of a 3D curve turned by ``angle`` about a hinge line (the jaw's target stroke)."""
    from sketchrig_nb.interpolation import axis_angle_matrices
    rotation = axis_angle_matrices(hinge_axis, angle)[0]
    return camera.project((reference - hinge_point) @ rotation.T + hinge_point)[0]


def build_demo_rig(features: FaceFeatures | None = None, camera=None, *, falloff: str = "smooth",
                   pairing: str = "image", behind: float | None = 2.0):
    """The 15-deformer SketchRig and the camera its strokes were drawn through.

    ``falloff``, ``pairing`` and ``behind`` are :func:`~sketchrig_nb.articulation.make_deformer`'s
    (``"paper"``, ``"even"`` and None build the rig as the paper's §3.2 would).
    """
    from sketchrig_nb.articulation import reference_from_stroke, select_regions, target_curve
    from sketchrig_nb.rigs.sketch import SketchDeformer
    from sketchrig_nb.surface import Surface

    features = FaceFeatures.demo() if features is None else features
    camera = demo_articulation_camera(features) if camera is None else camera
    surface = Surface(features.vertices, features.faces)
    rig = SketchRig(features.vertices, features.faces)
    for name, general, specific, reference_stroke, target_stroke, options in _specs(features, camera):
        options = dict(options)
        candidates = options.pop("candidates", None)
        if isinstance(target_stroke, tuple):                   # the jaw: turn the sketched reference
            regions = select_regions(surface, camera, general, specific, candidates=candidates, falloff=falloff,
                                     behind=behind)
            reference = reference_from_stroke(surface, camera, reference_stroke)
            target = target_curve(camera, reference, _rotated_target(reference, camera, *target_stroke[1:]),
                                  pairing=pairing)
            deformer = SketchDeformer(features.vertices, regions, reference, target, camera, name=name, **options)
        else:
            deformer = make_deformer(surface, camera, general, specific, target_stroke, reference_stroke,
                                     name=name, candidates=candidates, falloff=falloff, pairing=pairing,
                                     behind=behind, **options)
        rig.add(deformer)
    return rig, camera
