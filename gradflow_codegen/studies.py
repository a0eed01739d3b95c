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
which chunks happen to run.

Metrics are computed from each chunk's trajectories and the trajectories dropped (see
:func:`columns`). Which engine runs the chunks changes nothing in the numbers.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import UsageError
from .feasibility import REACH_TOLERANCE
from .runtime.constants import MODES, STATUS_NAMES

#: Run-time settings a study may sweep besides the model's parameters.
SETTINGS = ("epsilon", "gamma", "substeps", "t_final")
#: Most values one ``--set`` may give, and most runs without ``--yes``.
MAX_VALUES = 10 ** 6
MAX_RUNS = 10 ** 8
#: Default initial states per chunk; a chunk is also capped by the memory its trajectories
#: take while their metrics are computed.
CHUNK_RUNS = 1000
CHUNK_BYTES = 256 * 2 ** 20
#: How long a scheduler may take to answer ($GRADFLOW_CONNECT_SECONDS overrides).
CONNECT_SECONDS = 10.0


def columns(package) -> list[str]:
    """The metric columns of a study's table, in order."""
    return (["final_distance", "final_potential", "time_to_tolerance", "min_clearance"]
            + [f"max_abs_u_{name}" for name in package.CONTROLS]
            + ["control_energy", "intervals", "status", "failure_time"])


# -- reading the inputs ------------------------------------------------------------------

def parse_values(text: str, option: str = "--set") -> tuple[float, ...]:
    """``a:b:n`` (n values from a to b), ``v1,v2,...`` or one value, as finite floats."""
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise UsageError(f"expected a:b:n or a comma list, got {text!r}", field=option)
        low, high = (_number(part, option) for part in parts[:2])
        count = _number(parts[2], option)
        if count != int(count) or not 1 <= count <= MAX_VALUES:
            raise UsageError(f"a:b:n needs a whole n from 1 to {MAX_VALUES:,}, got {parts[2]!r}",
                             field=option)
        return tuple(float(v) for v in np.linspace(low, high, int(count)))
    items = [item for item in text.split(",")]
    if not text.strip() or any(not item.strip() for item in items):
        raise UsageError(f"expected values, got {text!r}", field=option)
    if len(items) > MAX_VALUES:
        raise UsageError(f"{len(items):,} values; the limit is {MAX_VALUES:,}", field=option)
    return tuple(_number(item, option) for item in items)


def _number(text: str, option: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"expected a number, got {text!r}", field=option) from None
    if not math.isfinite(value):
        raise UsageError(f"expected a finite number, got {text!r}", field=option)
    return value


def parse_assignments(items: Sequence[str], option: str) -> dict[str, tuple[float, ...]]:
    """``NAME=VALUES`` items into an ordered mapping (a name given twice is an error)."""
    result: dict[str, tuple[float, ...]] = {}
    for item in items:
        name, equals, values = item.partition("=")
        name = name.strip()
        if not equals or not name:
            raise UsageError(f"expected NAME=VALUES, got {item!r}", field=option)
        if name in result:
            raise UsageError(f"{name!r} is given twice", field=option)
        result[name] = parse_values(values, f"{option} {name}")
    return result


def box_states(model, box: Sequence[str], samples: int, seed: int) -> np.ndarray:
    """``samples`` initial states drawn uniformly (seeded) from a box: ``LO,HI`` for every
    state, or ``NAME=LO,HI`` per state (the others stay at the model's x0)."""
    if samples < 1 or samples > MAX_VALUES:
        raise UsageError(f"expected 1 to {MAX_VALUES:,} samples, got {samples}",
                         field="--samples")
    low, high = np.array(model.x0, dtype=float), np.array(model.x0, dtype=float)
    for item in box:
        name, equals, bounds = item.rpartition("=")
        indices = range(model.n) if not equals else [_state(model, name, "--x0-box")]
        values = parse_values(bounds, "--x0-box")
        if len(values) != 2 or not values[0] <= values[1]:
            raise UsageError(f"expected LO,HI with LO <= HI, got {bounds!r}", field="--x0-box")
        for index in indices:
            low[index], high[index] = values
    return np.random.default_rng([seed, 0]).uniform(low, high, (samples, model.n))


