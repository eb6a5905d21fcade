"""Regions and weights (§3.2.1, eq. 4), reference (§3.2.2, eq. 5) and target curves."""
import cv2
import numpy as np
import pytest
import trimesh
from scipy.spatial import Delaunay

from sketchrig_nb.articulation import (
    GeneralRegion,
    Regions,
    articulation_weights,
    distance_to_polygon,
    estimate_reference_curve,
    make_deformer,
    points_in_polygon,
    reference_from_stroke,
    select_general,
    select_regions,
    select_specific,
    target_curve,
)
from sketchrig_nb.camera import Camera
from sketchrig_nb.curves import polyline_length
from sketchrig_nb.rigs.sketch import SketchDeformer
from sketchrig_nb.surface import Surface

RNG = np.random.default_rng(11)
CAMERA = Camera.look_at([0, 0, 6], [0, 0, 0], fov=30, width=400, height=400)


def circle(center, radius, count=120):
    t = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.column_stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)])


def rectangle(x0, y0, x1, y1):
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def disc(rings=30, spokes=72, radius=1.5):
    """A flat polar disc facing +z: vertices lie on rings and spokes (rays from the centre)."""
    r = np.repeat(np.linspace(radius / rings, radius, rings), spokes)
    t = np.tile(np.linspace(0, 2 * np.pi, spokes, endpoint=False), rings)
    xy = np.vstack([[0, 0], np.column_stack([r * np.cos(t), r * np.sin(t)])])
    faces = Delaunay(xy).simplices
    return np.column_stack([xy, np.zeros(len(xy))]), faces, r, t


def sphere():
    return trimesh.creation.icosphere(subdivisions=4, radius=1.0)


# ---------------------------------------------------------------- geometry
def test_points_in_polygon_and_distance_agree_with_opencv():
    polygon = circle((200, 200), 80, 17) + RNG.normal(0, 8, (17, 2))
    points = RNG.uniform(80, 320, (400, 2))
    contour = polygon.astype(np.float32).reshape(-1, 1, 2)
    signed = np.array([cv2.pointPolygonTest(contour, (float(x), float(y)), True) for x, y in points])
    inside = points_in_polygon(points, polygon)
    clear = np.abs(signed) > 1e-3
    np.testing.assert_array_equal(inside[clear], signed[clear] > 0)
    np.testing.assert_allclose(distance_to_polygon(points, polygon), np.abs(signed), atol=1e-3)


# ----------------------------------------------------------------- regions
def test_hidden_back_of_a_sphere_is_not_selected():
    mesh = sphere()
    lasso = circle((200, 200), 60)
    region = select_general(mesh, CAMERA, lasso)
    pixels, _ = CAMERA.project(mesh.vertices)
    inside = points_in_polygon(pixels, lasso)
    front, back = inside & (mesh.vertices[:, 2] > 0), inside & (mesh.vertices[:, 2] < 0)
    assert back.sum() > 10                       # V_a holds the back too ...
    np.testing.assert_array_equal(region.vertex_ids, np.flatnonzero(front))   # ... V_g does not
    assert isinstance(region, GeneralRegion)
    assert np.all(region.g > 0) and np.all(region.g <= 60 + 1e-9)


def test_a_lasso_across_the_outline_does_not_reach_round_to_the_back():
    """Connected round the rim, the far side projects into the lasso too; V_g stops 2 region sizes behind."""
    mesh = sphere()
    rim = CAMERA.project(np.array([[1.0, 0.0, 0.0]]))[0][0]
    radius = np.linalg.norm(CAMERA.project(np.array([[1.0, 0.35, 0.0]]))[0][0] - rim)
    lasso = circle(rim, radius, 60)
    paper = select_general(mesh, CAMERA, lasso, behind=None)
    region = select_general(mesh, CAMERA, lasso)
    z_paper, z = mesh.vertices[paper.vertex_ids, 2], mesh.vertices[region.vertex_ids, 2]
    assert np.sum(z_paper < -0.3) > 20 and np.all(z > -0.3)
    # What is kept is the seen side and its rim: the region is still one connected piece around the rim.
    assert set(region.vertex_ids) < set(paper.vertex_ids) and np.sum(z > 0) == np.sum(z_paper > 0)


