"""Sketch deformers (§3.2.4, eq. 7) and the rig they form."""
import numpy as np
import pytest
import trimesh

from sketchrig_nb.articulation import (
    estimate_reference_curve,
    reference_from_stroke,
    select_regions,
    target_curve,
)
from sketchrig_nb.camera import Camera
from sketchrig_nb.io import load_rig, save_rig
from sketchrig_nb.posing import pose
from sketchrig_nb.rigs.base import Rig
from sketchrig_nb.rigs.sketch import MeshConstraint, SketchDeformer, SketchRig, SphereConstraint
from sketchrig_nb.surface import Surface, project_stroke

RNG = np.random.default_rng(3)
CAMERA = Camera.look_at([0, 0, 8], [0, 0, 0], fov=30, width=480, height=360)


def grid(nx=81, ny=41, width=6.0, height=3.0):
    """A flat, finely meshed rectangle in z = 0 facing the camera."""
    x, y = np.meshgrid(np.linspace(-width / 2, width / 2, nx), np.linspace(-height / 2, height / 2, ny))
    vertices = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    index = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = index[:-1, :-1].ravel(), index[:-1, 1:].ravel(), index[1:, 1:].ravel(), index[1:, :-1].ravel()
    faces = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return vertices, faces


def px(points, camera=CAMERA):
    return camera.project(np.atleast_2d(points))[0]


def to_polyline(points, polyline):
    """Distance (m,) from points (m, k) to a polyline (n, k)."""
    start, edge = polyline[:-1], np.diff(polyline, axis=0)
    rel = points[:, None] - start[None]
    u = np.clip(np.einsum("mnk,nk->mn", rel, edge) / np.einsum("nk,nk->n", edge, edge), 0, 1)
    return np.linalg.norm(rel - u[..., None] * edge[None], axis=2).min(axis=1)


def circle(center, radius, count=90):
    t = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.column_stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)])


def world_circle(center, radius, camera=CAMERA):
    """A lasso around a world circle in the z = 0 plane."""
    centre = px(center, camera)[0]
    edge = px(np.asarray(center) + [radius, 0, 0], camera)[0]
    return circle(centre, np.linalg.norm(edge - centre))


def plane_deformer(center_x, lift, interpolation="auto", name="d", bend=False, **options):
    """A deformer on the grid around x = center_x that lifts (and optionally bends) a horizontal curve."""
    vertices, faces = grid()
    regions = select_regions((vertices, faces), CAMERA, world_circle([center_x, 0, 0], 1.3),
                             world_circle([center_x, 0, 0], 0.7))
    # 17 points 0.075 apart: the reference points are grid vertices.
    reference = np.column_stack([np.linspace(center_x - 0.6, center_x + 0.6, 17), np.zeros(17), np.zeros(17)])
    pixels = px(reference)
    s = np.linspace(0, 1, 17)
    drop = lift * (s ** 2 if bend else np.ones_like(s))
    target = target_curve(CAMERA, reference, pixels - np.column_stack([np.zeros(17), drop]))
    return SketchDeformer(vertices, regions, reference, target, CAMERA, interpolation=interpolation,
                          name=name, **options), regions


@pytest.fixture(scope="module")
def plane_rig():
    vertices, faces = grid()
    deformers = [plane_deformer(-2.0, 25, name="left")[0],
                 plane_deformer(0.0, 30, name="middle", bend=True, interpolation="rotation")[0],
                 plane_deformer(2.0, -20, name="right")[0]]
    return SketchRig(vertices, faces, deformers)


# --------------------------------------------------------------- deformer
def test_rest_pose_is_the_rest_mesh_exactly(plane_rig):
    np.testing.assert_array_equal(plane_rig.deform(plane_rig.rest), plane_rig.rest_vertices)
    ids = RNG.choice(plane_rig.n_vertices, 200, replace=False)
    np.testing.assert_array_equal(plane_rig.deform(np.zeros(3), ids), plane_rig.rest_vertices[ids])
    for deformer in plane_rig.deformers:
        np.testing.assert_array_equal(deformer.displacement(0.0), 0.0)


