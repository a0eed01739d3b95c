"""examples/notebook.ipynb is committed without outputs. It runs top to bottom in a real
kernel in every build of the site (myst-nb, errors fail the build): tests/test_docs.py checks
the page's outputs."""

from __future__ import annotations

import pytest

from .conftest import ROOT

nbformat = pytest.importorskip("nbformat")

NOTEBOOK = ROOT / "examples" / "notebook.ipynb"


def test_the_notebook_is_committed_without_outputs():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None
