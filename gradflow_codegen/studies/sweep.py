"""Studies: the runs of a grid of run-time inputs times a set of initial states, in chunks.

    gradflow-gen sweep MODEL.yaml --set epsilon=0.05:0.25:9 --set gamma=0.5,1,2
        [--set PARAM=...] [--x0-box LO,HI --samples N | --x0-file F.csv] [--seed S]
        [--mode pi] [--noise SIGMA] [--plant-set PARAM=...] [--scheduler ADDRESS] [-o OUTDIR]

    gradflow_codegen.sweep("model.yaml", grid={"epsilon": [0.1, 0.2]}, x0=X0) -> DataFrame

A study is split into chunks: one grid point and up to ``chunk`` initial states each, run by
one ``simulate_batch`` call of the generated package (compiled C over all cores locally; one
Dask task on a cluster). A chunk's rows are written to ``OUTDIR/chunks/<key>.parquet``
under the SHA-256 of everything its numbers depend on, so an interrupted study resumes
where it stopped and the same study gives the same file bit for bit on any engine: every
run's noise comes from its own seed (``seed`` and the run's index), not from the order in
which chunks happen to run. The modules: ``grid`` (the inputs and the plan of chunks),
``metrics`` (one chunk run and reduced), ``engines`` (threads or Dask), ``outputs`` (the
folder, the table, the summary, the figures) and this one (running a study).

Metrics are computed from each chunk's trajectories and the trajectories dropped (see
:func:`.metrics.columns`). Which engine runs the chunks changes nothing in the numbers.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import UsageError, printable
from ..extras import require
from ..scratch import scratch_file
from .engines import engine, worker_spec
from .grid import CHUNK_RUNS, Study, plan
from .outputs import check_outdir, prepare_outdir, write_outputs


#: Every chunk file names the chunk it holds (its key: the study and the chunk's inputs and
#: states), so that a file of another study or a damaged one is never merged.
CHUNK_COLUMN = "_chunk"
#: The largest chunk file read back (a chunk holds at most CHUNK_RUNS rows of metrics).
MAX_CHUNK_BYTES = 256 * 2 ** 20


def _chunk_table(chunk, path: Path):
    """A chunk file's table (pyarrow) without its key column, or None when the file is not
    this chunk's (another study's, damaged, too large, a link)."""
    import pyarrow.parquet as pq

    try:
        if path.is_symlink() or not path.is_file() or path.stat().st_size > MAX_CHUNK_BYTES:
            return None
        table = pq.read_table(path)
        names = table.column_names
        keys = set(table[CHUNK_COLUMN].to_pylist()) if CHUNK_COLUMN in names else set()
        if keys != {chunk.key} or "run" not in names \
                or sorted(table["run"].to_pylist()) != [int(r) for r in chunk.runs]:
            return None
    except Exception:  # noqa: BLE001 - pyarrow raises many kinds on a damaged file
        return None
    return table.drop_columns([CHUNK_COLUMN])


def _to_compute(chunks, folder: Path, kept: list, ignored: list):
    """The chunks not on disk yet, as they are planned; a chunk file already there that is
    this study's is kept (its runs counted in ``kept``), one that is not (another study's,
    damaged) is named in ``ignored`` and its chunk computed again. Each file is read once to
    check it, one at a time."""
    try:
        present = {entry.name for entry in os.scandir(folder)}
    except OSError:
        present = set()
    for chunk in chunks:
        name = f"{chunk.key}.parquet"
        if name in present:
            if _chunk_table(chunk, folder / name) is not None:
                kept.append(len(chunk.states))
                continue
            ignored.append(name)
        yield chunk


def chunk_tables(study: Study, outdir: Path):
    """Every chunk's table in run order, read back from OUTDIR/chunks one at a time (the
    outputs stream: a study never holds more than one chunk's rows)."""
    for chunk in study.chunks:
        yield _read_back(chunk, outdir / "chunks").to_pandas()


def _read_back(chunk, folder: Path):
    """A chunk's table from its file, which the study checked or wrote: UsageError when it
    changed since."""
    table = _chunk_table(chunk, folder / f"{chunk.key}.parquet")
    if table is None:
        raise UsageError(f"{folder / (chunk.key + '.parquet')} changed while the study ran "
                         "(it is not this study's chunk any more): run the command again",
                         field="-o")
    return table


def execute(study: Study, package_path: str, outdir: Path, *, scheduler: str | None = None,
            progress: bool = True, engine_object=None, collect: bool = True):
    """Run every chunk not on disk yet; returns (the table of every run, or None without
    ``collect``; how many chunks were computed now).

    Finished chunks are written as they arrive, so a KeyboardInterrupt loses only the chunks
    in flight; the same call resumes. With ``collect`` the chunks computed now are kept in
    memory and the others read back; without it nothing is kept: the outputs are then
    written from the chunk files (:func:`chunk_tables`)."""
    import pandas as pd
    from tqdm import tqdm

    chunks = study.chunks
    folder = outdir / "chunks"
    kept, ignored = [], []
    todo = _to_compute(chunks, folder, kept, ignored)
    runner = engine_object or engine(scheduler)
    bar = tqdm(total=study.runs, unit="run", disable=not progress,
               desc=f"sweep {study.model.name} ({runner.name})", smoothing=0.1)
    computed, count = {}, 0
    try:
        for chunk, table in runner.run(package_path, worker_spec(study), todo):
            _write_chunk(table, chunk.key, folder)
            if collect:
                computed[chunk.key] = table
            count += 1
            bar.update(len(chunk.states) + sum(kept))
            kept.clear()
    finally:
        bar.close()
        if engine_object is None:
            runner.close()
    if ignored:
        print(f"gradflow-gen: ignored {len(ignored)} chunk file(s) in {printable(str(folder))} "
              f"that are not this study's or are damaged (e.g. {printable(ignored[0])}); they "
              "were computed again", file=sys.stderr)
    if not collect:
        return None, count
    # (through pandas: a chunk file an earlier version wrote holds large strings)
    table = pd.concat([(computed[chunk.key] if chunk.key in computed
                        else _read_back(chunk, folder)).to_pandas() for chunk in chunks],
                      ignore_index=True)
    return table.sort_values("run", kind="stable").reset_index(drop=True), count


