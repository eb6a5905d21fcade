"""Tests of render.py: coverage agrees with Camera.project, the z-buffer, overlays, colours, files."""
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from sketchrig_nb import render
from sketchrig_nb.camera import Camera

WHITE = np.array([255, 255, 255])


def front_camera(width=160, height=120, distance=10.0, fov=30.0):
    return Camera.look_at((0, 0, distance), (0, 0, 0), fov=fov, width=width, height=height)


def pixel_of(camera, point):
    """(row, column) of the pixel a world point projects into."""
    xy, _ = camera.project(np.atleast_2d(point))
    return int(np.floor(xy[0, 1])), int(np.floor(xy[0, 0]))


def box(centre, size):
    mesh = trimesh.creation.box(extents=(size, size, size))
    return np.asarray(mesh.vertices) + centre, np.asarray(mesh.faces, dtype=np.int64)


def two_boxes():
    """A small near box in front of a big far box, as one mesh; returns vertices, faces, near-face mask."""
    v_near, f_near = box((0, 0, 1.0), 1.0)
    v_far, f_far = box((0, 0, -2.0), 3.0)
    vertices = np.vstack([v_near, v_far])
    faces = np.vstack([f_near, f_far + len(v_near)])
    is_near = np.r_[np.ones(len(f_near), bool), np.zeros(len(f_far), bool)]
    return vertices, faces, is_near


TRIANGLE = np.array([[-1.0, -1.0, 0.0], [1.2, -0.8, 0.0], [0.1, 1.1, 0.0]])


# ------------------------------------------------------------------ coverage
def test_triangle_centroid_is_drawn_and_outside_is_background():
    camera = front_camera()
    image = render.snapshot(TRIANGLE, [[0, 1, 2]], camera)
    assert image.shape == (camera.height, camera.width, 3) and image.dtype == np.uint8
    row, col = pixel_of(camera, TRIANGLE.mean(axis=0))
    assert not np.array_equal(image[row, col], WHITE)
    assert np.array_equal(image[0, 0], WHITE)
    assert np.array_equal(image[-1, -1], WHITE)


def test_back_of_a_triangle_is_drawn_too():
    camera = front_camera()
    image = render.snapshot(TRIANGLE, [[0, 2, 1]], camera)  # reversed winding faces away
    row, col = pixel_of(camera, TRIANGLE.mean(axis=0))
    assert image[row, col].mean() > 150  # lit (two-sided), not black


def test_coverage_matches_projected_triangle_within_a_pixel():
    rng = np.random.default_rng(0)
    camera = front_camera(200, 150)
    for _ in range(20):
        corners = np.column_stack([rng.uniform(-2.5, 2.5, (3, 2)), rng.uniform(-1, 1, 3)])
        face_id = render.id_buffer(corners, [[0, 1, 2]], camera)
        xy, _ = camera.project(corners)
        rows, cols = np.nonzero(face_id == 0)
        centres = np.column_stack([cols + 0.5, rows + 0.5])
        # Signed distance of every pixel centre to the projected triangle's edges.
        inside = _edge_distances(xy, np.stack(np.meshgrid(np.arange(200) + 0.5, np.arange(150) + 0.5), -1))
        assert np.all(_edge_distances(xy, centres) >= -1e-6)  # drawn pixels lie in the triangle
        assert np.all(face_id[inside > 1.0] == 0)  # pixels a pixel deep inside are all drawn
        if rows.size:
            assert cols.min() >= np.floor(xy[:, 0].min()) - 1 and cols.max() <= xy[:, 0].max() + 1
            assert rows.min() >= np.floor(xy[:, 1].min()) - 1 and rows.max() <= xy[:, 1].max() + 1


def _edge_distances(corners, points):
    """Least signed distance (pixels) of points to the three edges of a 2-D triangle (positive inside)."""
    u, v = corners[1] - corners[0], corners[2] - corners[0]
    sign = np.sign(u[0] * v[1] - u[1] * v[0])
    best = np.full(points.shape[:-1], np.inf)
    for k in range(3):
        a, b = corners[k], corners[(k + 1) % 3]
        edge = b - a
        d = sign * (edge[0] * (points[..., 1] - a[1]) - edge[1] * (points[..., 0] - a[0])) / np.linalg.norm(edge)
        best = np.minimum(best, d)
    return best