@pytest.mark.parametrize("method", ["linear", "rotation"])
def test_alpha_one_carries_reference_points_onto_the_target(method):
    vertices, faces = grid()
    deformer, regions = plane_deformer(0.0, 30, interpolation=method, bend=True)
    rig = SketchRig(vertices, faces, [deformer])
    # The reference points are mesh vertices with weight 1: exactly on target.
    on_curve = np.flatnonzero((np.abs(vertices[:, 1]) < 1e-12) & (np.abs(vertices[:, 0]) <= 0.6 + 1e-9))
    assert np.all(regions.weights[on_curve] == 1.0)
    posed = rig.deform([1.0], on_curve)
    chosen = np.isin(vertices[on_curve, 0].round(6), deformer.reference[:, 0].round(6))
    np.testing.assert_allclose(posed[chosen], deformer.target, atol=1e-9)
    # And an anchored curve drawn along the reference lands on the target stroke.
    curve = project_stroke(Surface(vertices, faces), CAMERA, px(deformer.reference), count=25)
    moved = curve.points(rig.deform([1.0]))
    span = np.linalg.norm(deformer.target[-1] - deformer.target[0])
    assert to_polyline(moved, deformer.target).max() < 0.01 * span
    assert to_polyline(px(moved), px(deformer.target)).max() < 1.0


def test_vertices_outside_the_regions_never_move(plane_rig):
    inside = np.zeros(plane_rig.n_vertices, dtype=bool)
    for deformer in plane_rig.deformers:
        inside[deformer.vertex_ids] = True
    for _ in range(10):
        x = RNG.uniform(0, 1, 3)
        posed = plane_rig.deform(x)
        np.testing.assert_array_equal(posed[~inside], plane_rig.rest_vertices[~inside])
        assert np.abs(posed[inside] - plane_rig.rest_vertices[inside]).max() > 0


def test_subset_evaluation_equals_full_evaluation(plane_rig):
    for _ in range(10):
        x = RNG.uniform(0, 1, 3)
        ids = RNG.choice(plane_rig.n_vertices, 150, replace=False)
        np.testing.assert_array_equal(plane_rig.deform(x, ids), plane_rig.deform(x)[ids])
    ids = np.array([5, 5, 7])
    np.testing.assert_array_equal(plane_rig.deform([0.5, 0.5, 0.5], ids), plane_rig.deform([0.5] * 3)[ids])


def test_displacements_add_independently_of_order(plane_rig):
    vertices, faces = grid()
    overlapping = [plane_deformer(0.0, 30, name="lift")[0], plane_deformer(0.3, 20, name="bend", bend=True,
                                                                           interpolation="rotation")[0]]
    one, two = SketchRig(vertices, faces, overlapping), SketchRig(vertices, faces, overlapping[::-1])
    x = np.array([0.7, 0.4])
    np.testing.assert_allclose(one.deform(x), two.deform(x[::-1]), atol=1e-12)
    separate = [SketchRig(vertices, faces, [d]).deform([a]) - vertices for d, a in zip(overlapping, x)]
    np.testing.assert_allclose(one.deform(x), vertices + separate[0] + separate[1], atol=1e-12)


