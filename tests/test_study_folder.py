"""The study folder is not trusted (issue 26, item 6): a chunk file names its study and
chunk and is ignored otherwise; every malformed piece is refused with one line naming it
(exit 2) before anything is generated; nothing is written through a link."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pandas as pd
import pytest

from gradflow_codegen.cli import main

from .conftest import ROOT

UNICYCLE = ROOT / "models" / "unicycle_stabilize.yaml"


def sweep_args(outdir, build, *extra):
    return ["sweep", str(UNICYCLE), "--set", "gamma=1,2", "--x0-box=-0.5,0.5", "--samples",
            "4", "--chunk", "2", "--quiet", "-o", str(outdir), "--build", str(build), *extra]


@pytest.fixture
def study(tmp_path, capsys):
    outdir = tmp_path / "study"
    assert main(sweep_args(outdir, tmp_path / "build")) == 0
    capsys.readouterr()
    return outdir


def test_a_chunk_of_another_study_is_ignored_and_reported(study, tmp_path, capsys):
    chunks = sorted((study / "chunks").glob("*.parquet"))
    reference = pd.read_parquet(study / "sweep.parquet")
    # plant another study's numbers under this study's chunk name
    other = pd.read_parquet(chunks[1])
    other["final_distance"] = 1e9
    other["_chunk"] = "0" * 32
    other.to_parquet(chunks[0], index=False)
    chunks[1].write_bytes(b"not parquet at all")
    assert main(sweep_args(study, tmp_path / "build")) == 0
    captured = capsys.readouterr()
    assert "ignored 2 chunk file(s)" in captured.err and "2 chunks run now" in captured.out
    again = pd.read_parquet(study / "sweep.parquet")
    assert np.array_equal(again["final_distance"], reference["final_distance"])


@pytest.mark.parametrize("record", ["[]", '"text"', "42", "null", "[" * 100_000,
                                    "{broken"])
def test_a_malformed_study_record_is_refused(study, tmp_path, capsys, record):
    (study / "study.json").write_text(record)
    build = tmp_path / "build2"
    assert main(sweep_args(study, build)) == 2
    err = capsys.readouterr().err
    assert "study.json is not a study record" in err and len(err.strip().splitlines()) == 1
    assert not build.exists()  # refused before generating


def test_damaged_folders_and_links_are_refused_before_generating(study, tmp_path, capsys):
    build = tmp_path / "build2"
    shutil.rmtree(study / "chunks")
    assert main(sweep_args(study, build)) == 2
    (study / "chunks").mkdir()
    (study / "sweep.csv").unlink()
    (study / "sweep.csv").mkdir()
    assert main(sweep_args(study, build)) == 2
    (study / "sweep.csv").rmdir()
    victim = tmp_path / "victim.csv"
    victim.write_text("keep me")
    os.symlink(victim, study / "sweep.csv")
    assert main(sweep_args(study, build)) == 2
    assert victim.read_text() == "keep me"
    errors = capsys.readouterr().err.strip().splitlines()
    assert "chunks is missing or not a folder" in errors[0]
    assert "sweep.csv is a link or not a file" in errors[1]
    assert "sweep.csv is a link or not a file" in errors[2]
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    assert main(sweep_args(a_file, build)) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert not build.exists()


def test_a_foreign_folder_is_refused_before_the_package_is_generated(tmp_path, capsys):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    build = tmp_path / "build"
    assert main(sweep_args(foreign, build)) == 2
    assert "is not a study's folder" in capsys.readouterr().err
    assert not build.exists() and sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


def test_a_study_of_other_inputs_is_refused(study, tmp_path, capsys):
    record = json.loads((study / "study.json").read_text())
    record["seed"] = 99
    (study / "study.json").write_text(json.dumps(record))
    assert main(sweep_args(study, tmp_path / "build2")) == 2
    assert "holds chunks of another study (its seed differ" in capsys.readouterr().err


def test_a_large_grid_plans_without_materializing_its_runs():
    """10^7 runs: the chunk descriptors keep their run indices as ranges (an array per chunk
    made a 10^8-run grid grow by 20 MB/s before its first chunk)."""
    import time

    from gradflow_codegen.frontend.model import load_model
    from gradflow_codegen.studies.grid import plan

    model = load_model(str(UNICYCLE))
    x0 = np.random.default_rng(0).standard_normal((10_000, 3))
    start = time.process_time()
    study = plan(model, {"gamma": list(np.linspace(0.5, 2.0, 1000))}, x0)
    chunks = study.chunks
    assert study.runs == 10_000_000 and len(chunks) == 10_000
    assert isinstance(chunks[-1].runs, range) and chunks[-1].runs[-1] == 9_999_999
    assert time.process_time() - start < 10.0


def test_the_outputs_stream_one_chunk_at_a_time(tmp_path):
    """write_outputs pulls the chunk tables one by one and lets each go: at most the one it
    works on and the one before stay alive, whatever the study's size, and the files and
    the per-grid-point summary are those of the whole table."""
    import gc
    import weakref

    import pandas as pd

    from gradflow_codegen.frontend.model import load_model
    from gradflow_codegen.studies.grid import plan
    from gradflow_codegen.studies.outputs import write_outputs

    model = load_model(str(ROOT / "models" / "unicycle_stabilize.yaml"))
    x0 = np.zeros((4, 3))
    study = plan(model, {"gamma": [0.5, 1.0, 2.0, 4.0, 8.0]}, x0)
    alive: list = []
    peak = 0

    def tables():
        nonlocal peak
        for point in range(5):
            for half in range(2):  # two chunks per grid point
                runs = np.arange(point * 4 + 2 * half, point * 4 + 2 * half + 2)
                table = pd.DataFrame({"gamma": study.grid["gamma"][point], "run": runs,
                                      "status": "ok", "final_distance": 1e-3 * (point + 1),
                                      "time_to_tolerance": 1.0, "min_clearance": np.nan,
                                      "control_energy": float(point)})
                gc.collect()
                peak = max(peak, sum(ref() is not None for ref in alive))
                alive.append(weakref.ref(table))
                yield table

    written, totals = write_outputs(study, tmp_path, tables())
    assert peak <= 2, peak
    assert totals.runs == 20 and totals.reached == 20 and dict(totals.statuses) == {"ok": 20}
    whole = pd.read_csv(tmp_path / "sweep.csv")
    assert len(whole) == 20 and whole["run"].tolist() == list(range(20))
    assert pd.read_parquet(tmp_path / "sweep.parquet")["run"].tolist() == list(range(20))
    assert [round(p["control_energy"]) for p in totals.points] == [0, 1, 2, 3, 4]
    assert {path.name for path in written} >= {"sweep.parquet", "sweep.csv", "summary.md",
                                                "sweep_gamma.png"}


def test_heatmaps_use_fixed_and_log_scales_and_annotate_every_cell():
    """Shares on a fixed 0-1 scale even when every share is 1; distances and energies on log
    scales (1e-16 and 7e-3 in one map); each cell carries its value."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from gradflow_codegen.studies.outputs import heatmap_figure

    points = pd.DataFrame({"epsilon": [0.1, 0.1, 0.2, 0.2], "gamma": [1.0, 2.0, 1.0, 2.0],
                           "reached": [1.0, 1.0, 1.0, 1.0],
                           "final_distance": [1e-16, 7e-3, 3e-9, 1e-12],
                           "control_energy": [10.0, 300.0, 20.0, 40.0]})
    figure = heatmap_figure(points, "epsilon", "gamma")
    share, distance, energy = figure.axes[:3]
    assert (share.images[0].norm.vmin, share.images[0].norm.vmax) == (0.0, 1.0)
    assert isinstance(distance.images[0].norm, LogNorm) and \
        distance.images[0].norm.vmin == pytest.approx(1e-16)
    assert isinstance(energy.images[0].norm, LogNorm)
    assert sorted(text.get_text() for text in share.texts) == ["100%"] * 4
    assert "7e-03" in [text.get_text() for text in distance.texts] or \
        "0.007" in [text.get_text() for text in distance.texts]
    plt.close(figure)