def test_sphere_silhouette_matches_projected_vertices():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    camera = Camera.look_at((3, 2, 9), (0.3, 0, 0), fov=35, width=240, height=180)
    face_id = render.id_buffer(mesh.vertices, mesh.faces, camera)
    xy, _ = camera.project(mesh.vertices)
    rows, cols = np.nonzero(face_id >= 0)
    assert abs(cols.min() - xy[:, 0].min()) <= 1 and abs(cols.max() + 1 - xy[:, 0].max()) <= 1
    assert abs(rows.min() - xy[:, 1].min()) <= 1 and abs(rows.max() + 1 - xy[:, 1].max()) <= 1


def test_every_vertex_in_view_lands_on_its_own_surface():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=2.0)
    camera = front_camera(240, 180)
    face_id = render.id_buffer(mesh.vertices, mesh.faces, camera)
    xy, depth = camera.project(mesh.vertices)
    front = mesh.vertices[:, 2] > 0.5  # clearly on the visible hemisphere
    for vertex in np.flatnonzero(front):
        col, row = np.floor(xy[vertex]).astype(int)
        neighbourhood = face_id[row - 1:row + 2, col - 1:col + 2]
        touching = np.flatnonzero(np.any(mesh.faces == vertex, axis=1))
        assert np.isin(neighbourhood, touching).any()


def test_buffers_give_the_surface_point_seen_at_each_pixel():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=2.0)
    camera = Camera.look_at((2, 1, 6), (0, 0, 0), fov=40, width=120, height=90)
    face_id, depth, bary = render.render_buffers(mesh.vertices, mesh.faces, camera)
    rows, cols = np.nonzero(face_id >= 0)
    assert np.all(face_id[depth == np.inf] == -1) and np.all(bary[face_id < 0] == 0)
    corners = mesh.vertices[mesh.faces[face_id[rows, cols]]]
    points = np.einsum("mk,mkd->md", bary[rows, cols], corners)
    xy, z = camera.project(points)
    # Perspective-correct barycentrics: the 3-D point projects to the pixel centre.
    np.testing.assert_allclose(xy, np.column_stack([cols + 0.5, rows + 0.5]), atol=1e-6)
    np.testing.assert_allclose(z, depth[rows, cols], rtol=1e-9)
    assert np.all(bary[rows, cols] >= -1e-9)
    np.testing.assert_allclose(bary[rows, cols].sum(axis=1), 1.0)


# ------------------------------------------------------------------ z-buffer
@pytest.mark.parametrize("order", ["near first", "far first", "shuffled"])
def test_near_box_occludes_far_box_whatever_the_order(order):
    vertices, faces, is_near = two_boxes()
    rng = np.random.default_rng(1)
    permutation = {
        "near first": np.arange(len(faces)),
        "far first": np.argsort(is_near, kind="stable"),
        "shuffled": rng.permutation(len(faces)),
    }[order]
    faces, is_near = faces[permutation], is_near[permutation]
    colours = np.where(is_near[:, None], [[255, 0, 0]], [[0, 0, 255]]).astype(np.uint8)
    camera = front_camera()
    image = render.snapshot(vertices, faces, camera, face_colors=colours)
    face_id = render.id_buffer(vertices, faces, camera)
    row, col = pixel_of(camera, (0, 0, 1.5))
    assert is_near[face_id[row, col]]
    assert image[row, col, 0] > 150 and image[row, col, 2] == 0  # red, no blue
    # Inside the near box's outline every pixel is the near box.
    inner = face_id[row - 5:row + 6, col - 5:col + 6]
    assert np.all(is_near[inner])
    row, col = pixel_of(camera, (1.3, 1.3, -0.5))  # beside the near box: the far one
    assert image[row, col, 2] > 150 and image[row, col, 0] == 0