def test_linear_deformation_is_a_pure_translation_and_rotation_is_rigid_about_the_target_point():
    """Figure 6: linear moves every vertex by w(t_i − r_i); rotation turns offsets about t_i."""
    vertices, faces = grid()
    for method in ("linear", "rotation"):
        deformer, _ = plane_deformer(0.0, 40, interpolation=method, bend=True)
        for alpha in (0.3, 1.0):
            moved = deformer._moved(alpha, deformer.gather())
            curve = deformer.interpolation.curve(alpha)
            k, u = deformer.segment, deformer.fraction
            target_point = curve[k] + u[:, None] * (curve[k + 1] - curve[k])
            offset_now = moved - target_point
            if method == "linear":
                np.testing.assert_allclose(offset_now, deformer.offsets, atol=1e-12)
            else:
                np.testing.assert_allclose(np.linalg.norm(offset_now, axis=1),
                                           np.linalg.norm(deformer.offsets, axis=1), atol=1e-12)
    # Past the end of a bent curve, rotation swings vertices further than linear does (Figure 6b).
    rotation, _ = plane_deformer(0.0, 40, interpolation="rotation", bend=True)
    linear, _ = plane_deformer(0.0, 40, interpolation="linear", bend=True)
    beyond = np.flatnonzero(rotation.parameters == 1.0)
    assert beyond.size
    swing = np.linalg.norm(rotation.displacement(1.0)[beyond], axis=1)
    shift = np.linalg.norm(linear.displacement(1.0)[beyond], axis=1)
    assert swing.max() > shift.max()


def test_auto_picks_linear_when_endpoints_stay_within_ten_pixels():
    vertices, faces = grid()
    regions = select_regions((vertices, faces), CAMERA, world_circle([0, 0, 0], 1.2), world_circle([0, 0, 0], 0.5))
    reference = np.column_stack([np.linspace(-0.6, 0.6, 13), np.zeros(13), np.zeros(13)])
    bump = np.column_stack([np.zeros(13), 30 * np.sin(np.linspace(0, np.pi, 13))])
    blink = target_curve(CAMERA, reference, px(reference) + bump)
    assert SketchDeformer(vertices, regions, reference, blink, CAMERA).method == "linear"
    lift = target_curve(CAMERA, reference, px(reference) + bump + [0, 12])
    assert SketchDeformer(vertices, regions, reference, lift, CAMERA).method == "rotation"
    assert SketchDeformer(vertices, regions, reference, blink, CAMERA, interpolation="rotation").method == "rotation"


# ------------------------------------------------------------ constraints
def eyelid_scene():
    """An eyeball (unit sphere) under a lid: the front cap of a sphere of radius 1.1."""
    shell = trimesh.creation.icosphere(subdivisions=4, radius=1.1)
    keep = shell.vertices[:, 2] > 0.2
    faces = shell.faces[keep[shell.faces].all(axis=1)]
    lid = trimesh.Trimesh(shell.vertices, faces, process=False)
    lid.remove_unreferenced_vertices()
    camera = Camera.look_at([0, 0, 6], [0, 0, 0], fov=30, width=400, height=400)
    return lid, camera


@pytest.mark.parametrize("kind", ["sphere", "mesh"])
def test_sphere_constraint_keeps_the_lid_at_its_distance_from_the_eye(kind):
    lid, camera = eyelid_scene()
    regions = select_regions(lid, camera, circle((200, 200), 95), circle((200, 160), 45))
    reference = reference_from_stroke(lid, camera, [[150, 160], [250, 160]], count=12)
    target = target_curve(camera, reference, [[150, 240], [250, 240]])
    eye = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    options = {"sphere": ((0, 0, 0), 1.0)} if kind == "sphere" else {"constraint": MeshConstraint(eye.vertices,
                                                                                                     eye.faces)}
    constrained = SketchDeformer(lid.vertices, regions, reference, target, camera, **options)
    free = SketchDeformer(lid.vertices, regions, reference, target, camera)
    rest = np.linalg.norm(constrained.rest_points, axis=1)
    tolerance = 1e-9 if kind == "sphere" else 0.02       # the mesh eye is a polyhedron
    for alpha in np.linspace(0, 1, 6):
        posed = constrained.rest_points + constrained.displacement(alpha)
        np.testing.assert_allclose(np.linalg.norm(posed, axis=1), rest, atol=tolerance)
    unconstrained = free.rest_points + free.displacement(1.0)
    assert np.abs(np.linalg.norm(unconstrained, axis=1) - rest).max() > 0.05
    assert np.abs(constrained.displacement(1.0)).max() > 0.1