def _state(model, name: str, option: str) -> int:
    if name not in model.states:
        raise UsageError(f"unknown state {name!r}; the states are {list(model.states)}",
                         field=option)
    return model.states.index(name)


def file_states(model, path: str) -> np.ndarray:
    """Initial states from a CSV file with a header naming the states (any order)."""
    import pandas as pd

    try:
        table = pd.read_csv(path)
    except (OSError, ValueError) as error:
        raise UsageError(f"cannot read {path}: {error}", field="--x0-file") from None
    missing = [name for name in model.states if name not in table.columns]
    if missing:
        raise UsageError(f"{path} has no column for {missing} (its header must name the "
                         f"states {list(model.states)})", field="--x0-file")
    try:
        states = table[list(model.states)].to_numpy(dtype=float)
    except (TypeError, ValueError):
        raise UsageError(f"{path} holds values that are not numbers", field="--x0-file") \
            from None
    if not len(states) or not np.all(np.isfinite(states)):
        raise UsageError(f"{path} needs at least one row of finite numbers", field="--x0-file")
    return states


# -- the study ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Chunk:
    """One grid point and a slice of the initial states: one simulate_batch call."""

    settings: dict          # epsilon, gamma, substeps, t_final (resolved numbers)
    params: dict            # the controller's parameters at this grid point
    inputs: dict            # the swept inputs' values (the table's first columns)
    first: int              # index of the first initial state
    states: np.ndarray      # (B, n)
    runs: np.ndarray        # (B,) global run indices (the noise seeds)
    key: str = ""


