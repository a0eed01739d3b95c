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
extensions = ["myst_nb", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax",
              "sphinx-mathjax-offline", "generated_pages"]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}
# examples/notebook.ipynb (copied into _generated/) runs during every build: it cannot rot
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
root_doc = "index"
exclude_patterns = ["figures/README*", "__pycache__", "_build", "**.ipynb_checkpoints"]
# formulas are LaTeX in the pages ($...$, $$...$$), typeset by the MathJax that
# sphinx-mathjax-offline copies into the site: it is read offline, and its browser test has
# no network, so nothing comes from a CDN
myst_enable_extensions = ["colon_fence", "dollarmath", "amsmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.xref_missing"]
html_theme = "pydata_sphinx_theme"
html_title = "gradflow-codegen"
# one header row: the four sections (each page's own section in the left sidebar), the
# search box and the theme switch
html_theme_options = {"navigation_with_keys": False, "show_prev_next": True,
                      "header_links_before_dropdown": 5,
                      "navbar_start": ["navbar-logo"], "navbar_center": ["navbar-nav"],
                      "navbar_end": ["search-button-field", "theme-switcher"],
                      "navbar_persistent": [], "secondary_sidebar_items": ["page-toc"],
                      "show_toc_level": 1, "navigation_depth": 2}
html_context = {"default_mode": "light"}
html_static_path = ["_static"]
html_css_files = ["gradflow.css"]
html_favicon = "_static/favicon.svg"
autodoc_typehints = "description"
autodoc_member_order = "bysource"
napoleon_numpy_docstring = True