def test_nearest_large_connected_set_wins_and_small_ones_are_ignored():
    far = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    near = trimesh.creation.icosphere(subdivisions=3, radius=0.4)
    near.apply_translation([0, 0, 1.5])           # in front of the far sphere
    speck = trimesh.Trimesh([[0, 0, 3.0], [0.02, 0, 3.0], [0, 0.02, 3.0]], [[0, 1, 2]])   # 3 vertices, nearest
    mesh = trimesh.util.concatenate([far, near, speck])
    region = select_general(mesh, CAMERA, circle((200, 200), 90))
    chosen = mesh.vertices[region.vertex_ids]
    assert np.all(np.linalg.norm(chosen - [0, 0, 1.5], axis=1) < 0.41)
    # Restricting the candidates to the far sphere selects its front instead.
    candidates = np.zeros(len(mesh.vertices), dtype=bool)
    candidates[: len(far.vertices)] = True
    region = select_general(mesh, CAMERA, circle((200, 200), 90), candidates=candidates)
    assert np.all(region.vertex_ids < len(far.vertices))


def test_weights_are_eq_4_and_fall_monotonically_along_rays():
    vertices, faces, r, t = disc()
    center = CAMERA.project([[0, 0, 0]])[0][0]
    outer = CAMERA.project([[1.2, 0, 0]])[0][0][0] - center[0]
    inner = CAMERA.project([[0.5, 0, 0]])[0][0][0] - center[0]
    regions = select_regions((vertices, faces), CAMERA, circle(center, outer, 360), circle(center, inner, 360),
                             falloff="paper")
    w = regions.weights
    assert isinstance(regions, Regions) and regions.falloff == "paper"
    np.testing.assert_array_equal(w[regions.specific], 1.0)
    outside = np.setdiff1d(np.arange(len(vertices)), regions.general)
    np.testing.assert_array_equal(w[outside], 0.0)
    assert np.all((w >= 0) & (w <= 1))
    rest = ~np.isin(regions.general, regions.specific)
    np.testing.assert_allclose(w[regions.general][rest], regions.g[rest] / (regions.g[rest] + regions.c[rest]))
    # Along every spoke the weight is 1 inside V_s and falls towards the edge of V_g.
    ids = np.arange(1, len(vertices))
    for angle in np.unique(t):
        spoke = ids[np.isclose(t, angle)]
        spoke = spoke[np.argsort(r[spoke - 1])]
        spoke = spoke[np.isin(spoke, regions.general)]
        assert np.all(np.diff(w[spoke]) <= 1e-12)
        assert w[spoke[0]] == 1.0 and w[spoke[-1]] < 0.1


def test_articulation_weights_formula():
    g = np.array([10.0, 5.0, 0.0, 3.0])
    c = np.array([0.0, 5.0, 4.0, 1.0])
    np.testing.assert_allclose(articulation_weights(g, c, np.array([False, False, False, True])),
                               [1.0, 0.5, 0.0, 1.0])


def test_two_step_selection_equals_one_step():
    mesh = sphere()
    general = select_general(mesh, CAMERA, circle((200, 200), 70))
    two = select_specific(general, circle((210, 190), 25), CAMERA)
    one = select_regions(mesh, CAMERA, circle((200, 200), 70), circle((210, 190), 25))
    np.testing.assert_array_equal(two.weights, one.weights)
    np.testing.assert_array_equal(two.specific, one.specific)
    assert set(two.specific) <= set(two.general)