def test_sphere_radius_must_be_positive():
    with pytest.raises(ValueError, match="radius must be a positive"):
        SphereConstraint((0, 0, 0), 0.0)
    vertices, faces = grid()
    deformer, regions = plane_deformer(0.0, 10)
    with pytest.raises(ValueError, match="radius must be a positive"):
        SketchDeformer(vertices, regions, deformer.reference, deformer.target, CAMERA, sphere=((0, 0, 0), -1))


# -------------------------------------------------------------- the trunk
def tube():
    mesh = trimesh.creation.cylinder(radius=0.25, height=3.0, sections=48)
    mesh = mesh.subdivide_to_size(0.06)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))   # along world y
    return mesh


def test_a_tube_bends_along_a_curve_like_the_elephant_trunk():
    """§5 / Figure 12: rotation interpolation bends a tube, rings follow the curve."""
    mesh = tube()
    camera = Camera.look_at([0, 0, 9], [0, 0, 0], fov=30, width=400, height=400)
    top, bottom = px([[0, 1.5, 0], [0, -1.5, 0]], camera)
    lasso = np.array([[top[0] - 40, top[1] - 20], [top[0] + 40, top[1] - 20],
                      [bottom[0] + 40, bottom[1] + 20], [bottom[0] - 40, bottom[1] + 20]])
    regions = select_regions(mesh, camera, lasso, lasso * [1, 1] + [[0, 0], [0, 0], [0, 0], [0, 0]])
    reference = estimate_reference_curve(mesh.vertices, regions)
    np.testing.assert_allclose(reference[:, [0, 2]], 0.0, atol=0.03)      # the tube's axis
    # Target: the trunk curls to the right from its base, same length.
    base = px(reference, camera)[np.argmax(px(reference, camera)[:, 1])]
    length = np.linalg.norm(px(reference, camera)[-1] - px(reference, camera)[0])
    theta = np.linspace(0, np.pi / 2, 40)
    radius = length / (np.pi / 2)
    stroke = base + np.column_stack([radius * (1 - np.cos(theta)), -radius * np.sin(theta)])
    target = target_curve(camera, reference, stroke)
    deformer = SketchDeformer(mesh.vertices, regions, reference, target, camera)
    assert deformer.method == "rotation"
    rig = SketchRig(mesh.vertices, mesh.faces, [deformer])
    posed = rig.deform([1.0])
    # Rings (vertices at one height) stay round and turn to face along the target curve.
    heights = np.round(mesh.vertices[:, 1], 6)
    side = np.abs(np.linalg.norm(mesh.vertices[:, [0, 2]], axis=1) - 0.25) < 1e-6
    covered = (heights > reference[:, 1].min()) & (heights < reference[:, 1].max())
    for h in np.unique(heights[side & covered])[::6]:
        ring = side & (heights == h)
        points = posed[ring]
        centre = points.mean(axis=0)
        assert to_polyline(centre[None], target)[0] < 0.05
        np.testing.assert_allclose(np.linalg.norm(points - centre, axis=1), 0.25, rtol=0.1)
    # The chain starts from the base, the end that stays put, so the tip
    # ring turns to face along the target's last segment ...
    curve = deformer.target
    assert np.linalg.norm(curve[0] - [0, -1.32, 0]) < 0.05
    tip = side & (heights == heights[side].max())
    normal = np.linalg.svd(posed[tip] - posed[tip].mean(axis=0))[2][-1]
    tangent = (curve[-1] - curve[-2]) / np.linalg.norm(curve[-1] - curve[-2])
    assert abs(normal @ tangent) > np.cos(np.radians(10))
    assert abs(normal @ [0, 1, 0]) < np.cos(np.radians(75))
    # ... and the base stays where it is all the way.
    base = side & (heights == heights[side].min())
    for alpha in (0.25, 0.5, 0.75, 1.0):
        assert np.abs(rig.deform([alpha])[base] - mesh.vertices[base]).max() < 0.02


