"""From strokes to deformers (paper §3.2.1–3.2.2): regions, weights, curves.

Four strokes make one deformer:

1. a general lasso C_g selects the region V_g (:func:`select_general`);
2. a specific lasso C_s selects V_s and gives the weights: 1 on V_s, 0
   outside V_g, falling smoothly between (:mod:`sketchrig_nb.weights`; eq. 4
   as published with ``falloff="paper"``) (:func:`select_specific`; both
   steps at once: :func:`select_regions`);
3. a reference curve is estimated from V_s (:func:`estimate_reference_curve`,
   eq. 5) or sketched (:func:`reference_from_stroke`);
4. a target stroke becomes the 3D target curve (:func:`target_curve`),
   paired with the reference by its image arc length (``pairing="even"``:
   the paper's even fractions).

:func:`make_deformer` runs all four. Lassos and strokes are ``(n, 2)`` canvas
pixels (origin top-left, y down); lassos are closed implicitly. Every check
happens before anything is built, so bad input changes nothing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.signal import fftconvolve
from scipy.sparse.csgraph import connected_components

from ._validation import InputError, InputTypeError, as_faces, as_points, as_stroke
from .camera import Camera, as_camera
from .curves import closest_parameters, orient_like, polyline_length, resample, triangle_smooth
from .posing.correspondence import CameraModel, TargetCurve, fixed_targets
from .rigs.base import Rig
from .rigs.sketch import SketchDeformer, SketchRig
from .surface import Surface, project_stroke
from .weights import FALLOFFS, articulation_weights, smooth_weights

__all__ = [
    "GeneralRegion", "Regions", "select_general", "select_specific", "select_regions",
    "articulation_weights", "estimate_reference_curve", "reference_from_stroke", "target_curve",
    "make_deformer", "points_in_polygon", "distance_to_polygon", "MIN_COMPONENT", "PAIRINGS", "FALLOFFS",
    "BEHIND", "smooth_weights", "mesh_to_articulate",
]

#: V_g must be a connected set of more than this many vertices (§3.2.1).
MIN_COMPONENT = 10

#: How deep behind the surface seen through a general lasso V_g may reach, in region sizes (:func:`select_general`).
BEHIND = 2.0

#: How :func:`target_curve` pairs a target stroke with the reference points.
PAIRINGS = ("image", "even")


# ------------------------------------------------------------ 2D geometry
def _as_lasso(lasso, name: str) -> np.ndarray:
    """A closed lasso polygon (m, 2) pixels with m >= 3 and non-zero area."""
    polygon = as_stroke(lasso, name, min_count=3)
    x, y = polygon[:, 0], polygon[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    if area < 1.0:
        raise InputError(f"{name} encloses no area ({area:.3g} px²): draw a loop around the region")
    return polygon


def points_in_polygon(points, polygon) -> np.ndarray:
    """Whether each pixel (n, 2) lies inside a closed polygon (m, 2) (even-odd rule), (n,) bool."""
    points = np.asarray(points, dtype=np.float64)
    polygon = np.asarray(polygon, dtype=np.float64)
    x, y = points[:, 0:1], points[:, 1:2]
    ax, ay = polygon[:, 0], polygon[:, 1]
    bx, by = np.roll(ax, -1), np.roll(ay, -1)
    # Edges that straddle the horizontal line through the point, and where they cross it.
    straddle = (ay > y) != (by > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = ax + (y - ay) * (bx - ax) / (by - ay)
    return np.count_nonzero(straddle & (x < crossing), axis=1) % 2 == 1


def distance_to_polygon(points, polygon) -> np.ndarray:
    """Distance (n,) in pixels from each pixel (n, 2) to a closed polygon's outline (m, 2)."""
    polygon = np.asarray(polygon, dtype=np.float64)
    return closest_parameters(points, np.vstack([polygon, polygon[:1]]))[1]