def test_a_study_is_planned_at_the_substeps_the_package_runs():
    """A degree-4 model without substeps runs 16 RK4 steps per period of its fastest tone,
    many more than 50: a horizon that fits at 50 but not at the package's rule is refused
    before anything is generated, as simulate would refuse it."""
    from gradflow_codegen.derivation.derive import derive
    from gradflow_codegen.errors import UsageError
    from gradflow_codegen.frontend.model import load_model
    from gradflow_codegen.runtime.constants import DEFAULT_SUBSTEPS, MAX_STEPS
    from gradflow_codegen.studies.grid import plan

    model = load_model(str(ROOT / "models" / "chained_form_5.yaml"))
    assert model.simulation.substeps is None
    substeps = derive(model).substeps
    assert substeps > 2 * DEFAULT_SUBSTEPS
    t_final = model.controller.epsilon * MAX_STEPS / ((substeps + DEFAULT_SUBSTEPS) / 2)
    x0 = np.zeros((1, 5))
    with pytest.raises(UsageError, match="RK4 steps"):
        plan(model, {"t_final": [t_final]}, x0)
    study = plan(model, {"t_final": [t_final / 2]}, x0, substeps=substeps)
    assert study.substeps == substeps


def test_a_grid_of_10_8_points_is_planned_as_it_runs():
    """10^8 grid points: counted without planning them, the first chunk ready at once (the
    plan is made as the chunks are asked for)."""
    import time

    from gradflow_codegen.frontend.model import load_model
    from gradflow_codegen.studies.grid import plan

    model = load_model(str(ROOT / "models" / "unicycle_varying_gains.yaml"))
    start = time.process_time()
    study = plan(model, {"gamma": list(np.linspace(0.5, 2.0, 10_000)),
                         "w": list(np.linspace(1.0, 2.0, 10_000))},
                 np.array([model.simulation.x0]))
    chunks = study.chunks
    assert len(chunks) == 10 ** 8 and study.runs == 10 ** 8
    first = next(iter(chunks))
    assert first.runs == range(0, 1) and first.inputs == {"gamma": 0.5, "w": 1.0}
    assert chunks[3].inputs["w"] == pytest.approx(1.0 + 3 / 9_999)
    assert time.process_time() - start < 20.0


