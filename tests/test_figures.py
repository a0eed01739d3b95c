"""``make figures`` (docs/figures.py) draws the gallery from the shipped models: a figure
drawn here from its model and every title typeset by matplotlib's mathtext, so that the
script cannot drift from the model's API or carry a formula mathtext cannot read."""

from __future__ import annotations

import importlib.util

import pytest

from .conftest import ROOT

matplotlib = pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def figures():
    spec = importlib.util.spec_from_file_location("gallery_figures", ROOT / "docs" / "figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_title_is_typeset(figures):
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    titles = [example[-1] for example in figures.EXAMPLES] + list(figures.VARIANT_TITLES.values())
    figure = plt.figure()
    try:
        for title in titles:
            assert "eps =" not in title and "x*" not in title, title  # ASCII formulas
            text = figure.text(0, 0, title)
            figure.canvas.draw()  # ValueError on a formula mathtext cannot parse
            text.remove()
    finally:
        plt.close(figure)


def test_a_gallery_figure_is_drawn_from_its_model(figures, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(figures, "BUILD", tmp_path / "build")
    example = next(entry for entry in figures.EXAMPLES if entry[0] == "unicycle_stabilize")
    figures.figure(tmp_path, *example)
    drawn = tmp_path / "unicycle_stabilize.png"
    assert drawn.stat().st_size > 20_000
    assert "under the bound at every sampling instant: True" in capsys.readouterr().out