def mesh_to_articulate(mesh):
    """(rest vertices (V, 3), faces (f, 3), the SketchRig to extend or None) of what a person articulates.

    ``mesh`` is a Rig (its rest mesh; a SketchRig is extended), a trimesh (or
    anything with ``vertices`` and ``faces``) or a ``(vertices, faces)`` pair.
    """
    if isinstance(mesh, SketchRig):
        return mesh.rest_vertices, mesh.faces, mesh
    if isinstance(mesh, Rig):
        return mesh.rest_vertices, mesh.faces, None
    if isinstance(mesh, tuple) and len(mesh) == 2:
        vertices, faces = mesh
    else:
        vertices, faces = getattr(mesh, "vertices", None), getattr(mesh, "faces", None)
        if vertices is None or faces is None:
            raise InputTypeError(f"mesh must be a Rig, a SketchRig, a trimesh or a (vertices, faces) pair, "
                                 f"got {type(mesh).__name__}")
    vertices = as_points(vertices, "mesh vertices", min_count=3)
    return vertices, as_faces(faces, len(vertices)), None


# ------------------------------------------------------------------ regions
@dataclass(frozen=True)
class GeneralRegion:
    """The region of general interest V_g (step 1 of §3.2.1).

    Attributes
    ----------
    vertex_ids : (g,) int64
        V_g, sorted.
    g : (g,) float
        Each V_g vertex's 2D distance to the lasso C_g, pixels.
    pixels : (g, 2) float
        V_g projected, pixels.
    camera : Camera
        The view the lasso was drawn in; the specific lasso must use it too.
    lasso : (m, 2) float
        C_g, pixels.
    vertex_count : int
        V, the mesh's vertex count.
    vertices, faces : (V, 3) float and (f, 3) int, optional
        The mesh, which the smooth falloff is computed over.
    """

    vertex_ids: np.ndarray
    g: np.ndarray
    pixels: np.ndarray
    camera: Camera
    lasso: np.ndarray
    vertex_count: int
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


@dataclass(frozen=True)
class Regions:
    """Both regions of interest and the articulation weights (§3.2.1, eq. 4).

    Attributes
    ----------
    general : (g,) int64
        V_g vertex ids.
    specific : (s,) int64
        V_s vertex ids, V_s ⊆ V_g.
    weights : (V,) float
        Articulation weights for every mesh vertex: 1 on V_s, 0 outside V_g,
        falling in between by ``falloff``.
    g, c : (g,) float
        Per V_g vertex: distance to C_g and to C_s, pixels (eq. 4's inputs).
    camera : Camera
    general_lasso, specific_lasso : (m, 2) float
        The lassos, pixels.
    falloff : {"smooth", "paper"}
        How the weights fall between the regions (:mod:`sketchrig_nb.weights`).
    """

    general: np.ndarray
    specific: np.ndarray
    weights: np.ndarray
    g: np.ndarray
    c: np.ndarray
    camera: Camera
    general_lasso: np.ndarray
    specific_lasso: np.ndarray
    falloff: str = "paper"


def _mesh_arrays(surface_or_mesh):
    """(vertices, faces) of a Surface, trimesh, Rig or (vertices, faces) pair."""
    if isinstance(surface_or_mesh, tuple) and len(surface_or_mesh) == 2:
        vertices, faces = surface_or_mesh
    else:
        vertices = getattr(surface_or_mesh, "rest_vertices", getattr(surface_or_mesh, "vertices", None))
        faces = getattr(surface_or_mesh, "faces", None)
        if vertices is None or faces is None:
            raise InputTypeError("expected a Surface, a trimesh.Trimesh, a Rig or a (vertices, faces) pair, "
                            f"got {type(surface_or_mesh).__name__}")
    vertices = as_points(vertices, "vertices", min_count=3)
    return vertices, as_faces(faces, len(vertices))


