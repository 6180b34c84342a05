"""Sphinx configuration of the sqpnav documentation site.

Build (from the repository root, after ``pip install -e '.[docs]'``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html

The Markdown pages in ``docs/`` are site pages (MyST); the API reference under
``docs/reference/`` is generated on every build from the modules' ``__all__``
(see ``docs/_apigen.py``), so a new public name appears without editing this file.
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS))

import _apigen  # noqa: E402  (needs the docs folder on the path)

import sqpnav  # noqa: E402

project = "sqpnav"
author = "the sqpnav developers"
copyright = "the sqpnav developers, MIT licence"
release = sqpnav.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 shipped with the site: the formulas render offline
    "sphinx.ext.viewcode",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
templates_path: list[str] = []

# --- MyST: the Markdown pages stay plain Markdown (they also read well on GitHub) ---
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 4  # GitHub-style anchors, as the pages' own links use
myst_dmath_double_inline = True

# --- autodoc / napoleon: numpy-style docstrings with shapes and units ---
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = False  # ":ivar name:" would cross-reference the name (ambiguous)
napoleon_use_rtype = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
autosummary_generate = False  # the pages are written by _apigen, not by autosummary

# --- HTML ---
html_theme = "furo"
html_title = f"sqpnav {release}"
html_static_path: list[str] = []

# The API pages are regenerated on every build (cheap: only text files).
_apigen.write_reference(DOCS / "reference")
