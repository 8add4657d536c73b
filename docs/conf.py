"""Sphinx configuration of the exuwalker user guide (``pip install -e '.[docs]'``, then
``python -m sphinx -W -b html docs docs/_build/html``). Markdown pages through MyST, the
Python API from its numpydoc docstrings, the example gallery (docs/examples/plot_*.py)
executed at build time by sphinx-gallery."""
import os
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("COLUMNS", "100")            # argparse help as printed in a terminal

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))   # the cli-help directive below

import exuwalker  # noqa: E402

project = "exuwalker"
author = "the exuwalker developers"
copyright = "the exuwalker developers"
version = release = exuwalker.__version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.mathjax", "numpydoc",
              "sphinx_gallery.gen_gallery", "cli_help"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "examples/README.rst", "Thumbs.db", ".DS_Store"]
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]     # the guide's pages keep their heading levels

autodoc_default_options = {"members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "min_reported_time": 1,
    "plot_gallery": "True",
}

html_theme = "alabaster"
html_title = f"exuwalker {release}"
html_static_path = []
