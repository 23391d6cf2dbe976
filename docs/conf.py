"""Sphinx configuration of clikqp's documentation: the guide pages (Markdown, read by
myst-parser) and the API reference (autodoc of the library's docstrings, Google style).

Build (warnings are errors, as in CI): ``sphinx-build -W --keep-going -b html docs docs/_build/html``.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # the source tree, installed or not

import clikqp  # noqa: E402

project = "clikqp"
author = "the clikqp authors"
copyright = "the clikqp authors"
release = clikqp.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# Google-style docstrings only.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_attr_annotations = True

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
autoclass_content = "both"  # the class docstring and __init__'s Args

# Numpy's and Pinocchio's types are not in this documentation: don't try to resolve them.
nitpicky = False

html_theme = "alabaster"
html_title = f"clikqp {release}"
html_static_path: list[str] = []
