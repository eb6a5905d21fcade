"""Smoothness of sketched deformers (issue 25): creases, tents and seams, before and after.

Run from the repository root::

    python benchmarks/bench_smoothness.py                # the tables
    python benchmarks/bench_smoothness.py --pictures docs/smoothness.png

The measure. For an edge of the mesh, its *normal jump* is the angle
(degrees) between the unit vertex normals at its two ends. Per deformer at
α = 1, over its general region V_g taken as a mesh of its own (the
triangles whose three vertices are in V_g, normals from those triangles, so
an opening the region is cut to make, the jaw parting the lips, is not
counted as a crease), the table gives the rest mesh's largest jump, the
posed mesh's largest, and the largest increase of one edge. A deformer meets
issue 25's bar when its posed largest is no more than the rest mesh's own
largest (within 0.05°). Along the midline (edges touching x = 0, whole-mesh
normals) the same is measured for the pose the issue saw a seam in, and for
each left and right pair of brow or mouth deformers at 1 together (their
regions meet at the midline).

"before" builds the same strokes with the paper's weights, pairing and
region rule (``falloff="paper"``, ``pairing="even"``, ``behind=None``);
"after" with the defaults. The
rigs: the demo face's 15-deformer rig (:func:`sketchrig_nb.datasets.demo_rig.build_demo_rig`,
the tests' rig), the same strokes on ICT-FaceKit (when ``SKETCHRIG_DATA``
has it) and notebook 01's rig (its own cells, run here).
"""
from __future__ import annotations

import argparse
import functools
import json
import types
from pathlib import Path

import numpy as np

from sketchrig_nb import articulation, datasets
from sketchrig_nb.datasets.demo_rig import FaceFeatures, build_demo_rig
from sketchrig_nb.normals import vertex_normals

ROOT = Path(__file__).resolve().parents[1]
#: Deformers of the brows, jaw and lips (issue 25's "brow, jaw and lip deformers").
KINDS = ("brow", "jaw", "lip", "smile", "frown")
DEMO_POSE = {"lower_lip_down": 0.69, "jaw_open": 0.41, "smile_R": 0.14}
NOTEBOOK_POSE = {"lowerLipDown": 0.69, "jawDrop": 0.41, "smile_R": 0.14}
TOLERANCE = 0.05
SETTINGS = {"before": {"falloff": "paper", "pairing": "even", "behind": None}, "after": {}}


def mesh_edges(faces) -> np.ndarray:
    """The unique edges (e, 2) int of a triangle mesh."""
    pairs = np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def normal_jumps(vertices, faces, edges) -> np.ndarray:
    """Angle (e,) degrees between the vertex normals at the ends of each edge (e, 2)."""
    normals = vertex_normals(vertices, faces)
    cosine = np.einsum("ij,ij->i", normals[edges[:, 0]], normals[edges[:, 1]])
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def region_mesh(faces, vertex_ids, vertex_count):
    """The triangles (f', 3) with all three vertices in ``vertex_ids`` and their edges (e, 2)."""
    inside = np.zeros(vertex_count, dtype=bool)
    inside[vertex_ids] = True
    sub = faces[inside[faces].all(axis=1)]
    return sub, mesh_edges(sub)


def deformer_smoothness(rig, key, alpha=1.0):
    """(rest largest, posed largest, largest increase) of the normal jumps over one deformer's V_g, degrees."""
    k = rig.index(key)
    deformer = rig.deformers[k]
    sub, edges = region_mesh(rig.faces, deformer.vertex_ids, rig.n_vertices)
    x = np.zeros(rig.n_params)
    x[k] = alpha
    rest, posed = normal_jumps(rig.rest_vertices, sub, edges), normal_jumps(rig.deform(x), sub, edges)
    return float(rest.max()), float(posed.max()), float((posed - rest).max())


