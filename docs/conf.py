"""Sphinx configuration of the spacerobot documentation (``make docs``: ``docs/_build/html``).

The API reference and the performance tables are generated at build time
(``docs/_generate.py``) from the package and from ``benchmarks/results_*.json``,
so neither can drift from what they describe.
"""
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS))
sys.path.insert(0, str(ROOT))

import _generate  # noqa: E402

import spacerobot  # noqa: E402

project = "spacerobot"
author = "the spacerobot developers"
copyright = "the spacerobot developers"
release = version = spacerobot.__version__

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_generated/*.md", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 4

# every cross-reference must resolve (sphinx-build -n -W)
nitpicky = True
autosummary_generate = True
autodoc_typehints = "none"  # the numpydoc Parameters sections state types, shapes and units
autodoc_default_options = {"members": True}
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()

html_theme = "pydata_sphinx_theme"
html_title = f"spacerobot {release}"
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2}
html_static_path = []


def setup(app):
    _generate.write_all(DOCS)