# ------------------------------------------------------------------- rig
def test_rig_protocol_and_editing(plane_rig):
    rig = SketchRig(plane_rig.rest_vertices, plane_rig.faces, plane_rig.deformers)
    assert isinstance(rig, Rig)
    assert rig.names == ("left", "middle", "right")
    np.testing.assert_array_equal(rig.bounds, [[0, 1]] * 3)
    np.testing.assert_array_equal(rig.rest, 0.0)
    rig.rename("middle", "centre")
    assert rig.names == ("left", "centre", "right")
    assert plane_rig.names[1] == "middle"                   # the original deformer is untouched
    removed = rig.remove(0)
    assert removed.name == "left" and rig.names == ("centre", "right")
    assert rig.add(removed) == 2
    with pytest.raises(ValueError, match="already exists"):
        rig.add(removed)
    with pytest.raises(ValueError, match="already exists"):
        rig.rename("centre", "right")
    with pytest.raises(ValueError, match="no deformer named"):
        rig.remove("nose")
    other = trimesh.creation.icosphere(subdivisions=2)
    with pytest.raises(ValueError, match="another mesh"):
        SketchRig(other.vertices, other.faces, [removed])
    assert rig.names == ("centre", "right", "left")


def test_jacobian_and_influence(plane_rig):
    ids = RNG.choice(plane_rig.n_vertices, 300, replace=False)
    x = np.array([0.2, 0.6, 0.9])
    jac = plane_rig.jacobian(x, ids)
    reference = Rig.jacobian(plane_rig, x, ids)
    np.testing.assert_allclose(jac, reference, atol=1e-6)
    far = np.flatnonzero(plane_rig.rest_vertices[:, 1] > 1.4)
    np.testing.assert_array_equal(plane_rig.influence(far), 0.0)
    assert np.all(plane_rig.influence(plane_rig.deformers[1].vertex_ids)[1] > 0)


def test_folds_are_found_where_the_motion_is_wider_than_the_gap_between_the_lassos(plane_rig):
    # The lassos leave 0.6 world units (about 50 px) between them: a 30 px lift bends the plane, 110 px folds it.
    for deformer in plane_rig.deformers:
        assert plane_rig.folds(deformer.name).size == 0
    vertices, faces = grid()
    deformer, _ = plane_deformer(0.0, 110, interpolation="linear", name="over")
    rig = SketchRig(vertices, faces, [deformer])
    folds = rig.folds("over")
    assert folds.size > 0 and rig.folds("over", alpha=0.2).size == 0
    # Only triangles the deformer moves fold.
    assert np.all(np.isin(faces[folds], deformer.vertex_ids).any(axis=1))


def test_linear_rig_offers_an_exact_subset_basis():
    vertices, faces = grid()
    rig = SketchRig(vertices, faces, [plane_deformer(-2, 20, "linear", name="a")[0],
                                      plane_deformer(2, 10, "linear", name="b")[0]])
    assert rig.is_linear
    ids = RNG.choice(rig.n_vertices, 100, replace=False)
    base, basis = rig.subset_basis(ids)
    x = np.array([0.3, 0.8])
    np.testing.assert_allclose(base + basis @ x, rig.deform(x, ids), atol=1e-12)


def test_save_and_load_round_trip_exactly(tmp_path, plane_rig):
    lid, camera = eyelid_scene()
    regions = select_regions(lid, camera, circle((200, 200), 95), circle((200, 160), 45))
    reference = reference_from_stroke(lid, camera, [[150, 160], [250, 160]], count=12)
    target = target_curve(camera, reference, [[150, 240], [250, 240]])
    eye = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    rig = SketchRig(lid.vertices, lid.faces, [
        SketchDeformer(lid.vertices, regions, reference, target, camera, sphere=((0, 0, 0), 1.0), name="blink"),
        SketchDeformer(lid.vertices, regions, reference, target, camera, interpolation="rotation", name="roll",
                       bounds=(-0.5, 1.5)),
        SketchDeformer(lid.vertices, regions, reference, target, camera, constraint=MeshConstraint(
            eye.vertices, eye.faces), name="mesh"),
    ])
    for original in (rig, plane_rig):
        path = save_rig(tmp_path / "rig", original)
        loaded = load_rig(path)
        assert isinstance(loaded, SketchRig)
        assert loaded.names == original.names
        np.testing.assert_array_equal(loaded.bounds, original.bounds)
        np.testing.assert_array_equal(loaded.faces, original.faces)
        for _ in range(5):
            x = RNG.uniform(original.bounds[:, 0], original.bounds[:, 1])
            np.testing.assert_array_equal(loaded.deform(x), original.deform(x))
            ids = RNG.choice(original.n_vertices, 50, replace=False)
            np.testing.assert_array_equal(loaded.jacobian(x, ids), original.jacobian(x, ids))
        assert [d.method for d in loaded.deformers] == [d.method for d in original.deformers]


