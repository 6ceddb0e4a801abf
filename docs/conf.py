"""Sphinx configuration of the auv-governor-study documentation (``make docs``).

Pages generated at build time (so they cannot go stale) come from :mod:`auvdocs` in
``docs/_ext``: the equation index, the log's column dictionary and the command line's help.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # the project's packages, installed or not
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")
# The theme's accessible-pygments sets the root logger to INFO at import; keep the gallery's
# local Dask clusters from printing their start-up lines into the build's output.
os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")

import solvers  # noqa: E402

project = "auv-governor-study"
author = "the auv-governor-study authors"
copyright = "2019-2026, " + author  # noqa: A001 - Sphinx's name
release = solvers.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
    "auvdocs",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "_generated/*.rst.txt", "**/*.ipynb", "**/*.py", "**/*.zip"]
source_suffix = {".rst": "restructuredtext"}
root_doc = "index"

# --- autodoc / autosummary / numpydoc -----------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's sections carry the types
numpydoc_show_class_members = False  # autodoc lists the members; no stub tables
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# --- sphinx-gallery -------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": [str(ROOT / "examples")],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": False,  # every failure is listed, then the build fails
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib", "auvdocs.reset_registries"),
}

# --- HTML ----------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"auv-governor-study {release}"
html_static_path = ["_static"]
html_css_files = ["auvdocs.css"]