def _components(faces, vertex_count, selected):
    """Connected-component label (V,) over mesh edges whose both ends are selected."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = edges[selected[edges[:, 0]] & selected[edges[:, 1]]]
    graph = sparse.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])),
                              shape=(vertex_count, vertex_count))
    return connected_components(graph, directed=False)[1]


def select_general(surface_or_mesh, camera, lasso, min_component: int = MIN_COMPONENT,
                   candidates=None, *, behind: float | None = BEHIND) -> GeneralRegion:
    """Select the region of general interest V_g with a lasso (§3.2.1).

    V_a holds the vertices in front of the camera whose projections fall
    inside the lasso. V_g is the connected part of V_a (over mesh edges)
    that contains the vertex nearest the camera among connected parts of
    more than ``min_component`` vertices, so vertices behind the surface
    (the back of the head) or on other pieces of mesh are left out.

    Connectivity alone lets the back of the head in wherever the lasso
    crosses the head's outline: the surface there turns away and runs on,
    connected, round to the back, whose vertices project into the lasso too
    (and into the specific lasso, where they would move fully). So V_a
    keeps only the vertices that lie at most ``behind`` times the region's
    size (half the lasso's width, at the depth of the surface seen through
    it) behind that seen surface: the inside of a lip or an eyelid's shell
    behind the eyeball stay, the far side of the head does not.

    Parameters
    ----------
    surface_or_mesh : Surface, trimesh.Trimesh, Rig or (vertices, faces)
    camera : Camera
    lasso : (m, 2) float
        C_g in canvas pixels, m >= 3, closed implicitly.
    min_component : int
        Connected parts of at most this many vertices are ignored (10).
    candidates : (V,) bool or (k,) int, optional
        Only these vertices may be selected (e.g. the skin, not the eyeballs).
    behind : float or None
        How deep behind the surface seen through the lasso a vertex may be,
        in region sizes (2); None: the paper's rule, connectivity only.

    Returns
    -------
    GeneralRegion

    Raises
    ------
    ValueError
        When the lasso is degenerate or selects no connected set large enough.
    """
    vertices, faces = _mesh_arrays(surface_or_mesh)
    camera = as_camera(camera)
    polygon = _as_lasso(lasso, "the general lasso")
    pixels, depth = camera.project(vertices)
    inside = (depth > camera.near) & points_in_polygon(pixels, polygon)
    if candidates is not None:
        inside &= _as_mask(candidates, len(vertices))
    if not inside.any():
        raise InputError("the general lasso selects no vertex: draw it around a part of the mesh you can see")
    if behind is not None:
        surface = surface_or_mesh if isinstance(surface_or_mesh, Surface) else Surface(vertices, faces)
        inside &= ~_far_behind(surface, camera, vertices, np.flatnonzero(inside), polygon, float(behind))
    labels = _components(faces, len(vertices), inside)
    sizes = np.bincount(labels[inside], minlength=labels.max() + 1)
    eligible = inside & (sizes[labels] > min_component)
    if not eligible.any():
        raise InputError(f"the general lasso selects no connected set of more than {min_component} vertices: "
                         "draw a larger loop, or zoom in so the region covers more of the view")
    distance = np.where(eligible, camera.distances(vertices), np.inf)
    chosen = labels[int(np.argmin(distance))]
    ids = np.flatnonzero(inside & (labels == chosen))
    region_pixels = pixels[ids]
    return GeneralRegion(_frozen(ids), _frozen(distance_to_polygon(region_pixels, polygon)),
                         _frozen(region_pixels), camera, _frozen(polygon), len(vertices), _frozen(vertices),
                         _frozen(faces))


def _far_behind(surface, camera, vertices, ids, polygon, behind):
    """(V,) bool: which of the vertices ``ids`` lie more than ``behind`` region sizes behind the seen surface.

    The region's size is half the lasso's larger image extent, in world
    units at the median distance of the surface seen through it.
    """
    far = np.zeros(len(vertices), dtype=bool)
    depth = surface.depth_behind(camera, vertices[ids])
    seen = camera.distances(vertices[ids]) - depth
    world_per_pixel = 2 * np.tan(np.radians(camera.fov) / 2) / camera.zoom / camera.height * float(np.median(seen))
    far[ids] = depth > behind * 0.5 * float(np.ptp(polygon, axis=0).max()) * world_per_pixel
    return far


def _as_mask(candidates, count):
    candidates = np.asarray(candidates)
    if candidates.dtype == bool:
        if candidates.shape != (count,):
            raise InputError(f"candidates must be a ({count},) mask, got shape {candidates.shape}")
        return candidates
    mask = np.zeros(count, dtype=bool)
    mask[candidates.astype(np.int64)] = True
    return mask


def _frozen(array):
    array = np.array(array, copy=True)
    array.setflags(write=False)
    return array


def select_specific(general: GeneralRegion, lasso, camera: Camera | None = None, *,
                    falloff: str = "smooth") -> Regions:
    """Select V_s ⊆ V_g with a second lasso and give V_g its articulation weights (§3.2.1, eq. 4).

    Parameters
    ----------
    general : GeneralRegion
        From :func:`select_general`.
    lasso : (m, 2) float
        C_s in canvas pixels.
    camera : Camera, optional
        The camera the lasso was drawn in; must be the general lasso's,
        since g_i and c_i are distances in one image.
    falloff : {"smooth", "paper"}
        ``"smooth"`` (default): 1 on V_s, 0 outside V_g and the smoothest
        fall over the mesh in between (:func:`~sketchrig_nb.weights.smooth_weights`),
        which leaves no crease along the lassos and no tent inside them.
        ``"paper"``: eq. 4's ratio g_i / (g_i + c_i) as published.

    Returns
    -------
    Regions
    """
    if not isinstance(general, GeneralRegion):
        raise InputTypeError(f"general must be the GeneralRegion of select_general, got {type(general).__name__}")
    if falloff not in FALLOFFS:
        raise InputError(f"falloff must be one of {FALLOFFS}, got {falloff!r}")
    if falloff == "smooth" and general.faces is None:
        raise InputError("this GeneralRegion carries no mesh, so the smooth falloff cannot be computed: "
                         "make it with select_general, or pass falloff='paper'")
    if camera is not None and as_camera(camera) != general.camera:
        raise InputError("the camera moved between the two lassos; the weights compare distances in one image, "
                         "so draw the specific lasso in the view of the general one (or redo both)")
    polygon = _as_lasso(lasso, "the specific lasso")
    in_specific = points_in_polygon(general.pixels, polygon)
    if not in_specific.any():
        raise InputError("the specific lasso selects no vertex of the general region: draw it inside the "
                         "general lasso, around the part that should move fully")
    c = distance_to_polygon(general.pixels, polygon)
    specific = general.vertex_ids[in_specific]
    if falloff == "smooth":
        weights = smooth_weights(general.vertices, general.faces, general.vertex_ids, specific)
    else:
        weights = np.zeros(general.vertex_count)
        weights[general.vertex_ids] = articulation_weights(general.g, c, in_specific)
    return Regions(general.vertex_ids, _frozen(specific), _frozen(weights), general.g,
                   _frozen(c), general.camera, general.lasso, _frozen(polygon), falloff)


def select_regions(surface_or_mesh, camera, general_lasso, specific_lasso, min_component: int = MIN_COMPONENT,
                   *, specific_camera: Camera | None = None, candidates=None, falloff: str = "smooth",
                   behind: float | None = BEHIND) -> Regions:
    """Both lassos of §3.2.1 at once: :func:`select_general` then :func:`select_specific`.

    ``specific_camera`` is the camera of the specific lasso when it was
    drawn in another view (which is refused); ``camera`` by default.
    ``falloff`` is :func:`select_specific`'s (``"paper"``: eq. 4 as published),
    ``behind`` :func:`select_general`'s (None: connectivity alone, as published).
    """
    general = select_general(surface_or_mesh, camera, general_lasso, min_component, candidates, behind=behind)
    return select_specific(general, specific_lasso, camera if specific_camera is None else specific_camera,
                           falloff=falloff)


# ------------------------------------------------------------------- curves
def _anchor_count(length_px: float) -> int:
    """Points of a reference curve: about one per 6 px, 8 to 40 (enough for eq. 7's rotations)."""
    return int(np.clip(round(length_px / 6.0) + 1, 8, 40))


def _regularise(points, camera, count, smoothing):
    """Resample, lightly smooth (triangle filter) and resample again to regular spacing (§3.2.2)."""
    if polyline_length(points) <= 0:
        raise InputError("the reference curve has no length: select or draw a longer region")
    if count is None:
        pixels, _ = camera.project(points)
        count = _anchor_count(polyline_length(pixels))
    dense = resample(points, max(4 * count, 16))
    dense = triangle_smooth(dense, int(smoothing) * 4) if smoothing else dense
    return resample(dense, count)


def _triangle_filter(points, size):
    """Eq. 5 with the window truncated and renormalised at the ends.

    :func:`curves.triangle_smooth` pins the endpoints, which suits a drawn
    curve; here the points are a whole region ordered by x, and its first
    and last vertices sit anywhere across the region's width. Averaging the
    ends over the half-window puts them on the region's middle line instead.
    """
    half = max(int(size) // 2, 0)
    if half == 0 or len(points) < 3:
        return points.copy()
    kernel = (half + 1 - np.abs(np.arange(-half, half + 1))).astype(np.float64)
    # FFT convolution: a region may hold tens of thousands of vertices and
    # the kernel a third of them.
    norm = fftconvolve(np.ones(len(points)), kernel, mode="same")
    return fftconvolve(points, kernel[:, None], mode="same", axes=0) / norm[:, None]


def estimate_reference_curve(vertices, regions: Regions, camera: Camera | None = None, count: int | None = None,
                             smoothing: int = 5) -> np.ndarray:
    """Estimate a skeletal reference curve C_r from V_s (§3.2.2, eq. 5).

    V_s is ordered by projected x, or by y when its y extent is larger; the
    ordered 3D points are smoothed by a triangle filter of width |C_r|/3
    (eq. 5), then lightly smoothed again and resampled to regular spacing.

    Parameters
    ----------
    vertices : (V, 3) float
        Rest mesh, world units.
    regions : Regions
    camera : Camera, optional
        The regions' camera by default.
    count : int, optional
        Points of the result; by default about one per 6 px of its image.
    smoothing : int
        Width of the light smoothing, in result points (0: none).

    Returns
    -------
    (count, 3) float
        World points.
    """
    if not isinstance(regions, Regions):
        raise InputTypeError(f"regions must be the Regions of select_regions, got {type(regions).__name__}")
    vertices = as_points(vertices, "vertices", min_count=3)
    camera = regions.camera if camera is None else as_camera(camera)
    if len(regions.specific) < 2:
        raise InputError("the specific region holds fewer than 2 vertices: draw a larger specific lasso "
                         "or sketch the reference curve")
    points = vertices[regions.specific]
    pixels, _ = camera.project(points)
    extent = pixels.max(axis=0) - pixels.min(axis=0)
    axis = 1 if extent[1] > extent[0] else 0
    ordered = points[np.argsort(pixels[:, axis], kind="stable")]
    smoothed = _triangle_filter(ordered, len(ordered) // 3)
    return _regularise(smoothed, camera, count, smoothing)


def reference_from_stroke(surface, camera, stroke, count: int | None = None, smoothing: int = 5) -> np.ndarray:
    """A sketched reference curve: the stroke projected onto the mesh (§3.2.2), smoothed, resampled.

    Parameters
    ----------
    surface : Surface or (vertices, faces)
    camera : Camera
    stroke : (m, 2) float
        Canvas pixels.
    count, smoothing
        As for :func:`estimate_reference_curve`.

    Returns
    -------
    (count, 3) float
        World points on (or, after smoothing, just under) the surface.
    """
    if not isinstance(surface, Surface):
        surface = Surface(*_mesh_arrays(surface))
    camera = as_camera(camera)
    curve = project_stroke(surface, camera, stroke, count=64)
    return _regularise(curve.points(surface.vertices), camera, count, smoothing)


def target_curve(camera: Camera, reference, stroke, *, pairing: str = "image") -> np.ndarray:
    """The 3D target curve C_t of §3.2.2 from a target stroke.

    The stroke is reversed by the reversal rule, resampled to the
    reference's n points, and each point is put on its pixel ray at the
    distance of the matching reference point from the camera (d_1..d_n).

    Which point of the stroke goes with reference point i: by default the
    one at the same fraction of the stroke's length as r_i is of the
    reference's *image* (``pairing="image"``). The reference is evenly spaced
    in 3D, so where it recedes from the camera its image is not evenly
    spaced; the paper's even fractions of the stroke (``pairing="even"``)
    then slide each t_i along the curve away from where r_i was drawn to go.
    Eq. 6 reads that slide as a turn of every segment, eq. 7 turns each
    vertex's offset from the curve by it, and vertices far from the curve
    (a curve estimated through the head, eq. 5) swing by centimetres: a
    fold down the middle of a mouth, or a seam where two such deformers
    meet. With image pairing a stroke that is the reference's image moved
    rigidly gives a target that is the reference moved rigidly.

    Parameters
    ----------
    camera : Camera
        The camera the target stroke was drawn in (it may differ from the
        regions' camera: the view may move after the reference is made).
    reference : (n, 3) float
        World points.
    stroke : (m, 2) float
        Canvas pixels.
    pairing : {"image", "even"}
        The fractions of the stroke paired with the reference points: the
        reference's image arc-length fractions, or the paper's even ones.

    Returns
    -------
    (n, 3) float
        World points.
    """
    camera = as_camera(camera)
    reference = as_points(reference, "reference", min_count=2)
    stroke = as_stroke(stroke, "target stroke")
    if pairing not in PAIRINGS:
        raise InputError(f"pairing must be one of {PAIRINGS}, got {pairing!r}")
    reference_pixels, depth = camera.project(reference)
    if np.any(depth <= camera.near):
        raise InputError("the reference curve is behind this camera, so the target cannot be placed at its "
                         "depth: turn the camera back towards the region before drawing the target")
    # Arc-length fractions of the (reversal-ruled) stroke, each put at its reference
    # point's distance; "even" is the paper's pairing and posing's correspondence="fixed".
    drawn = TargetCurve(orient_like(stroke, reference_pixels))    # refuses a stroke of zero length
    fractions = None
    if pairing == "image":
        steps = np.linalg.norm(np.diff(reference_pixels, axis=0), axis=1)
        if steps.sum() > 0:
            fractions = np.concatenate([[0.0], np.cumsum(steps)]) / steps.sum()
    target = fixed_targets(CameraModel(camera), drawn, reference, fractions)
    target_depth = camera.project(target)[1]
    if np.any(target_depth <= camera.near) or np.any(target_depth >= camera.far):
        raise InputError("the target stroke does not reach the mesh's depth range in this view (its ends run "
                         "off towards the edge of the view): draw it nearer the reference curve")
    return target


# ----------------------------------------------------------------- all four
def make_deformer(mesh, camera: Camera, general_lasso, specific_lasso, target_stroke, reference_stroke=None, *,
                  target_camera: Camera | None = None, name: str = "deformer", candidates=None,
                  pairing: str = "image", falloff: str = "smooth", behind: float | None = BEHIND,
                  **options) -> SketchDeformer:
    """One deformer from the four strokes of §3.2 (Figure 4).

    Parameters
    ----------
    mesh : Surface, trimesh.Trimesh, Rig or (vertices, faces)
        The rest mesh.
    camera : Camera
        The view of the lassos (and of the reference stroke).
    general_lasso, specific_lasso : (m, 2) float
        C_g and C_s, pixels.
    target_stroke : (m, 2) float
        C_t, pixels, drawn through ``target_camera`` (``camera`` by default).
    reference_stroke : (m, 2) float, optional
        A sketched C_r; estimated from V_s when omitted.
    name : str
    candidates : optional
        Vertices that may be selected (see :func:`select_general`).
    pairing : {"image", "even"}
        How the target stroke is paired with the reference (:func:`target_curve`).
    falloff : {"smooth", "paper"}
        How the weights fall between the regions (:func:`select_specific`).
    behind : float or None
        How deep behind the seen surface V_g may reach (:func:`select_general`).
    **options
        Passed to :class:`SketchDeformer` (``interpolation``, ``sphere``,
        ``constraint``, ``bounds``, ``threshold_px``).
    """
    vertices, faces = _mesh_arrays(mesh)
    # One ray-casting structure for the general lasso's depth rule and the sketched reference.
    surface = mesh if isinstance(mesh, Surface) else Surface(vertices, faces)
    regions = select_regions(surface, camera, general_lasso, specific_lasso, candidates=candidates,
                             falloff=falloff, behind=behind)
    if reference_stroke is None:
        reference = estimate_reference_curve(vertices, regions)
    else:
        reference = reference_from_stroke(surface, camera, reference_stroke)
    target = target_curve(camera if target_camera is None else target_camera, reference, target_stroke,
                          pairing=pairing)
    return SketchDeformer(vertices, regions, reference, target, camera, name=name, **options)