# ---------------------------------------------------------------- posing
@pytest.mark.parametrize("solver", ["irls", "simplex"])
def test_pose_recovers_a_known_pose(plane_rig, solver):
    truth = np.array([0.3, 0.7, 0.5])
    surface = Surface(plane_rig.rest_vertices, plane_rig.faces)
    stroke = px(np.column_stack([np.linspace(-2.6, 2.6, 40), np.zeros(40), np.zeros(40)]))
    reference = project_stroke(surface, CAMERA, stroke, count=48)
    target = px(reference.points(plane_rig.deform(truth)))
    result = pose(plane_rig, CAMERA, reference, target, solver=solver)
    assert result.pixel_error < 1.0
    np.testing.assert_allclose(result.x, truth, atol=0.05)


# -------------------------------------------------------------- bad input
def test_bad_deformer_input_raises_sentences():
    vertices, faces = grid()
    deformer, regions = plane_deformer(0.0, 10)
    reference, target = deformer.reference, deformer.target
    with pytest.raises(ValueError, match="every weight is 0"):
        SketchDeformer(vertices, np.zeros(len(vertices)), reference, target, CAMERA)
    with pytest.raises(ValueError, match="same number of points"):
        SketchDeformer(vertices, regions, reference, target[:-1], CAMERA)
    with pytest.raises(ValueError, match="behind this camera"):
        SketchDeformer(vertices, regions, reference, target, Camera.look_at([0, 0, 8], [0, 0, 20]))
    with pytest.raises(ValueError, match="interpolation"):
        SketchDeformer(vertices, regions, reference, target, CAMERA, interpolation="spline")
    with pytest.raises(TypeError, match="Camera"):
        SketchDeformer(vertices, regions, reference, target, "camera")
    with pytest.raises(ValueError, match="x"):
        SketchRig(vertices, faces, [deformer]).deform([0.1, 0.2])


# ------------------------------------------------------ the 15-deformer face
def builder():
    """The 15-deformer rig builder, :mod:`sketchrig_nb.datasets.demo_rig`."""
    from sketchrig_nb.datasets import demo_rig
    return demo_rig


@pytest.fixture(scope="module")
def demo_rig():
    """The rig sketchrig_nb.datasets.demo_rig builds from scripted strokes on the demo face."""
    module = builder()
    features = module.FaceFeatures.demo()
    rig, camera = module.build_demo_rig(features)
    return rig, camera, features


def test_demo_face_rig_has_the_papers_fifteen_deformers(demo_rig):
    rig, camera, features = demo_rig
    assert rig.n_params == 15 and len(set(rig.names)) == 15
    kinds = {name.rsplit("_", 1)[0] if name[-2:] in ("_L", "_R") else name for name in rig.names}
    assert {"blink", "brow_up", "cheek_up", "jaw_open", "smile", "frown", "upper_lip_up"} <= kinds
    np.testing.assert_array_equal(rig.deform(rig.rest), rig.rest_vertices)
    # Every deformer moves its own region and only it.
    for deformer in rig.deformers:
        x = np.zeros(15)
        x[rig.index(deformer.name)] = 1.0
        moved = np.flatnonzero(np.any(rig.deform(x) != rig.rest_vertices, axis=1))
        assert moved.size > 10 and np.all(np.isin(moved, deformer.vertex_ids))


