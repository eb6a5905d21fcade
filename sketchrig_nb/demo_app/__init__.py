"""What ``sketchrig demo`` serves: the notebook, its Voila template and its kernel manager.

``app.ipynb`` is the page. ``share/`` is a Jupyter data folder put on
``JUPYTER_PATH`` for Voila: it holds the ``sketchrig`` template (Voila's lab
template without its Font Awesome CDN links). :mod:`.kernels` holds the
kernel manager that caps how many kernels the demo keeps.
"""
from pathlib import Path

#: The Jupyter data folder holding the ``sketchrig`` Voila template.
SHARE = Path(__file__).resolve().parent / "share"