def test_triangle_order_does_not_change_the_picture():
    vertices, faces, _ = two_boxes()
    camera = Camera.look_at((4, 3, 9), (0, 0, 0), fov=35, width=160, height=120)
    first = render.snapshot(vertices, faces, camera)
    again = render.snapshot(vertices, faces[np.random.default_rng(2).permutation(len(faces))], camera)
    assert np.mean(np.any(first != again, axis=2)) < 0.005  # at most edge ties differ


def test_triangles_behind_the_near_plane_are_culled():
    camera = front_camera()
    behind = TRIANGLE + (0, 0, 20)  # behind the eye (z = 10)
    straddling = TRIANGLE * 3 + (0, 0, 9.95)  # crosses the near plane
    for vertices in (behind, straddling):
        image = render.snapshot(vertices, [[0, 1, 2]], camera)
        assert np.all(image == 255)


# ------------------------------------------------------------------ shading
def test_headlight_lights_the_middle_of_a_sphere_more_than_its_rim():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    camera = front_camera(200, 200)
    image = render.snapshot(mesh.vertices, mesh.faces, camera).astype(float)
    centre = image[pixel_of(camera, (0, 0, 2))].mean()
    rim = image[pixel_of(camera, (1.95, 0, 0.3))].mean()
    assert centre > rim + 60


def test_flat_shading_is_constant_per_triangle():
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=2.0)
    camera = front_camera(200, 200)
    image = render.snapshot(mesh.vertices, mesh.faces, camera, smooth=False)
    face_id = render.id_buffer(mesh.vertices, mesh.faces, camera)
    for face in np.unique(face_id[face_id >= 0])[:10]:
        colours = image[face_id == face]
        assert np.ptp(colours, axis=0).max() <= 1


def test_vertex_colours_are_interpolated_and_shaded():
    camera = front_camera()
    colours = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], dtype=np.uint8)
    image = render.snapshot(TRIANGLE, [[0, 1, 2]], camera, vertex_colors=colours)
    for k in range(3):  # near each corner its own colour dominates
        towards = 0.85 * TRIANGLE[k] + 0.15 * TRIANGLE.mean(axis=0)
        pixel = image[pixel_of(camera, towards)]
        assert np.argmax(pixel) == k
    float_image = render.snapshot(TRIANGLE, [[0, 1, 2]], camera, vertex_colors=colours / 255.0)
    assert np.abs(float_image.astype(int) - image).max() <= 1


def test_wireframe_darkens_edges():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=2.0)
    camera = front_camera()
    plain = render.snapshot(mesh.vertices, mesh.faces, camera)
    wire = render.snapshot(mesh.vertices, mesh.faces, camera, wireframe=True)
    assert wire.astype(float).mean() < plain.astype(float).mean() - 5


def test_supersampling_keeps_size_and_coverage():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=2.0)
    camera = front_camera()
    plain = render.snapshot(mesh.vertices, mesh.faces, camera)
    smooth = render.snapshot(mesh.vertices, mesh.faces, camera, supersample=3)
    assert smooth.shape == plain.shape
    def covered(image):
        return np.mean(np.any(image != 255, axis=2))
    assert abs(covered(smooth) - covered(plain)) < 0.01


# ------------------------------------------------------------------ overlays
def test_curves_are_drawn_over_an_occluding_surface():
    vertices, faces, _ = two_boxes()
    camera = front_camera()
    hidden = np.array([[-0.3, 0.0, -0.5], [0.3, 0.0, -0.5]])  # on the far box, behind the near one
    assert np.all(render.id_buffer(vertices, faces, camera)[pixel_of(camera, hidden.mean(0))] >= 0)
    image = render.snapshot(vertices, faces, camera, curves=[hidden], curve_width=3)
    assert np.array_equal(image[pixel_of(camera, hidden.mean(0))], render.REFERENCE_COLOR)


