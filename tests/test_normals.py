"""Face and vertex normals (normals.py), shared by the renderer, the browser view and glTF export."""
import numpy as np

from sketchrig_nb.datasets import demo_face
from sketchrig_nb.normals import VertexNormals, face_normals, vertex_normals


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