def midline_seam(rig, pose):
    """(rest largest, posed largest, largest increase) of the normal jumps on edges touching x = 0."""
    rest_vertices, faces = rig.rest_vertices, rig.faces
    edges = mesh_edges(faces)
    midline = np.abs(rest_vertices[:, 0]) < 1e-9
    seam = edges[midline[edges[:, 0]] | midline[edges[:, 1]]]
    x = np.zeros(rig.n_params)
    for name, value in pose.items():
        x[rig.index(name)] = value
    rest, posed = normal_jumps(rest_vertices, faces, seam), normal_jumps(rig.deform(x), faces, seam)
    return float(rest.max()), float(posed.max()), float((posed - rest).max())


def notebook_rig(falloff="smooth", pairing="image", behind=articulation.BEHIND):
    """Notebook 01's 15-deformer rig and camera, built by the notebook's own cells."""
    cells = ["".join(c["source"]) for c in json.loads((ROOT / "notebooks" / "01_articulation.ipynb").read_text())
             ["cells"] if c["cell_type"] == "code"]
    namespace: dict = {}
    exec(cells[0], namespace)
    shim = types.SimpleNamespace(**{n: getattr(articulation, n) for n in dir(articulation) if not n.startswith("__")})
    shim.select_regions = functools.partial(articulation.select_regions, falloff=falloff, behind=behind)
    shim.target_curve = functools.partial(articulation.target_curve, pairing=pairing)
    namespace["art"] = shim
    build = next(c for c in cells if "def build_face_rig" in c)
    exec(build.split("started = time.perf_counter()")[0], namespace)
    return namespace["build_face_rig"](), namespace["camera"]


def rigs(**settings):
    """{label: (rig, camera, midline pose or None)} for the demo face, ICT (if present) and notebook 01."""
    out = {}
    rig, camera = build_demo_rig(**settings)
    out["demo"] = (rig, camera, DEMO_POSE)
    path = datasets.ict_facekit_path()
    if path is not None:
        rig, camera = build_demo_rig(FaceFeatures.ict(path), **settings)
        out["ICT"] = (rig, camera, None)
    rig, camera = notebook_rig(**settings)
    out["notebook 01"] = (rig, camera, NOTEBOOK_POSE)
    return out


def measure():
    """{(rig, deformer or "midline"): {"before": (rest, posed, increase), "after": ...}}."""
    figures: dict = {}
    for stage, settings in SETTINGS.items():
        for label, (rig, _, pose) in rigs(**settings).items():
            for name in rig.names:
                if any(kind in name.lower() for kind in KINDS):
                    figures.setdefault((label, name), {})[stage] = deformer_smoothness(rig, name)
            if pose is not None:
                figures.setdefault((label, "midline"), {})[stage] = midline_seam(rig, pose)
            # Two deformers whose regions meet at the midline, both at 1: the seam between them.
            for left in rig.names:
                right = left[:-2] + "_R"
                if left.endswith("_L") and right in rig.names and any(kind in left.lower() for kind in KINDS):
                    figures.setdefault((label, f"{left} + {right}, midline"), {})[stage] = midline_seam(
                        rig, {left: 1.0, right: 1.0})
    return figures


def table(figures) -> str:
    lines = ["| rig | deformer | rest largest | before: posed largest, increase | after: posed largest, increase "
             "| after ≤ rest |", "|---|---|---|---|---|---|"]
    for (label, name), stages in figures.items():
        rest = stages["after"][0]
        before, after = stages["before"], stages["after"]
        ok = "yes" if after[1] <= rest + TOLERANCE else f"no (+{after[1] - rest:.1f}°)"
        lines.append(f"| {label} | {name} | {rest:.1f}° | {before[1]:.1f}°, {before[2]:.1f}° | "
                     f"{after[1]:.1f}°, {after[2]:.1f}° | {ok} |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pictures", type=Path, help="also write the before/after picture sheet (PNG) here")
    args = parser.parse_args()
    print(table(measure()))
    if args.pictures is not None:
        from _smoothness_pictures import picture_sheet
        picture_sheet(args.pictures)
        print(f"\nwrote {args.pictures}")


if __name__ == "__main__":
    main()