# ----------------------------------------------------------- bad regions
def test_bad_lassos_raise_sentences():
    mesh = sphere()
    with pytest.raises(ValueError, match="at least 3"):
        select_general(mesh, CAMERA, [[0, 0], [10, 10]])
    with pytest.raises(ValueError, match="no area"):
        select_general(mesh, CAMERA, [[0, 0], [10, 10], [20, 20], [5, 5]])
    with pytest.raises(ValueError, match="selects no vertex"):
        select_general(mesh, CAMERA, rectangle(0, 0, 20, 20))
    specks = trimesh.util.concatenate([
        trimesh.Trimesh(np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]]) + [x, 0, 0], [[0, 1, 2]])
        for x in np.linspace(-0.5, 0.5, 6)])
    with pytest.raises(ValueError, match="no connected set of more than 10"):
        select_general(specks, CAMERA, circle((200, 200), 100))
    general = select_general(mesh, CAMERA, circle((200, 200), 50))
    with pytest.raises(ValueError, match="specific lasso selects no vertex"):
        select_specific(general, circle((330, 330), 20))
    with pytest.raises(ValueError, match="camera moved between the two lassos"):
        select_specific(general, circle((200, 200), 20), CAMERA.orbit(azimuth=10))
    with pytest.raises(ValueError, match="camera moved"):
        select_regions(mesh, CAMERA, circle((200, 200), 50), circle((200, 200), 20),
                       specific_camera=CAMERA.orbit(elevation=5))
    with pytest.raises(TypeError, match="Surface"):
        select_general("mesh", CAMERA, circle((200, 200), 50))


# ----------------------------------------------------------------- curves
def strip():
    """A flat 4 x 1 strip facing the camera, finely meshed."""
    mesh = trimesh.creation.box(extents=[4.0, 1.0, 0.01])
    mesh = mesh.subdivide_to_size(0.05)
    return mesh


def test_estimated_reference_curve_follows_the_region_by_its_longer_axis():
    mesh = strip()
    left, top = CAMERA.project([[-1.5, 0.3, 0]])[0][0]
    right, bottom = CAMERA.project([[1.5, -0.3, 0]])[0][0]
    regions = select_regions(mesh, CAMERA, rectangle(left - 20, top - 20, right + 20, bottom + 20),
                             rectangle(left, top, right, bottom))
    curve = estimate_reference_curve(mesh.vertices, regions)
    pixels, _ = CAMERA.project(curve)
    assert np.all(np.diff(pixels[:, 0]) > 0)                            # ordered by x
    np.testing.assert_allclose(curve[:, 1], 0.0, atol=0.05)              # a skeletal middle line
    assert polyline_length(curve) > 2.5
    lengths = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    np.testing.assert_allclose(lengths, lengths.mean(), rtol=1e-2)      # regular spacing
    # Turned on its side, the same region is ordered by y.
    rotated = mesh.copy().apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1]))
    (left, top), (right, bottom) = CAMERA.project([[-0.3, 1.5, 0], [0.3, -1.5, 0]])[0]
    regions = select_regions(rotated, CAMERA, rectangle(left - 20, top - 20, right + 20, bottom + 20),
                             rectangle(left, top, right, bottom))
    curve = estimate_reference_curve(rotated.vertices, regions)
    pixels, _ = CAMERA.project(curve)
    assert np.all(np.diff(pixels[:, 1]) > 0)
    np.testing.assert_allclose(curve[:, 0], 0.0, atol=0.05)


def test_reference_from_stroke_lies_on_the_surface_regularly_spaced():
    mesh = sphere()
    stroke = np.column_stack([np.linspace(150, 250, 30), 200 + 20 * np.sin(np.linspace(0, 3, 30))])
    stroke += RNG.normal(0, 0.5, stroke.shape)
    curve = reference_from_stroke(Surface(mesh.vertices, mesh.faces), CAMERA, stroke)
    np.testing.assert_allclose(np.linalg.norm(curve, axis=1), 1.0, atol=0.01)
    lengths = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    np.testing.assert_allclose(lengths, lengths.mean(), rtol=1e-2)
    pixels, _ = CAMERA.project(curve)
    assert np.linalg.norm(pixels[0] - stroke[0]) < 5 and np.linalg.norm(pixels[-1] - stroke[-1]) < 5


