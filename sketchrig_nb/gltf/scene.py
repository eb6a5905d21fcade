"""The glTF node hierarchy: checked to be a forest (no cycles, one parent each), and world transforms."""
from __future__ import annotations

import numpy as np

from .container import GltfFile

__all__ = ["parents", "world_matrix", "node_matrix", "mesh_of"]


def parents(gltf: GltfFile) -> dict:
    """child -> parent over all nodes, refused unless the nodes form disjoint trees.

    Raises
    ------
    FileFormatError
        A child that does not exist, a node listed as a child twice or of
        two parents, or a cycle (a node its own child, or its own ancestor).
    """
    nodes = gltf.items("nodes")
    found = {}
    for i, node in enumerate(nodes):
        children = node.get("children", [])
        if not isinstance(children, list):
            raise gltf.fail(f"node {i}'s children must be a list of node indices, got {children!r:.60}")
        for child in children:
            child = gltf.index(child, len(nodes), f"node {i}'s child")
            if child in found:
                raise gltf.fail(f"node {child} is a child of both node {found[child]} and {i}; a glTF node "
                                f"has at most one parent")
            found[child] = i
    for start in found:
        seen, node = {start}, start
        while node in found:
            node = found[node]
            if node in seen:
                raise gltf.fail(f"node {start} is its own ancestor: the node hierarchy has a cycle, which glTF "
                                f"does not allow")
            seen.add(node)
    return found


def node_matrix(gltf: GltfFile, index: int) -> np.ndarray:
    """Node ``index``'s local 4x4 (glTF: ``matrix`` column-major, or T * R * S), its fields checked."""
    node = gltf.items("nodes")[index]
    what = f"node {index}'s"
    matrix = gltf.numbers(node, "matrix", 16, f"{what} matrix")
    if matrix is not None:
        return np.asarray(matrix).reshape(4, 4).T
    x, y, z, w = gltf.numbers(node, "rotation", 4, f"{what} rotation") or (0, 0, 0, 1)
    scale = gltf.numbers(node, "scale", 3, f"{what} scale") or (1, 1, 1)
    translation = gltf.numbers(node, "translation", 3, f"{what} translation") or (0, 0, 0)
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    local = np.eye(4)
    local[:3, :3] = rotation * np.asarray(scale)[None, :]
    local[:3, 3] = translation
    return local


def mesh_of(gltf: GltfFile, index: int):
    """The mesh index node ``index`` shows, or None."""
    mesh = gltf.items("nodes")[index].get("mesh")
    return None if mesh is None else gltf.index(mesh, len(gltf.items("meshes")), f"node {index}'s mesh")


def world_matrix(gltf: GltfFile, mesh_index: int) -> np.ndarray:
    """World transform of the first node that shows the mesh (identity when none does)."""
    parent = parents(gltf)
    for i in range(len(gltf.items("nodes"))):
        if mesh_of(gltf, i) == mesh_index:
            matrix = node_matrix(gltf, i)
            while i in parent:                        # ends: parents() refused cycles
                i = parent[i]
                matrix = node_matrix(gltf, i) @ matrix
            if not np.isfinite(matrix).all():
                raise gltf.fail(f"the transform of mesh {mesh_index}'s node is not finite (its nodes' scales "
                                f"overflow)")
            return matrix
    return np.eye(4)
