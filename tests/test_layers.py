"""The core never imports a widget library (design.md: core first, widgets thin)."""
import subprocess
import sys


def test_core_imports_no_widget_library():
    code = (
        "import sys, sketchrig_nb, sketchrig_nb.cli;"
        "import sketchrig_nb.video, sketchrig_nb.posing, sketchrig_nb.articulation, sketchrig_nb.gltf;"
        "import sketchrig_nb.datasets.demo_rig;"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('ipywidgets', 'ipycanvas', 'pythreejs', 'traitlets')];"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"the core imported widget modules: {out}"


def test_public_names_of_the_design_contract():
    import sketchrig_nb as sk
    from sketchrig_nb import datasets, render, widgets  # noqa: F401
    for name in ("Camera", "Surface", "SurfaceCurve", "project_stroke", "Rig", "BlendShapeRig", "SketchDeformer",
                 "SketchRig", "select_regions", "estimate_reference_curve", "pose", "track_curves", "retarget",
                 "animate"):
        assert hasattr(sk, name), name
    assert callable(datasets.demo_face) and callable(datasets.load_ict_facekit) and callable(render.snapshot)
    assert hasattr(widgets, "PosingTool")
