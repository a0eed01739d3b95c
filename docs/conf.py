"""Sphinx configuration of the gradflow-codegen site (``make docs`` -> build/docs).

Sphinx with MyST: the pages are Markdown like the rest of the repository (docs/method.md is
the theory page as it is), the API comes from the docstrings (autodoc with napoleon), and
the model-file and command-line references and the gallery are generated from the code at
build time (docs/_ext/generated_pages.py), so they cannot drift from it.
"""

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(DOCS.parent))

from gradflow_codegen.version import __version__  # noqa: E402

project = "gradflow-codegen"
author = "the gradflow-codegen developers"
release = version = __version__
extensions = ["myst_nb", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "generated_pages"]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}
# examples/notebook.ipynb (copied into _generated/) runs during every build: it cannot rot
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
root_doc = "index"
exclude_patterns = ["figures/README*", "__pycache__", "_build", "**.ipynb_checkpoints"]
myst_enable_extensions = ["colon_fence"]
# the site is self-contained (it is read offline, and its browser test has no network):
# no MathJax from a CDN, so formulas stay in the plain text the pages write them in, and a
# notebook output's LaTeX form gives way to its HTML or text form
nb_mime_priority_overrides = [("html", "text/latex", None)]
myst_heading_anchors = 3
suppress_warnings = ["myst.xref_missing"]
html_theme = "pydata_sphinx_theme"
html_title = "gradflow-codegen"
html_theme_options = {"navigation_with_keys": False, "show_prev_next": True}
html_context = {"default_mode": "light"}
html_static_path = ["_static"]
html_favicon = "_static/favicon.svg"
autodoc_typehints = "description"
autodoc_member_order = "bysource"
napoleon_numpy_docstring = True