@dataclass(frozen=True)
class Study:
    """A validated study of one model (see :func:`plan`)."""

    model: object
    grid: dict
    x0: np.ndarray
    seed: int = 0
    mode: str = "pi"
    noise: float = 0.0
    plant: dict = field(default_factory=dict)
    limits: dict | None = None
    chunk: int = CHUNK_RUNS

    @property
    def runs(self) -> int:
        return math.prod(len(values) for values in self.grid.values()) * len(self.x0)

    def identity(self) -> dict:
        """What makes two studies the same (``OUTDIR/study.json``)."""
        return {"model": self.model.hash, "grid": {k: list(v) for k, v in self.grid.items()},
                "x0": hashlib.sha256(np.ascontiguousarray(self.x0).tobytes()).hexdigest(),
                "seed": self.seed, "mode": self.mode, "noise": self.noise,
                "plant": self.plant, "limits": self.limits}

    @functools.cached_property
    def chunks(self) -> list[Chunk]:
        """The study's chunks in run order (computed once: each key hashes its states)."""
        model, names = self.model, list(self.grid)
        defaults = {"epsilon": model.epsilon, "gamma": model.gamma,
                    "substeps": model.substeps, "t_final": model.t_final}
        parameters = dict(model.parameters)
        per_state = 8 * (model.n + model.m + 1)
        chunks = []
        for point_index, point in enumerate(itertools.product(*self.grid.values())):
            inputs = dict(zip(names, point))
            settings = {**defaults, **{k: v for k, v in inputs.items() if k in SETTINGS}}
            settings["substeps"] = int(settings["substeps"])
            params = {**parameters, **{k: v for k, v in inputs.items() if k not in SETTINGS}}
            intervals = round((settings["t_final"] - model.t0) / settings["epsilon"])
            # what a chunk keeps while its metrics are computed (see run_chunk)
            rows = intervals * settings["substeps"] + 1 if model.obstacles is not None \
                else intervals + 1
            size = max(1, min(self.chunk, CHUNK_BYTES // max(per_state * rows, 1)))
            for first in range(0, len(self.x0), size):
                states = self.x0[first:first + size]
                runs = point_index * len(self.x0) + first + np.arange(len(states))
                chunk = Chunk(settings, params, inputs, first, states, runs)
                chunks.append(Chunk(**{**chunk.__dict__, "key": self._key(chunk)}))
        return chunks

    def _key(self, chunk: Chunk) -> str:
        text = json.dumps({**self.identity(), "grid": None, "x0": None,
                           "settings": chunk.settings, "params": chunk.params,
                           "inputs": chunk.inputs, "first": chunk.first}, sort_keys=True)
        digest = hashlib.sha256(text.encode())
        digest.update(np.ascontiguousarray(chunk.states).tobytes())
        return digest.hexdigest()[:32]


def plan(model, grid: Mapping[str, Sequence[float]], x0, *, seed: int = 0, mode: str = "pi",
         noise: float = 0.0, plant: Mapping[str, float] | None = None, limits=None,
         chunk: int = CHUNK_RUNS, allow_huge: bool = False) -> Study:
    """Check a study's inputs against the model (UsageError naming the option)."""

    if mode not in MODES:
        raise UsageError(f"expected one of {list(MODES)}, got {mode!r}", field="--mode")
    parameters = dict(model.parameters)
    checked = {}
    for name, values in grid.items():
        if name not in SETTINGS and name not in parameters:
            raise UsageError(f"unknown swept name {name!r}: sweep {', '.join(SETTINGS)} or a "
                             f"parameter ({', '.join(parameters) or 'the model has none'})",
                             field=f"--set {name}")
        values = tuple(float(v) for v in values)
        if not values or not all(math.isfinite(v) for v in values):
            raise UsageError("expected at least one finite value", field=f"--set {name}")
        if name in ("epsilon", "gamma") and min(values) <= 0:
            raise UsageError(f"{name} must be positive", field=f"--set {name}")
        if name == "substeps" and any(v != int(v) or v < 1 for v in values):
            raise UsageError("substeps must be whole numbers >= 1", field="--set substeps")
        if name == "t_final" and min(values) <= model.t0:
            raise UsageError(f"t_final must exceed t0 = {model.t0:g}", field="--set t_final")
        checked[name] = values
    x0 = np.ascontiguousarray(x0, dtype=float)
    if x0.ndim != 2 or x0.shape[1] != model.n or not len(x0) or not np.all(np.isfinite(x0)):
        raise UsageError(f"initial states must be a non-empty (N, {model.n}) array of finite "
                         "numbers", field="--x0-box")
    if not (math.isfinite(noise) and noise >= 0):
        raise UsageError(f"expected a noise level >= 0, got {noise}", field="--noise")
    plant = dict(plant or {})
    for name, value in plant.items():
        if name not in parameters:
            raise UsageError(f"unknown parameter {name!r} (parameters: "
                             f"{', '.join(parameters) or 'none'})", field="--plant-set")
        if not math.isfinite(value):
            raise UsageError(f"expected a finite value for {name}", field="--plant-set")
    if (noise or plant) and mode != "pi":
        raise UsageError("measurement noise and plant mismatch act on the sampled controller: "
                         "use --mode pi", field="--noise" if noise else "--plant-set")
    if not (isinstance(chunk, int) and chunk >= 1):
        raise UsageError(f"expected a chunk size >= 1, got {chunk!r}", field="--chunk")
    study = Study(model, checked, x0, int(seed), mode, float(noise), plant, limits, chunk)
    if study.runs > MAX_RUNS and not allow_huge:
        raise UsageError(f"the grid has {study.runs:,} runs, more than {MAX_RUNS:,}; give "
                         "--yes to run it anyway", field="--set")
    return study


# -- running one chunk (in this process or on a Dask worker) ------------------------------

_PACKAGES: dict = {}


def _package(path: str):
    """The generated package at ``path``, imported once per process."""
    if path not in _PACKAGES:
        from .pipeline import import_package

        if not (Path(path) / "__init__.py").exists():
            raise FileNotFoundError(f"{path}: no generated package here (workers need the "
                                    "output folder at the same path: a shared filesystem)")
        _PACKAGES[path] = import_package(path)
    return _PACKAGES[path]


def run_chunk(package_path: str, study: dict, chunk: Chunk, threads: int | None = None):
    """The table of one chunk (a pandas DataFrame), its trajectories dropped."""
    import pandas as pd

    package = _package(package_path)
    obstacles = study["obstacles"]
    settings = chunk.settings
    noise = None
    intervals = round((settings["t_final"] - study["t0"]) / settings["epsilon"])
    if study["noise"] > 0:
        noise = np.stack([np.random.default_rng([study["seed"], int(run)]).standard_normal(
            (intervals, len(package.STATES))) for run in chunk.runs]) * study["noise"]
    batch = package.simulate_batch(
        chunk.states, t_final=settings["t_final"], mode=study["mode"], params=chunk.params,
        gamma=settings["gamma"], epsilon=settings["epsilon"], substeps=settings["substeps"],
        threads=threads, limits=study["limits"], failures="keep",
        plant_params=study["plant"] or None, noise=noise, controls=False,
        # the clearance needs every RK4 step; the rest needs only the sampling instants
        keep="all" if obstacles is not None else "samples")
    table = pd.DataFrame({name: np.full(len(chunk.states), value)
                          for name, value in chunk.inputs.items()})
    for k, state in enumerate(package.STATES):
        table[f"x0_{state}"] = chunk.states[:, k]
    table["seed"] = np.full(len(chunk.states), study["seed"], dtype=np.int64)
    table["run"] = chunk.runs.astype(np.int64)  # its noise comes from (seed, run)
    for name, values in metrics(package, batch, chunk, settings, obstacles).items():
        table[name] = values
    return table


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
        target = package.target(t, chunk.params) if t.ndim == 1 else \
            package.target(np.nan_to_num(times.reshape(-1)), chunk.params).reshape(x.shape)
        difference = x - target
        for name in package.ANGLES:
            k = package.STATES.index(name)
            difference[..., k] = np.angle(np.exp(1j * difference[..., k]))
        distance = np.sqrt(np.einsum("bni,bni->bn", difference, difference))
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
        distances[finite] = np.min(obstacles.distances(
            position[finite], times.reshape(-1)[finite] if obstacles.moving else 0.0,
            chunk.params), axis=1)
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


# -- engines and outputs ------------------------------------------------------------------

class LocalEngine:
    """Chunks one after the other in this process, each on all cores (the default)."""

    name = "local"

    def run(self, package_path: str, spec: dict, chunks: list[Chunk]):
        for chunk in chunks:
            yield chunk, run_chunk(package_path, spec, chunk)

    def close(self) -> None:
        pass


class DaskEngine:
    """Chunks as Dask tasks: ``tcp://host:port`` of a running scheduler, or ``local:N`` for a
    LocalCluster of N single-threaded worker processes on this machine. Workers import the
    generated package from its path (a shared filesystem, or this machine)."""

    def __init__(self, address: str) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - dask is a dependency
            raise UsageError("Dask is not installed (pip install 'dask[distributed]')",
                             field="--scheduler") from None
        from .budget import seconds_from_environment

        seconds = seconds_from_environment("GRADFLOW_CONNECT_SECONDS", CONNECT_SECONDS)
        self.cluster = None
        self.name = address
        try:
            if address.startswith("local:"):
                workers = address[len("local:"):]
                if not workers.isdigit() or not 1 <= int(workers) <= 256:
                    raise UsageError(f"expected local:N with N from 1 to 256, got {address!r}",
                                     field="--scheduler")
                self.cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1,
                                            processes=True, dashboard_address=None)
                self.client = Client(self.cluster, timeout=seconds)
            else:
                self.client = Client(address, timeout=seconds)
        except UsageError:
            raise
        except (OSError, TimeoutError, ValueError) as error:
            raise UsageError(f"cannot reach the scheduler {address!r} within {seconds:g} s: "
                             f"{error}", field="--scheduler") from None

    def run(self, package_path: str, spec: dict, chunks: list[Chunk]):
        from distributed import as_completed

        futures = {self.client.submit(run_chunk, package_path, spec, chunk, 1,
                                      key=f"gradflow-chunk-{chunk.key}", pure=False): chunk
                   for chunk in chunks}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def engine(scheduler: str | None):
    return LocalEngine() if scheduler is None else DaskEngine(scheduler)


def worker_spec(study: Study) -> dict:
    """What a worker needs besides the package and the chunk (picklable)."""
    from dataclasses import replace

    obstacles = study.model.obstacles
    return {"mode": study.mode, "noise": study.noise, "seed": study.seed,
            "plant": study.plant, "limits": study.limits, "t0": study.model.t0,
            # a fresh copy: no cached CasADi function travels to the workers
            "obstacles": None if obstacles is None else replace(obstacles)}


def prepare_outdir(study: Study, outdir: Path) -> None:
    """Create OUTDIR (or check that it holds this study): study.json names the study."""
    identity = study.identity()
    record = outdir / "study.json"
    if record.exists():
        try:
            stored = json.loads(record.read_text())
        except (OSError, ValueError):
            raise UsageError(f"{record} is unreadable; move {outdir} away", field="-o") from None
        different = [key for key in identity if stored.get(key) != identity[key]]
        if different:
            raise UsageError(f"{outdir} holds chunks of another study (its {', '.join(different)} "
                             "differ); choose another -o or remove it", field="-o")
        return
    if outdir.exists() and any(outdir.iterdir()):
        raise UsageError(f"{outdir} exists and is not a study's folder; choose another -o",
                         field="-o")
    try:
        (outdir / "chunks").mkdir(parents=True, exist_ok=True)
        record.write_text(json.dumps(identity, indent=1) + "\n")
    except OSError as error:
        raise UsageError(f"cannot write into {outdir}: {error.strerror}", field="-o") from None


def execute(study: Study, package_path: str, outdir: Path, *, scheduler: str | None = None,
            progress: bool = True, engine_object=None):
    """Run every chunk not on disk yet; returns (table of every run, chunks computed now).

    Finished chunks are written as they arrive, so a KeyboardInterrupt loses only the chunks
    in flight; the same call resumes."""
    import pandas as pd
    from tqdm import tqdm

    chunks = study.chunks
    folder = outdir / "chunks"
    todo = [chunk for chunk in chunks if not (folder / f"{chunk.key}.parquet").exists()]
    runner = engine_object or engine(scheduler)
    done_runs = sum(len(c.states) for c in chunks) - sum(len(c.states) for c in todo)
    bar = tqdm(total=study.runs, initial=done_runs, unit="run", disable=not progress,
               desc=f"sweep {study.model.name} ({runner.name})", smoothing=0.1)
    computed = {}
    try:
        for chunk, table in runner.run(package_path, worker_spec(study), todo):
            scratch = folder / f".{chunk.key}.tmp-{os.getpid()}"
            table.to_parquet(scratch, index=False)
            os.replace(scratch, folder / f"{chunk.key}.parquet")
            computed[chunk.key] = table
            bar.update(len(chunk.states))
    finally:
        bar.close()
        if engine_object is None:
            runner.close()
    # the chunks of earlier runs from their files, this run's from memory
    tables = [computed.get(chunk.key) if chunk.key in computed
              else pd.read_parquet(folder / f"{chunk.key}.parquet") for chunk in chunks]
    table = pd.concat(tables, ignore_index=True).sort_values("run", kind="stable")
    return table.reset_index(drop=True), len(todo)


def write_outputs(study: Study, table, outdir: Path) -> list[Path]:
    """sweep.parquet, sweep.csv, summary.md and one heatmap per pair of swept inputs."""
    written = [outdir / "sweep.parquet", outdir / "sweep.csv", outdir / "summary.md"]
    table.to_parquet(written[0], index=False)
    table.to_csv(written[1], index=False, float_format="%.17g")
    written[2].write_text(summary(study, table))
    names = list(study.grid)
    for first, second in itertools.combinations(names, 2):
        written.append(heatmap(table, first, second, outdir))
    if len(names) == 1:
        written.append(line_plot(table, names[0], outdir))
    return written


def success(table):
    """Whether each run ended ok within the tolerance of the target."""
    return (table["status"] == "ok") & (table["final_distance"] <= REACH_TOLERANCE)


def summary(study: Study, table) -> str:
    """The study in Markdown: inputs, counts by status, and per grid point the success rate
    and the medians of the metrics."""
    names = list(study.grid)
    lines = [f"# Sweep of {study.model.name}", "",
             f"{len(table):,} runs: {', '.join(f'{k} ({len(v)} values)' for k, v in study.grid.items())}"
             f" x {len(study.x0)} initial states; mode {study.mode}, seed {study.seed}"
             + (f", noise {study.noise:g}" if study.noise else "")
             + (f", plant {study.plant}" if study.plant else "") + ".", "",
             "| status | runs |", "|---|---|"]
    for status, count in table["status"].value_counts().items():
        lines.append(f"| {status} | {count} |")
    metrics_shown = ["final_distance", "time_to_tolerance", "min_clearance", "control_energy"]
    lines += ["", f"Per grid point: share of runs within {REACH_TOLERANCE} of the target, and medians.",
              "", "| " + " | ".join(names + ["reached"] + metrics_shown) + " |",
              "|" + "---|" * (len(names) + 1 + len(metrics_shown))]
    data = table.assign(reached=success(table))
    # no swept input (initial states only): the whole study is one grid point
    grouped = data.groupby(names, sort=True) if names else [((), data)]
    for key, group in grouped:
        key = key if isinstance(key, tuple) else (key,)
        cells = [f"{value:.4g}" for value in key] + [f"{group['reached'].mean():.0%}"]
        cells += [f"{group[name].median():.4g}" for name in metrics_shown]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def heatmap(table, first: str, second: str, outdir: Path) -> Path:
    """Success rate and median final distance over a pair of swept inputs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = table.assign(reached=success(table))
    rate = data.pivot_table(index=second, columns=first, values="reached", aggfunc="mean")
    distance = data.pivot_table(index=second, columns=first, values="final_distance",
                                aggfunc="median")
    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, values, title, cmap in ((axes[0], rate, "share reaching the target", "viridis"),
                                    (axes[1], distance, "median final distance", "magma")):
        if values.empty or not np.isfinite(values.to_numpy(dtype=float)).any():
            ax.text(0.5, 0.5, "no values (no target declared?)", ha="center",
                    transform=ax.transAxes)
            ax.set_title(title)
            continue
        image = ax.imshow(values.to_numpy(dtype=float), origin="lower", aspect="auto",
                          cmap=cmap)
        ax.set_xticks(range(len(values.columns)), [f"{v:.3g}" for v in values.columns],
                      rotation=45)
        ax.set_yticks(range(len(values.index)), [f"{v:.3g}" for v in values.index])
        ax.set_xlabel(first)
        ax.set_ylabel(second)
        ax.set_title(title)
        figure.colorbar(image, ax=ax)
    figure.tight_layout()
    path = outdir / f"heatmap_{first}_{second}.png"
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def line_plot(table, name: str, outdir: Path) -> Path:
    """Success rate and median final distance against the one swept input."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grouped = table.assign(reached=success(table)).groupby(name)
    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].plot(grouped["reached"].mean(), "o-")
    axes[0].set_ylabel("share reaching the target")
    axes[1].semilogy(grouped["final_distance"].median(), "o-")
    axes[1].set_ylabel("median final distance")
    for ax in axes:
        ax.set_xlabel(name)
        ax.grid(alpha=0.3)
    figure.tight_layout()
    path = outdir / f"sweep_{name}.png"
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path