def test_curve_and_stroke_forms_and_default_colour_cycle():
    camera = front_camera(200, 150)
    reference = np.array([[-2.0, 1.0, 0.0], [2.0, 1.0, 0.0]])
    constraint = np.array([[-2.0, -1.0, 0.0], [2.0, -1.0, 0.0]])
    target = np.array([[20.0, 75.5], [180.0, 75.5]])  # pixels
    image = render.snapshot(np.zeros((0, 3)), np.zeros((0, 3), int), camera,
                            curves=[reference, {"points": constraint, "width": 3}], strokes=[target],
                            curve_width=3)
    assert np.array_equal(image[pixel_of(camera, reference.mean(0))], render.REFERENCE_COLOR)
    assert np.array_equal(image[pixel_of(camera, constraint.mean(0))], render.TARGET_COLOR)
    assert np.array_equal(image[75, 100], render.CONSTRAINT_COLOR)  # strokes continue the cycle
    red = render.snapshot(np.zeros((0, 3)), np.zeros((0, 3), int), camera,
                          curves=[(reference, (255, 0, 0))], curve_width=3)
    assert np.array_equal(red[pixel_of(camera, reference.mean(0))], (255, 0, 0))


def test_stroke_pixels_follow_the_projection_convention():
    camera = front_camera(100, 100)
    image = render.snapshot(np.zeros((0, 3)), np.zeros((0, 3), int), camera,
                            strokes=[([[10.5, 40.5], [90.5, 40.5]], (0, 0, 0))], curve_width=1)
    dark = np.nonzero(image[:, 50, 0] < 128)[0]
    assert dark.tolist() == [40]  # a line through y = 40.5 lights row 40


def test_points_are_drawn_as_dots():
    camera = front_camera()
    point = np.array([[0.5, -0.5, 0.0]])
    image = render.snapshot(TRIANGLE, [[0, 1, 2]], camera, points=[point])
    assert image[pixel_of(camera, point[0])][0] > 200 and image[pixel_of(camera, point[0])][1] < 60


def test_a_curve_passing_behind_the_eye_is_cut_not_smeared():
    camera = front_camera()
    curve = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 20.0], [1.0, 0.0, 0.0]])  # middle point behind the eye
    image = render.snapshot(np.zeros((0, 3)), np.zeros((0, 3), int), camera, curves=[curve])
    assert image.shape == (camera.height, camera.width, 3)


# --------------------------------------------------------------------- files
def test_png_is_written_and_reads_back_equal(tmp_path: Path):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=2.0)
    path = tmp_path / "sphere.png"
    image = render.snapshot(mesh.vertices, mesh.faces, front_camera(), path=path,
                            curves=[mesh.vertices[:5]])
    assert np.array_equal(np.asarray(Image.open(path).convert("RGB")), image)
    render.snapshot(mesh.vertices, mesh.faces, front_camera(), path=str(tmp_path / "str.png"))
    assert (tmp_path / "str.png").exists()


# ------------------------------------------------------------------- colours
def test_weight_colours_follow_the_paper():
    weights = np.array([1.0, 0.0, 0.5, 0.0])
    selected = np.array([True, True, True, False])
    colours = render.weight_colors(weights, selected)
    assert colours.dtype == np.uint8 and colours.shape == (4, 3)
    np.testing.assert_array_equal(colours[0], (0, 0, 255))  # weight 1: blue
    np.testing.assert_array_equal(colours[1], (0, 0, 0))  # weight 0, selected: black
    np.testing.assert_array_equal(colours[2], (0, 0, 128))
    np.testing.assert_array_equal(colours[3], (255, 255, 255))  # unselected: white
    np.testing.assert_array_equal(render.weight_colors(weights)[1], (255, 255, 255))


def test_region_colours_give_each_deformer_a_hue_fading_to_black():
    first = np.array([1.0, 0.5, 0.0, 0.0])
    second = np.array([0.0, 0.0, 1.0, 0.0])
    colours = render.region_colors([first, second]).astype(int)
    assert not np.array_equal(colours[0], colours[2])
    np.testing.assert_allclose(colours[1], colours[0] * 0.5, atol=1)
    np.testing.assert_array_equal(colours[3], (255, 255, 255))


