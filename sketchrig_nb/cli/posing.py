"""``sketchrig export-demo-rig`` and ``sketchrig pose``: a rig and strokes in files, posed (paper §3.1)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._common import UsageError, _check_out, _load_rig, _output_folder, _read_camera, _read_stroke, _write_json


def cmd_export_demo_rig(args) -> int:
    from ..curves import resample
    from ..datasets import demo_camera, demo_face, demo_face_features
    from ..io import save_rig

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"OUT {out} is a file; export-demo-rig writes a folder of files: give a folder path")
    _output_folder(out, "OUT")
    out.mkdir(exist_ok=True)                                 # only the last folder
    rig = demo_face()
    camera = demo_camera(args.width, args.height)
    save_rig(out / "rig", rig)
    _write_json(out / "camera.json", camera.to_dict())
    # Example strokes: the lower lip as reference, the same 10 px lower (more in the middle) as target.
    lip = resample(camera.project(rig.rest_vertices[demo_face_features()["lower_lip"]])[0], 24)
    s = np.linspace(0, 1, len(lip))
    target = lip + np.column_stack([np.zeros_like(s), 3 + 7 * np.sin(np.pi * s)])
    _write_json(out / "reference.json", np.round(lip, 2).tolist())
    _write_json(out / "target.json", np.round(target, 2).tolist())
    print(f"wrote {out / 'rig.json'} (+ .npz), camera.json, reference.json and target.json; try:\n"
          f"  sketchrig pose {out / 'rig.json'} --reference {out / 'reference.json'} "
          f"--target {out / 'target.json'} --camera {out / 'camera.json'} --out {out / 'result'}")
    return 0


def cmd_pose(args) -> int:
    from ..posing import pose
    from ..surface import Surface

    out = _check_out(args.out)
    rig = _load_rig(args.rig)
    camera = _read_camera(args.camera)
    reference_stroke = _read_stroke(args.reference, "reference")
    target_stroke = _read_stroke(args.target, "target")
    constraint_strokes = [_read_stroke(p, "constraint") for p in args.constraint or ()]
    surface = Surface(rig.deform(rig.rest), rig.faces)
    reference = _on_mesh(surface, camera, reference_stroke, f"reference stroke {args.reference}")
    constraints = [_on_mesh(surface, camera, c, f"constraint stroke {path}")
                   for c, path in zip(constraint_strokes, args.constraint or ())]
    try:
        result = pose(rig, camera, reference, target_stroke, constraints, solver=args.solver, l2=args.l2)
    except ValueError as error:
        raise UsageError(str(error)) from None
    base = out.with_suffix("") if out.suffix in (".json", ".png") else out
    record = {
        "format": "sketchrig.pose_result/1",
        "parameters": {name: float(value) for name, value in zip(rig.names, result.x)},
        "energy": float(result.energy),
        "pixel_error": float(result.pixel_error),
        "reset": list(result.reset_names),
        "solver": args.solver,
        "message": result.message,
        "time_s": float(result.time),
    }
    params_path = _write_json(base.with_suffix(".json"), record)
    png = _write_pose_picture(base.with_suffix(".png"), rig, camera, reference, target_stroke, result,
                              constraints)
    moved = {n: round(v, 3) for n, v in record["parameters"].items() if abs(v) > 1e-3}
    print(f"posed {len(rig.names)} parameters in {result.time:.2f} s: energy {result.energy:.4g}, "
          f"{result.pixel_error:.2f} px; moved {moved}")
    print(f"wrote {params_path} and {png}")
    return 0


def _on_mesh(surface, camera, stroke, what):
    """The stroke's curve on the mesh (project_stroke); a UsageError naming the stroke when it misses."""
    from ..surface import project_stroke

    try:
        return project_stroke(surface, camera, stroke)
    except ValueError as error:
        raise UsageError(f"the {what}: {error}") from None


def _write_pose_picture(path, rig, camera, reference, target_stroke, result, constraints=()):
    """Before and after, side by side: each with the reference (green), the target stroke (blue), constraints.

    The picture ``examples/pose_demo.py`` draws: the sketch on the face at rest, then the pose found.
    """
    from PIL import Image

    from .. import render

    pictures = []
    for x in (rig.rest, result.x):
        vertices = rig.deform(x)
        curves = [(reference.points(vertices), render.REFERENCE_COLOR)]
        curves += [(c.points(vertices), render.CONSTRAINT_COLOR) for c in constraints]
        pictures.append(render.snapshot(vertices, rig.faces, camera, curves=curves,
                                        strokes=[(target_stroke, render.TARGET_COLOR)]))
    labels = ["sketched: reference green, target blue", f"posed: {result.pixel_error:.1f} px from the target"]
    Image.fromarray(render.side_by_side(pictures, labels)).save(path)
    return path
