"""Sphinx configuration of the ppc-swarm site: ``python -m sphinx -W -b html docs docs/_build``.

The gallery (docs/examples/plot_*.py) runs when the site builds, at reduced sizes; set
``PPC_SWARM_DOCS_FULL=1`` for the full ones (see docs/examples/GALLERY_HEADER.rst).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
os.environ.setdefault("MPLBACKEND", "Agg")

from engine import __version__  # noqa: E402

project = "ppc-swarm"
author = "the ppc-swarm developers"
copyright = "2026, the ppc-swarm developers"
release = version = __version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "examples", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5"]
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# numpydoc: the API pages are generated from docstrings; every documented function and
# class is checked for its parameters, returns and summary (a missing one is a warning,
# and warnings are errors in the build)
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = {"PR01", "PR02", "RT01", "SS01", "GL08"}
numpydoc_validation_exclude = {r"\.__init__$", r"\.__enter__$", r"\.__exit__$"}
autodoc_default_options = {"members": False}
autodoc_typehints = "none"
autosummary_generate = False

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "show_memory": False,
    "reset_modules": ("matplotlib",),
    "capture_repr": ("_repr_html_",),
}

html_theme = "pydata_sphinx_theme"
html_title = f"ppc-swarm {release}"
html_theme_options = {
    "navigation_depth": 2,
    "show_toc_level": 2,
    "navbar_align": "left",
    "footer_start": ["copyright"],
}
html_static_path: list[str] = []
html_show_sourcelink = False