def _write_chunk(table, key: str, folder: Path) -> None:
    """OUTDIR/chunks/<key>.parquet (``table``: pyarrow), written under a scratch name and
    renamed; a folder that went away or a full disk is the output folder's error (exit 2
    naming -o), never the standard output's. The files are the study's own (read back on
    resuming): no dictionaries or statistics, which cost more than the write itself."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    target = folder / f"{key}.parquet"
    scratch = None
    try:
        scratch = scratch_file(target)
        keyed = table.append_column(CHUNK_COLUMN, pa.array([key] * len(table), pa.string()))
        pq.write_table(keyed, scratch, use_dictionary=False, write_statistics=False)
        os.replace(scratch, target)
    except OSError as error:
        if scratch is not None:
            scratch.unlink(missing_ok=True)
        raise UsageError(f"cannot write {printable(str(target))}: "
                         f"{error.strerror or error} (was {printable(str(folder))} removed "
                         "while the study ran?); the chunks written so far are kept",
                         field="-o") from None
    except BaseException:
        if scratch is not None:
            scratch.unlink(missing_ok=True)
        raise


def sweep(model_or_path, grid: Mapping[str, Sequence[float]], x0=None, *,
          scheduler: str | None = None, outdir=None, seed: int = 0, mode: str = "pi",
          noise: float = 0.0, plant: Mapping[str, float] | None = None, limits=None,
          chunk: int = CHUNK_RUNS, progress: bool = False, build=None,
          rate_limits=None, hold=None, smooth=None, sampling=None):
    """Run a study and return its table (a pandas DataFrame, one row per run).

    Parameters
    ----------
    model_or_path : Model or str
        A model, or a model file's path.
    grid : mapping of str to sequences of numbers
        Swept ``epsilon``, ``gamma``, ``substeps``, ``t_final`` or parameters: every
        combination runs, from every initial state of ``x0`` ((N, n); default the model's).
    scheduler : str, optional
        None (local threads), ``"local:N"`` (a Dask LocalCluster) or ``"tcp://host:port"``.
    outdir : str or PathLike, optional
        Keep the chunks there (a second call resumes) and write sweep.parquet, sweep.csv,
        summary.md, report.html and the heatmaps (default: nothing kept).
    seed, noise, plant, mode, chunk, progress, build
        Noise (standard deviation, seeded by (seed, run)), plant parameters that differ
        from the controller's, ``"pi"``, ``"classical"`` or ``"gradient"``, initial states
        per chunk, a tqdm bar, the package's folder (default: the per-user cache).
    limits, rate_limits, hold, smooth, sampling
        As for ``simulate`` (None: the model's).

    Returns
    -------
    pandas.DataFrame
        One row per run: the swept inputs, the initial state, seed and run index, the
        metrics (``final_distance``, ``time_to_tolerance``, ``min_clearance``,
        ``control_energy``, ...) and ``status``.

    Raises
    ------
    UsageError
        A bad grid, initial states, option or scheduler (naming the argument), or an
        ``outdir`` that holds another study.
    ModelError
        A bad model file.
    """
    from ..codegen.pipeline import cached_outdir, generate_model, package_substeps
    from ..frontend.model import Model, load_model

    require_studies("sweep()")
    model = model_or_path if isinstance(model_or_path, Model) else load_model(str(model_or_path))
    x0 = np.array([model.simulation.x0]) if x0 is None else x0
    build = build or cached_outdir(model)
    substeps, derivation = package_substeps(model, build)
    study = plan(model, grid, x0, seed=seed, mode=mode, noise=noise, plant=plant,
                 limits=limits, chunk=chunk, substeps=substeps,
                 robot={"rate_limits": rate_limits, "hold": hold, "smooth": smooth,
                        "sampling": sampling})
    if outdir is not None:
        check_outdir(study, Path(outdir))  # a foreign or damaged folder: before generating
    package_path = str(generate_model(model, build, derivation).path)
    runner = engine(scheduler)  # an unreachable scheduler fails before anything is written
    try:
        return _run(study, package_path, outdir, runner, progress)
    finally:
        runner.close()


def require_studies(field: str) -> None:
    """UsageError naming ``field`` when the studies extra is not installed (a core install
    generates and simulates without pandas, pyarrow, Dask and matplotlib)."""
    require("studies", field, "a study")


def _run(study: Study, package_path: str, outdir, runner, progress: bool):
    """The study's table, in a temporary folder or in ``outdir`` with its outputs."""
    import tempfile

    if outdir is None:
        with tempfile.TemporaryDirectory() as scratch:
            prepare_outdir(study, Path(scratch))
            return execute(study, package_path, Path(scratch), progress=progress,
                           engine_object=runner)[0]
    outdir = Path(outdir)
    prepare_outdir(study, outdir)
    table, _ = execute(study, package_path, outdir, progress=progress, engine_object=runner)
    write_outputs(study, outdir, [table])
    return table