def test_target_curve_is_reversed_resampled_and_at_the_reference_distances():
    mesh = sphere()
    reference = reference_from_stroke(mesh, CAMERA, [[150, 200], [250, 200]], count=12)
    stroke = np.column_stack([np.linspace(150, 250, 40), np.full(40, 230.0)])
    for pairing in ("image", "even"):
        target = target_curve(CAMERA, reference, stroke, pairing=pairing)
        np.testing.assert_allclose(target_curve(CAMERA, reference, stroke[::-1], pairing=pairing), target)
        assert target.shape == reference.shape
        np.testing.assert_allclose(CAMERA.distances(target), CAMERA.distances(reference))
        pixels, _ = CAMERA.project(target)
        np.testing.assert_allclose(pixels[:, 1], 230.0, atol=1e-9)
        np.testing.assert_allclose(pixels[[0, -1], 0], [150, 250], atol=1e-9)
    # The paper's pairing: even fractions of the stroke.
    pixels, _ = CAMERA.project(target)
    np.testing.assert_allclose(np.diff(pixels[:, 0]), 100 / 11, atol=1e-9)
    with pytest.raises(ValueError, match="pairing must be one of"):
        target_curve(CAMERA, reference, stroke, pairing="odd")


def test_image_pairing_carries_a_moved_image_of_the_reference_rigidly():
    """A stroke that is the reference's image shifted gives t_i on the ray of r_i's pixel shifted.

    On a sphere the reference (even in 3D) is uneven in the image; the
    paper's even pairing slides the targets along the curve, which eq. 6
    turns into a rotation of every segment (the cause of issue 25's seams).
    """
    mesh = sphere()
    reference = reference_from_stroke(mesh, CAMERA, [[120, 200], [280, 200]], count=16)
    reference_pixels, _ = CAMERA.project(reference)
    shift = np.array([3.0, 25.0])
    target = target_curve(CAMERA, reference, reference_pixels + shift)
    np.testing.assert_allclose(CAMERA.project(target)[0], reference_pixels + shift, atol=1e-9)
    # Nearly a rigid turn about the camera: eq. 6's relative turns (after the first) stay small and even,
    # where the even pairing's swing from 0.1 to 2 degrees along the curve.
    from sketchrig_nb.interpolation import segment_rotations
    image_turns = np.degrees(segment_rotations(reference, target)[1][1:])
    even = target_curve(CAMERA, reference, reference_pixels + shift, pairing="even")
    even_turns = np.degrees(segment_rotations(reference, even)[1][1:])
    assert image_turns.max() < 0.2 and np.ptp(image_turns) < 0.06
    assert even_turns.max() > 5 * image_turns.max()


def test_bad_target_strokes_raise_sentences():
    mesh = sphere()
    reference = reference_from_stroke(mesh, CAMERA, [[150, 200], [250, 200]], count=12)
    with pytest.raises(ValueError, match="zero length"):
        target_curve(CAMERA, reference, [[100, 100], [100, 100]])
    with pytest.raises(ValueError, match="at least 2"):
        target_curve(CAMERA, reference, [[100, 100]])
    behind = Camera.look_at([0, 0, 6], [0, 0, 12], width=400, height=400)
    with pytest.raises(ValueError, match="behind this camera"):
        target_curve(behind, reference, [[100, 100], [200, 100]])
    # (1e6 px: farther than that a stroke is refused as off any canvas, see test_validation)
    with pytest.raises(ValueError, match="depth range"):
        target_curve(CAMERA, reference, [[200, 200], [1e6, 200]])


def test_make_deformer_from_four_strokes():
    mesh = sphere()
    deformer = make_deformer(mesh, CAMERA, circle((200, 200), 80), circle((200, 200), 30),
                             [[170, 230], [230, 230]], reference_stroke=[[170, 200], [230, 200]], name="nose")
    assert isinstance(deformer, SketchDeformer)
    assert deformer.name == "nose" and deformer.method == "rotation"
    assert np.all(mesh.vertices[deformer.vertex_ids][:, 2] > 0)
