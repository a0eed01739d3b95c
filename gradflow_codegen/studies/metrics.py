"""One chunk run by the generated package and reduced to one row per run: the metrics of
:func:`columns`; the trajectories are dropped."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.feasibility import REACH_TOLERANCE, distance_to_target
from ..runtime.constants import STATUS_NAMES
from ..runtime.simulation import check_output, interval_count
from .grid import Chunk, metric_columns


def columns(package) -> list[str]:
    """The metric columns of a study's table, in order."""
    return metric_columns(package.CONTROLS)


_PACKAGES: dict = {}


def _package(path: str):
    """The generated package at ``path``, imported once per process."""
    if path not in _PACKAGES:
        from ..codegen.pipeline import import_package

        if not (Path(path) / "__init__.py").exists():
            raise FileNotFoundError(f"{path}: no generated package here (workers need the "
                                    "output folder at the same path: a shared filesystem)")
        _PACKAGES[path] = import_package(path)
    return _PACKAGES[path]


def run_chunk(package_path: str, study: dict, chunk: Chunk, threads: int | None = None):
    """The table of one chunk (a pyarrow Table: written to its file as it is, a pandas
    DataFrame only where a study's table is shown), its trajectories dropped."""
    return reduce_chunk(study, chunk, *simulate_chunk(package_path, study, chunk, threads))


def simulate_chunk(package_path: str, study: dict, chunk: Chunk, threads: int | None = None):
    """One chunk's runs, one simulate_batch call: (the package, the batch)."""
    package = _package(package_path)
    settings = chunk.settings
    noise = None
    intervals = interval_count(study["t0"], settings["t_final"], settings["epsilon"])
    if study["noise"] > 0:
        check_output(intervals, len(chunk.runs), len(package.STATES), "all")  # before allocating
        noise = np.stack([np.random.default_rng([study["seed"], int(run)]).standard_normal(
            (intervals, len(package.STATES))) for run in chunk.runs]) * study["noise"]
    batch = package.simulate_batch(
        chunk.states, t_final=settings["t_final"], mode=study["mode"], params=chunk.params,
        gamma=settings["gamma"], epsilon=settings["epsilon"], substeps=settings["substeps"],
        threads=threads, limits=study["limits"], failures="keep", **study["robot"],
        plant_params=study["plant"] or None, noise=noise, controls=False,
        # the clearance needs every RK4 step; the rest needs only the sampling instants
        keep="all" if study["obstacles"] is not None else "samples")
    return package, batch


def reduce_chunk(study: dict, chunk: Chunk, package, batch):
    """A chunk's table (pyarrow) from its batch: its inputs, then :func:`metrics`."""
    import pyarrow as pa

    table = {name: np.full(len(chunk.states), value) for name, value in chunk.inputs.items()}
    for k, state in enumerate(package.STATES):
        table[f"x0_{state}"] = chunk.states[:, k]
    table["seed"] = np.full(len(chunk.states), study["seed"], dtype=np.int64)
    table["run"] = np.asarray(chunk.runs, dtype=np.int64)  # its noise comes from (seed, run)
    table.update(metrics(package, batch, chunk, chunk.settings, study["obstacles"]))
    table["status"] = pa.array(table["status"], pa.string())
    return pa.table(table)


def metrics(package, batch, chunk: Chunk, settings: dict, obstacles) -> dict:
    """The metric columns of one chunk, in :func:`columns` order. The trajectories are kept
    at the sampling instants (every RK4 step for models with obstacles, whose clearance is
    checked at each step): ``time_to_tolerance`` is the first sampling instant within the
    tolerance."""
    x, t = batch.x, batch.t                       # (B, N, n), (N,) or (B, N)
    B = x.shape[0]
    failed = np.asarray(batch.status) != 0
    # failed members stop early, and under limits every member keeps its own clock and ends
    # after its own number of intervals (NaN-padded after): find each one's last row
    ragged = failed.any() or t.ndim == 2
    last = _last_rows(x) if ragged else np.full(B, x.shape[1] - 1)
    final = x[np.arange(B), last]
    times = t if t.ndim == 2 else np.broadcast_to(t, x.shape[:2])
    final_time = times[np.arange(B), last]
    out: dict = {}
    if package.TARGET is not None:
        # x*(t) once per time of the shared grid (per member only with own clocks)
        distance = distance_to_target(package, x, t, chunk.params) if t.ndim == 1 else \
            distance_to_target(package, x.reshape(-1, x.shape[-1]),
                               np.nan_to_num(times.reshape(-1)), chunk.params).reshape(B, -1)
        out["final_distance"] = distance[np.arange(B), last]
        close = distance <= REACH_TOLERANCE
        first = np.argmax(close, axis=1)
        out["time_to_tolerance"] = np.where(close.any(axis=1), times[np.arange(B), first],
                                            np.nan)
    else:
        out["final_distance"] = out["time_to_tolerance"] = np.full(B, np.nan)
    ok = np.all(np.isfinite(final), axis=1) if ragged else ~failed
    potential = np.full(B, np.nan)
    if ok.any():
        potential[ok] = package.potential(final[ok], final_time[ok], chunk.params)
    out["final_potential"] = potential
    out["min_clearance"] = np.full(B, np.nan)
    if obstacles is not None:
        position = x[..., list(obstacles.coordinates)].reshape(-1, len(obstacles.coordinates))
        finite = np.all(np.isfinite(position), axis=1)
        distances = np.full(len(position), np.inf)
        distances[finite] = obstacles.nearest(
            position[finite], times.reshape(-1)[finite] if obstacles.moving else 0.0,
            chunk.params)
        out["min_clearance"] = np.min(distances.reshape(B, -1), axis=1)
    # accumulated by the compiled loop over every RK4 step (of a failed run: until it failed)
    for k, name in enumerate(package.CONTROLS):
        out[f"max_abs_u_{name}"] = batch.max_abs_u[:, k]
    out["control_energy"] = batch.control_energy
    status = np.array([STATUS_NAMES.get(int(code), "failed") for code in batch.status],
                      dtype=object)
    out["intervals"] = np.asarray(batch.intervals, dtype=np.int64) if batch.intervals \
        is not None else np.zeros(B, np.int64)
    if obstacles is not None:
        collided = (out["min_clearance"] <= 0) & (status == "ok")
        status[collided] = "collision"
    out["status"] = status
    out["failure_time"] = batch.failure_time
    order = columns(package)
    return {name: out[name] for name in order}


def _last_rows(x: np.ndarray) -> np.ndarray:
    """Each member's last finite row (failed members stop early)."""
    finite = np.all(np.isfinite(x), axis=2)
    return x.shape[1] - 1 - np.argmax(finite[:, ::-1], axis=1)