@pytest.mark.parametrize("size", [2, 6, 12])
def test_heatmap_labels_never_overlap(size):
    """Labels are sized to their cells: on a 2 x 2, a 6 x 6 and a 12 x 12 grid no two of a
    map's labels overlap and none leaves its cell (the old fixed size printed
    0.00640.0059)."""
    import matplotlib.pyplot as plt

    from gradflow_codegen.studies.outputs import heatmap_figure

    grid = np.linspace(0.01, 0.2, size)
    first, second = np.meshgrid(grid, grid)
    rng = np.random.default_rng(1)
    points = pd.DataFrame({"epsilon": first.ravel(), "gamma": second.ravel(),
                           "reached": rng.uniform(0, 1, size * size),
                           "final_distance": rng.uniform(1e-3, 1e-2, size * size),
                           "control_energy": rng.uniform(100, 999, size * size)})
    figure = heatmap_figure(points, "epsilon", "gamma")
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    for ax in figure.axes[:3]:
        boxes = [text.get_window_extent(renderer) for text in ax.texts]
        if not boxes:
            assert "too small to label" in ax.get_title() and size == 12
            continue
        assert len(boxes) == size * size
        cell = ax.get_window_extent(renderer).width / size
        assert all(box.width < cell for box in boxes)
        for i, box in enumerate(boxes):
            assert not any(box.overlaps(other) for other in boxes[i + 1:]), ax.get_title()
    plt.close(figure)