def _normal_jumps(vertices, faces, edges):
    """Degrees (e,) between the unit vertex normals at the two ends of each edge (e, 2)."""
    from sketchrig_nb.normals import vertex_normals
    normals = vertex_normals(vertices, faces)
    cosine = np.einsum("ij,ij->i", normals[edges[:, 0]], normals[edges[:, 1]])
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def _edges(faces):
    return np.unique(np.sort(np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1), axis=0)


def test_demo_brow_jaw_and_lip_deformers_crease_no_more_than_the_rest_mesh(demo_rig):
    """Issue 25's bar (benchmarks/bench_smoothness.py): over a deformer's general region at α = 1, no
    neighbours' normals differ by more than the rest mesh's own largest difference there; none along
    the midline in the pose the issue saw a seam in.

    upper_lip_up is left out: it sharpens the rest mesh's own sharpest fold there (inside the mouth
    corners) by 1.4 degrees (docs/smoothness.md).
    """
    rig, camera, features = demo_rig
    for name in ("brow_up_L", "brow_up_R", "jaw_open", "lower_lip_down", "smile_L", "smile_R", "frown_L", "frown_R"):
        deformer = rig.deformers[rig.index(name)]
        inside = np.zeros(rig.n_vertices, dtype=bool)
        inside[deformer.vertex_ids] = True
        sub = rig.faces[inside[rig.faces].all(axis=1)]
        edges = _edges(sub)
        x = np.zeros(15)
        x[rig.index(name)] = 1.0
        rest, posed = _normal_jumps(rig.rest_vertices, sub, edges), _normal_jumps(rig.deform(x), sub, edges)
        assert posed.max() <= rest.max() + 0.05, name
    edges = _edges(rig.faces)
    midline = np.abs(rig.rest_vertices[:, 0]) < 1e-9
    seam = edges[midline[edges[:, 0]] | midline[edges[:, 1]]]
    x = np.zeros(15)
    for name, value in (("lower_lip_down", 0.69), ("jaw_open", 0.41), ("smile_R", 0.14)):
        x[rig.index(name)] = value
    rest, posed = _normal_jumps(rig.rest_vertices, rig.faces, seam), _normal_jumps(rig.deform(x), rig.faces, seam)
    assert posed.max() <= rest.max() + 0.05 and (posed - rest).max() < 20.0


def test_notebook_01_rig_shows_no_midline_seam():
    """Issue 25: notebook 01's own 15 deformers (its cells, run here) in the pose the issue saw a seam in.

    With the paper's pairing the jaw's estimated reference (through the mouth cavity) turned by 0.3 to
    4 degrees a segment, and the lips 9 cm in front of it split down the middle (a 77 degree jump).
    """
    import json
    from pathlib import Path
    cells = ["".join(c["source"]) for c in json.loads(
        (Path(__file__).resolve().parents[1] / "notebooks" / "01_articulation.ipynb").read_text())["cells"]
        if c["cell_type"] == "code"]
    namespace: dict = {}
    exec(cells[0], namespace)
    exec(next(c for c in cells if "def build_face_rig" in c).split("started = time.perf_counter()")[0], namespace)
    rig = namespace["build_face_rig"]()
    edges = _edges(rig.faces)
    midline = np.abs(rig.rest_vertices[:, 0]) < 1e-9
    seam = edges[midline[edges[:, 0]] | midline[edges[:, 1]]]
    x = np.zeros(rig.n_params)
    for name, value in (("lowerLipDown", 0.69), ("jawDrop", 0.41), ("smile_R", 0.14)):
        x[rig.index(name)] = value
    rest, posed = _normal_jumps(rig.rest_vertices, rig.faces, seam), _normal_jumps(rig.deform(x), rig.faces, seam)
    assert posed.max() <= rest.max() + 0.05 and (posed - rest).max() < 20.0