def test_side_by_side_tiles_with_labels():
    a = np.zeros((40, 30, 3), np.uint8)
    b = np.full((50, 20, 3), 100, np.uint8)
    tiled = render.side_by_side([a, b], gap=4)
    assert tiled.shape == (50, 54, 3)
    assert np.array_equal(tiled[:40, :30], a) and np.array_equal(tiled[:, 34:], b)
    assert np.all(tiled[40:, :30] == 255)  # padding
    labelled = render.side_by_side([a, b], labels=["left", "right"])
    assert labelled.shape[0] > 50 and labelled.shape[1] == 54
    assert (labelled[50:] < 128).any()  # text drawn in the strip


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, match", [
    (dict(vertices=np.zeros((3, 2))), r"\(n, 3\)"),
    (dict(vertices=np.array([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]])), "finite"),
    (dict(faces=[[0, 1, 3]]), "0..2"),
    (dict(faces=[0, 1, 2]), r"\(f, 3\)"),
    (dict(vertex_colors=np.zeros((2, 3))), r"\(3, 3\)"),
    (dict(vertex_colors=np.full((3, 3), 2.0)), r"\[0, 1\]"),
    (dict(face_colors=np.zeros((3, 3), np.uint8)), r"\(1, 3\)"),
    (dict(vertex_colors=np.zeros((3, 3)), face_colors=np.zeros((1, 3))), "not both"),
    (dict(background=(0, 0, 300)), "0..255"),
    (dict(curves=[np.zeros((4, 2))]), r"\(n, 3\)"),
    (dict(strokes=[np.zeros((4, 3))]), r"\(n, 2\)"),
    (dict(curves=[{"color": (1, 2, 3)}]), "points"),
    (dict(curve_width=0), "curve_width"),
    (dict(light=(0, 0, 0)), "light"),
    (dict(supersample=0), "supersample"),
])
def test_bad_input_raises_value_error(kwargs, match):
    arguments = dict(vertices=TRIANGLE, faces=[[0, 1, 2]], camera=front_camera())
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=match):
        render.snapshot(**arguments)


def test_bad_camera_and_colour_inputs():
    with pytest.raises(TypeError, match="Camera"):
        render.snapshot(TRIANGLE, [[0, 1, 2]], camera="front")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        render.weight_colors([0.0, 1.5])
    with pytest.raises(ValueError, match=r"\(2,\)"):
        render.weight_colors([0.0, 1.0], [True])
    with pytest.raises(ValueError, match="one label per image"):
        render.side_by_side([np.zeros((4, 4, 3), np.uint8)], labels=["a", "b"])
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        render.side_by_side([np.zeros((4, 4, 5), np.uint8)])


# ---------------------------------------------------------------- real data
ICT = Path(os.environ.get("SKETCHRIG_DATA", "/nonexistent")) / "ict-facekit/FaceXModel/generic_neutral_mesh.obj"


@pytest.mark.skipif(not ICT.exists(), reason="SKETCHRIG_DATA with ict-facekit not available")
def test_ict_face_renders_front_on(tmp_path):
    vertices, faces = _read_obj(ICT)
    camera = Camera.look_at((0, 0, 80), (0, -2, 0), fov=30, width=320, height=240)
    image = render.snapshot(vertices, faces, camera, path=tmp_path / "ict.png")
    face_id = render.id_buffer(vertices, faces, camera)
    nose_tip = vertices[np.argmax(vertices[:, 2])]
    row, col = pixel_of(camera, nose_tip)
    assert face_id[row, col] >= 0 and not np.array_equal(image[row, col], WHITE)
    assert np.all(image[0] == 255)


def _read_obj(path):
    """Vertices and fan-triangulated faces of an OBJ, in file order (no seam splitting)."""
    vertices, faces = [], []
    with open(path) as file:
        for line in file:
            if line.startswith("v "):
                vertices.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                idx = [int(token.split("/")[0]) - 1 for token in line.split()[1:]]
                faces += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    return np.array(vertices), np.array(faces, dtype=np.int64)
