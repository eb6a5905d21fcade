"""``python -m sketchrig_nb.datasets.examples``: where the example files are, and a command using them."""
from . import example_path

curves, camera = example_path("grid_bbaf2n_curves.json"), example_path("demo_camera.json")
print(curves)
print(camera)
print("try:\n  sketchrig export-demo-rig demo/\n"
      f"  sketchrig animate $SKETCHRIG_DATA/grid/bbaf2n.mpg --rig demo/rig.json --curves {curves} "
      f"--camera {camera} --out bbaf2n_demo")