def test_demo_eyelids_keep_their_distance_from_the_eyeball(demo_rig):
    rig, camera, features = demo_rig
    for side in "LR":
        centre, _ = features.eyes[side]
        deformer = rig.deformers[rig.index(f"blink_{side}")]
        assert deformer.constraint is not None and np.all(features.lids[f"upper_lid_{side}"][deformer.vertex_ids])
        rest = np.linalg.norm(deformer.rest_points - centre, axis=1)
        for alpha in np.linspace(0, 1, 5):
            x = np.zeros(15)
            x[rig.index(deformer.name)] = alpha
            posed = rig.deform(x, deformer.vertex_ids)
            np.testing.assert_allclose(np.linalg.norm(posed - centre, axis=1), rest, atol=1e-9)
        # The lid closes: its margin comes down most of the way to the lower lid.
        lid = features.lines[f"upper_lid_{side}"]
        x = np.zeros(15)
        x[rig.index(deformer.name)] = 1.0
        drop = camera.project(rig.deform(x, lid))[0][:, 1] - camera.project(rig.rest_vertices[lid])[0][:, 1]
        assert drop.max() > 10


def test_demo_rig_saves_loads_and_poses(tmp_path, demo_rig):
    rig, camera, features = demo_rig
    loaded = load_rig(save_rig(tmp_path / "face", rig))
    x = RNG.uniform(0, 1, 15)
    np.testing.assert_array_equal(loaded.deform(x), rig.deform(x))
    truth = np.zeros(15)
    for name, value in (("lower_lip_down", 0.6), ("frown_L", 0.4), ("blink_R", 0.7), ("brow_up_L", 0.5)):
        truth[rig.index(name)] = value
    surface = Surface(rig.rest_vertices, rig.faces)
    posed = loaded.deform(truth)
    for line, names in (("lower_lip", ("lower_lip_down", "frown_L")), ("upper_lid_R", ("blink_R",)),
                        ("brow_L", ("brow_up_L",))):
        reference = project_stroke(surface, camera, camera.project(rig.rest_vertices[features.lines[line]])[0])
        target = camera.project(reference.points(posed))[0]
        result = pose(loaded, camera, reference, target)
        assert result.pixel_error < 1.0
        for name in names:
            assert result.x[rig.index(name)] == pytest.approx(truth[rig.index(name)], abs=0.05)


@pytest.mark.data
def test_ict_face_rig_builds_saves_loads_and_poses(tmp_path):
    from sketchrig_nb import datasets
    path = datasets.ict_facekit_path()
    if path is None:
        pytest.skip("SKETCHRIG_DATA with ict-facekit not available")
    module = builder()
    features = module.FaceFeatures.ict(path)
    rig, camera = module.build_demo_rig(features)
    assert rig.n_params == 15
    loaded = load_rig(save_rig(tmp_path / "ict", rig))
    x = RNG.uniform(0, 1, 15)
    np.testing.assert_array_equal(loaded.deform(x), rig.deform(x))
    truth = np.zeros(15)
    truth[rig.index("blink_L")], truth[rig.index("lower_lip_down")] = 0.8, 0.5
    surface = Surface(rig.rest_vertices, rig.faces)
    for line, name in (("lower_lip", "lower_lip_down"), ("brow_R", None)):
        reference = project_stroke(surface, camera, camera.project(rig.rest_vertices[features.lines[line]])[0])
        result = pose(loaded, camera, reference, camera.project(reference.points(loaded.deform(truth)))[0])
        assert result.pixel_error < 1.0
        if name is not None:
            assert result.x[rig.index(name)] == pytest.approx(truth[rig.index(name)], abs=0.05)
    centre, _ = features.eyes["L"]
    blink = rig.deformers[rig.index("blink_L")]
    posed = rig.deform(truth, blink.vertex_ids)
    np.testing.assert_allclose(np.linalg.norm(posed - centre, axis=1),
                               np.linalg.norm(blink.rest_points - centre, axis=1), atol=1e-9)
