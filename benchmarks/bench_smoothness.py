"""Smoothness of sketched deformers (issue 25): how much sharper the posed mesh's creases are than the rest mesh's.

Run from the repository root::

    python benchmarks/bench_smoothness.py

The measure: for each edge of the mesh, the angle (degrees) between the
vertex normals at its two ends. A crease or tent a deformer makes is an
edge whose angle grows; so per deformer of the demo's 15-deformer rig
(notebook 01's, :func:`sketchrig_nb.datasets.demo_rig.build_demo_rig`) at
α = 1, over the edges inside its general region, this prints the rest
mesh's largest angle, the posed mesh's, and the largest *increase* of one
edge's angle. The same along the midline (edges touching x = 0) for the
pose the issue reported a seam in (lower_lip_down 0.69, jaw_open 0.41,
smile_R 0.14). The largest angles are the rest mesh's own features (lip
contact, eyelid folds), so the increase is the figure to watch; an
intended opening (the jaw parting the lips) raises it too.
"""
from __future__ import annotations

import numpy as np

from sketchrig_nb.datasets.demo_rig import build_demo_rig
from sketchrig_nb.normals import vertex_normals

MIDLINE_POSE = {"lower_lip_down": 0.69, "jaw_open": 0.41, "smile_R": 0.14}


def mesh_edges(faces) -> np.ndarray:
    """The unique edges (e, 2) int of a triangle mesh."""
    pairs = np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def normal_jumps(vertices, faces, edges) -> np.ndarray:
    """Angle (e,) degrees between the vertex normals at the ends of each edge (e, 2)."""
    normals = vertex_normals(vertices, faces)
    cosine = np.einsum("ij,ij->i", normals[edges[:, 0]], normals[edges[:, 1]])
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def main():
    rig, _ = build_demo_rig()
    rest, faces = rig.rest_vertices, rig.faces
    edges = mesh_edges(faces)
    print("| deformer (α = 1) | rest max | posed max | largest increase |")
    print("|---|---|---|---|")
    for k, deformer in enumerate(rig.deformers):
        inside = np.zeros(len(rest), dtype=bool)
        inside[deformer.vertex_ids] = True
        region = edges[inside[edges[:, 0]] & inside[edges[:, 1]]]
        x = np.zeros(rig.n_params)
        x[k] = 1.0
        before, after = normal_jumps(rest, faces, region), normal_jumps(rig.deform(x), faces, region)
        print(f"| {deformer.name} | {before.max():.1f}° | {after.max():.1f}° | {(after - before).max():.1f}° |")
    midline = np.abs(rest[:, 0]) < 1e-9
    seam = edges[midline[edges[:, 0]] | midline[edges[:, 1]]]
    x = np.zeros(rig.n_params)
    for name, value in MIDLINE_POSE.items():
        x[rig.names.index(name)] = value
    before, after = normal_jumps(rest, faces, seam), normal_jumps(rig.deform(x), faces, seam)
    print(f"\nmidline ({midline.sum()} vertices), pose {MIDLINE_POSE}: rest max {before.max():.1f}°, "
          f"posed max {after.max():.1f}°, largest increase {(after - before).max():.1f}°")


if __name__ == "__main__":
    main()