def sweep(model_or_path, grid: Mapping[str, Sequence[float]], x0=None, *,
          scheduler: str | None = None, outdir=None, seed: int = 0, mode: str = "pi",
          noise: float = 0.0, plant: Mapping[str, float] | None = None, limits=None,
          chunk: int = CHUNK_RUNS, progress: bool = False, build=None):
    """Run a study and return its table (a pandas DataFrame, one row per run).

    ``model_or_path``: a model file or a :class:`~.model.Model`; ``grid``: swept name ->
    values (``epsilon``, ``gamma``, ``substeps``, ``t_final`` or a parameter); ``x0``: (N, n)
    initial states (default: the model's x0); ``scheduler``: None (local threads),
    ``"local:N"`` or ``"tcp://host:port"``; ``outdir``: keep the chunks (and resume) there
    and write sweep.parquet, sweep.csv, summary.md and the heatmaps (default: a temporary
    folder, nothing kept). The generated package goes to ``build`` (default: the cache of
    :func:`gradflow_codegen.compile`).
    """
    import tempfile

    from .model import Model, load_model
    from .pipeline import cached_outdir, generate_model

    model = model_or_path if isinstance(model_or_path, Model) else load_model(str(model_or_path))
    x0 = np.array([model.x0]) if x0 is None else x0
    study = plan(model, grid, x0, seed=seed, mode=mode, noise=noise, plant=plant,
                 limits=limits, chunk=chunk)
    package_path = str(generate_model(model, build or cached_outdir(model)).path)
    runner = engine(scheduler)  # an unreachable scheduler fails before anything is written
    try:
        if outdir is None:
            with tempfile.TemporaryDirectory() as scratch:
                prepare_outdir(study, Path(scratch))
                return execute(study, package_path, Path(scratch), progress=progress,
                               engine_object=runner)[0]
        outdir = Path(outdir)
        prepare_outdir(study, outdir)
        table, _ = execute(study, package_path, outdir, progress=progress,
                           engine_object=runner)
        write_outputs(study, table, outdir)
        return table
    finally:
        runner.close()
