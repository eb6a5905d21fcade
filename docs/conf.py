"""Sphinx configuration of the sketchrig_nb site (``sphinx-build -W -b html docs docs/_build/html``)."""
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")

import sketchrig_nb  # noqa: E402

project = "sketchrig_nb"
author = "sketchrig_nb developers"
copyright = "sketchrig_nb developers"
release = version = sketchrig_nb.__version__

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]

root_doc = "index"
exclude_patterns = ["_build", "**.ipynb_checkpoints", "screenshots.py"]
html_theme = "furo"
html_title = f"sketchrig_nb {release}"
html_static_path = []
# The images the pages show, from docs/ itself.
html_extra_path = []

# Markdown pages and notebooks (myst-nb); `$...$` maths and `:::` fences.
myst_enable_extensions = ["colon_fence", "dollarmath"]
myst_heading_anchors = 3
# A type named in a docstring ("camera : Camera") resolves to the first of its namesakes.
suppress_warnings = ["myst.header", "ref.python"]

# The tutorials are executed at build time (never stored with outputs). One run a build: the cache
# lives in the build folder, so a rebuild of unchanged notebooks executes nothing, and a fresh
# folder (CI) executes each notebook once. A cell error fails the build.
nb_execution_mode = os.environ.get("SKETCHRIG_DOCS_EXECUTE", "cache")
nb_execution_cache_path = str(Path(os.environ.get("SKETCHRIG_DOCS_CACHE", ROOT / "docs" / "_build" / ".jupyter_cache")))
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

# API reference: numpydoc docstrings read by napoleon, one page a module (autosummary).
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_preprocess_types = False


# ---------------------------------------------------------------- docstrings
# The docstrings are written for help() as much as for this site: "|C_r|" there is a curve's length,
# not an rST substitution. Escape such bars outside literal text before docutils reads them.
_BARS = re.compile(r"(?<![|\\\w])\|(?=[^\s|])([^|`\n]*?[^\s|\\])\|(?![|\w])")


def _escape_bars(line: str) -> str:
    parts = line.split("``")
    parts[::2] = [_BARS.sub(r"\\|\1\\|", part) for part in parts[::2]]
    return "``".join(parts)


def _plain_bars(app, what, name, obj, options, lines):
    literal_indent = None
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None and line.strip() and indent <= literal_indent:
            literal_indent = None
        if literal_indent is None:
            lines[i] = _escape_bars(line)
            if line.rstrip().endswith("::"):
                literal_indent = indent


# --------------------------------------------------------------- notebooks
# A notebook's tool is a live widget: its saved state is megabytes of mesh and its viewer loads from a
# CDN, and neither draws anything without a kernel. Pages keep the pictures the notebook drew (and the
# tutorials' index shows the tools' static snapshots); the widget state and scripts are left out.
def _no_widget_state(app, pagename, templatename, context, doctree):
    js_files = getattr(app.env, "nb_metadata", {}).get(pagename, {}).get("js_files", {})
    for key in [k for k in js_files if k.startswith("ipywidgets")]:
        del js_files[key]


def setup(app):
    app.connect("autodoc-process-docstring", _plain_bars)
    app.connect("html-page-context", _no_widget_state, priority=400)
