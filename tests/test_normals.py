"""Face and vertex normals (normals.py), shared by the renderer, the browser view and glTF export."""
import numpy as np

from sketchrig_nb.datasets import demo_face
from sketchrig_nb.normals import VertexNormals, face_normals, folded_faces, vertex_normals


def test_face_normals_follow_the_winding_and_weigh_by_area():
    vertices = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0]])
    np.testing.assert_allclose(face_normals(vertices, np.array([[0, 1, 2]])), [[0, 0, 6]])     # 2 x area, +z
    np.testing.assert_allclose(face_normals(vertices, np.array([[0, 2, 1]])), [[0, 0, -6]])


def test_vertex_normals_are_the_area_weighted_mean_of_the_faces_around():
    rng = np.random.default_rng(0)
    rig = demo_face()
    vertices = rig.rest_vertices + rng.normal(scale=0.01, size=rig.rest_vertices.shape)
    faces = rig.faces
    # Reference: accumulate every face's cross product at its three corners.
    per_face = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    summed = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(summed, faces[:, k], per_face)
    expected = summed / np.linalg.norm(summed, axis=1, keepdims=True)
    normals = VertexNormals(faces, len(vertices))(vertices)
    np.testing.assert_allclose(normals, expected, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_a_vertex_no_face_uses_gets_plus_z():
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 0, 1], [5, 5, 5]])
    normals = vertex_normals(vertices, np.array([[0, 2, 1]]))
    np.testing.assert_allclose(normals[:3], [[0, 1, 0]] * 3, atol=1e-12)
    np.testing.assert_allclose(normals[3], [0, 0, 1])


def test_folded_faces_are_the_triangles_turned_past_a_right_angle():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    bent = vertices.copy()
    bent[3, 2] = 0.9                       # the second triangle tilts by 42 degrees: bent, not folded
    assert folded_faces(vertices, bent, faces).size == 0
    over = vertices.copy()
    over[3] = [0.2, 0.2, 0.1]              # its corner pulled back across the shared edge: folded over
    np.testing.assert_array_equal(folded_faces(vertices, over, faces), [1])
    flat = vertices.copy()
    flat[3] = [0.5, 0.5, 0.0]              # no area: left out
    assert folded_faces(vertices, flat, faces).size == 0
