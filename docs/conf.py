"""Sphinx configuration of the balance_opt documentation.

Build (from the repository root, the docs extra installed: ``pip install -c constraints.txt '.[docs]'``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html      # the site; warnings are errors
    sphinx-build -W --keep-going -b doctest docs docs/_build/doctest  # the code examples of pages and docstrings

The gallery (``docs/examples/plot_*.py``) is executed by sphinx-gallery during the html build, with
matplotlib's Agg backend; its pages and figures are written to ``docs/auto_examples/`` (not committed).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")  # the gallery and the doctests draw without a display

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout's package, also when it is not installed

from balance_opt.version import __version__  # noqa: E402

# -- project ------------------------------------------------------------------------------------------
project = "balance_opt"
author = "the balance_opt authors"
copyright = "2026, the balance_opt authors"
version = release = __version__

# -- extensions ---------------------------------------------------------------------------------------
extensions = [
    "myst_parser",  # the pages are MyST Markdown
    "sphinx.ext.autodoc",  # the API reference from the docstrings ...
    "numpydoc",  # ... which are numpydoc
    "sphinx.ext.doctest",  # `-b doctest`: the examples of the pages and of the docstrings
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",  # docs/examples -> docs/auto_examples, executed at build time
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "examples/GALLERY_HEADER.rst", "**.ipynb_checkpoints", "sg_execution_times.rst"]
templates_path: list[str] = []

# -- MyST ---------------------------------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath"]
myst_heading_anchors = 3  # `[text](page.md#a-heading)` links to headings down to ###

# -- autodoc and numpydoc -----------------------------------------------------------------------------
# ":members:" is given on each automodule (a default "members" would override their explicit lists in Sphinx 9.0)
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # the numpydoc sections give the types (with units)
autodoc_class_signature = "mixed"
autodoc_inherit_docstrings = True
numpydoc_show_class_members = False  # every member is documented below its class by autodoc
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True

# -- doctest ------------------------------------------------------------------------------------------
doctest_test_doctest_blocks = "default"  # the `>>>` blocks of docstrings too

# -- the gallery --------------------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",  # every plot_*.py is executed
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,  # a failing example fails the build
    "download_all_examples": False,
    "remove_config_comments": True,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "min_reported_time": 0,
    "show_memory": False,
    "write_computation_times": True,
}

# -- HTML ---------------------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"balance_opt {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
