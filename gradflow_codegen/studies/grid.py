"""A study's inputs: the grid of run-time settings (``--set`` values), the initial states
(a box or a CSV file) and the plan of chunks, each keyed by the hash of what its numbers
depend on."""

from __future__ import annotations

import csv
import functools
import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..runtime.constants import MAX_STEPS, MAX_SUBSTEPS, MIN_EPSILON, MODES
from ..runtime.simulation import interval_count, kept_rows

#: Run-time settings a study may sweep besides the model's parameters.
SETTINGS = ("epsilon", "gamma", "substeps", "t_final")


#: Most values one ``--set`` may give, and most runs without ``--yes``.
MAX_VALUES = 10 ** 6


MAX_RUNS = 10 ** 8
#: How many standard deviations of noise must stay finite (a larger noise level overflows).
MAX_NOISE_SIGMAS = 1e3
#: The largest --x0-file read, in bytes.
MAX_X0_FILE_BYTES = 256 * 2 ** 20


#: Default initial states per chunk; a chunk is also capped by the memory its trajectories
#: take while their metrics are computed.
CHUNK_RUNS = 1000


CHUNK_BYTES = 256 * 2 ** 20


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
        # low (1 - f) + high f: finite wherever low and high are (high - low may overflow)
        shares = np.linspace(0.0, 1.0, int(count))
        return tuple(float(low * (1 - f) + high * f) for f in shares)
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


def check_seed(seed, field: str) -> None:
    """A seed is a whole number from 0 to 2^64 - 1."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 64:
        raise UsageError(f"expected a seed from 0 to 2^64 - 1, got {seed!r}", field=field)


def box_states(model, box: Sequence[str], samples: int, seed: int) -> np.ndarray:
    """``samples`` initial states drawn uniformly (seeded) from a box: ``LO,HI`` for every
    state, or ``NAME=LO,HI`` per state (the others stay at the model's x0)."""
    check_seed(seed, "--seed")
    if samples < 1 or samples > MAX_VALUES:
        raise UsageError(f"expected 1 to {MAX_VALUES:,} samples, got {samples}",
                         field="--samples")
    low, high = (np.array(model.simulation.x0, dtype=float) for _ in range(2))
    for item in box:
        name, equals, bounds = item.rpartition("=")
        indices = range(model.n) if not equals else [_state(model, name, "--x0-box")]
        values = parse_values(bounds, "--x0-box")
        if len(values) != 2 or not values[0] <= values[1]:
            raise UsageError(f"expected LO,HI with LO <= HI, got {bounds!r}", field="--x0-box")
        for index in indices:
            low[index], high[index] = values
    with np.errstate(over="ignore", invalid="ignore"):
        width = high - low
    if not np.all(np.isfinite(width)):
        raise UsageError("the box is wider than a double can hold", field="--x0-box")
    return np.random.default_rng([seed, 0]).uniform(low, high, (samples, model.n))


def _state(model, name: str, option: str) -> int:
    if name not in model.plant.states:
        raise UsageError(f"unknown state {name!r}; the states are {list(model.plant.states)}",
                         field=option)
    return model.plant.states.index(name)


def file_states(model, path: str) -> np.ndarray:
    """Initial states from a CSV file with a header naming the states (any order)."""
    import pandas as pd

    if not Path(path).exists():
        raise UsageError(f"cannot read {path}: no such file", field="--x0-file")
    if not Path(path).is_file():  # a FIFO or a device would block or never end
        raise UsageError(f"{path} is not a regular file", field="--x0-file")
    if Path(path).stat().st_size > MAX_X0_FILE_BYTES:
        raise UsageError(f"{path} is larger than {MAX_X0_FILE_BYTES:,} bytes",
                         field="--x0-file")
    try:
        table = pd.read_csv(path)
        with open(path, newline="", encoding="utf-8", errors="replace") as handle:
            header = next(csv.reader(handle), [])
    except (OSError, ValueError, csv.Error) as error:
        raise UsageError(f"cannot read {path}: {error}", field="--x0-file") from None
    repeated = sorted({str(name) for name in header if header.count(name) > 1})
    if repeated:
        raise UsageError(f"{path} names the column(s) {repeated} more than once",
                         field="--x0-file")
    missing = [name for name in model.plant.states if name not in table.columns]
    if missing:
        raise UsageError(f"{path} has no column for {missing} (its header must name the "
                         f"states {list(model.plant.states)})", field="--x0-file")
    try:
        states = table[list(model.plant.states)].to_numpy(dtype=float)
    except (TypeError, ValueError, OverflowError):  # (an integer of 400 digits)
        raise UsageError(f"{path} holds values that are not numbers", field="--x0-file") \
            from None
    if not len(states) or not np.all(np.isfinite(states)):
        raise UsageError(f"{path} needs at least one row of finite numbers", field="--x0-file")
    return states


@dataclass(frozen=True)
class Chunk:
    """One grid point and a slice of the initial states: one simulate_batch call."""

    settings: dict          # epsilon, gamma, substeps, t_final (resolved numbers)
    params: dict            # the controller's parameters at this grid point
    inputs: dict            # the swept inputs' values (the table's first columns)
    first: int              # index of the first initial state
    states: np.ndarray      # (B, n)
    runs: range             # (B,) global run indices (the noise seeds), kept lazy
    key: str = ""


@dataclass(frozen=True)
class Study:
    """A validated study of one model (see :func:`plan`)."""

    model: object
    grid: dict
    x0: np.ndarray
    substeps: int  # what the package runs where the grid does not set them
    seed: int = 0
    mode: str = "pi"
    noise: float = 0.0
    plant: dict = field(default_factory=dict)
    limits: dict | None = None
    chunk: int = CHUNK_RUNS
    robot: dict = field(default_factory=dict)  # rate_limits, hold, smooth, sampling (given ones)

    @property
    def runs(self) -> int:
        return math.prod(len(values) for values in self.grid.values()) * len(self.x0)

    def identity(self) -> dict:
        """What makes two studies the same (``OUTDIR/study.json``)."""
        return {"model": self.model.hash, "grid": {k: list(v) for k, v in self.grid.items()},
                "x0": hashlib.sha256(np.ascontiguousarray(self.x0).tobytes()).hexdigest(),
                "seed": self.seed, "mode": self.mode, "noise": self.noise,
                "plant": self.plant, "limits": self.limits, **self.robot}

    @functools.cached_property
    def chunks(self) -> ChunkPlan:
        """The study's chunks in run order, planned as they are asked for (a grid of 10^8
        points is not planned whole before its first chunk runs); ``len`` is counted."""
        return ChunkPlan(self)

    def _point(self, point: tuple) -> tuple[dict, dict, dict, int]:
        """A grid point's (settings, params, inputs) and its chunk size: at most ``chunk``
        initial states, and at most CHUNK_BYTES of the trajectories a chunk keeps while its
        metrics are computed (see run_chunk)."""
        model = self.model
        inputs = dict(zip(self.grid, point))
        settings = {"epsilon": model.controller.epsilon, "gamma": model.controller.gamma,
                    "substeps": model.simulation.substeps,
                    "t_final": model.simulation.t_final,
                    **{k: v for k, v in inputs.items() if k in SETTINGS}}
        if settings["substeps"] is not None:  # None: the package's own choice
            settings["substeps"] = int(settings["substeps"])
        params = {**dict(model.plant.parameters),
                  **{k: v for k, v in inputs.items() if k not in SETTINGS}}
        intervals = interval_count(model.simulation.t0, settings["t_final"], settings["epsilon"])
        rows = kept_rows(intervals, settings["substeps"] or self.substeps,
                         "all" if model.objective.obstacles is not None else "samples")
        per_state = 8 * (model.n + model.m + 1)
        size = max(1, min(self.chunk, CHUNK_BYTES // max(per_state * rows, 1)))
        return settings, params, inputs, size

    def _key(self, chunk: Chunk, base: dict) -> str:
        text = json.dumps({**base, "settings": chunk.settings, "params": chunk.params,
                           "inputs": chunk.inputs, "first": chunk.first}, sort_keys=True)
        digest = hashlib.sha256(text.encode())
        digest.update(np.ascontiguousarray(chunk.states).tobytes())
        return digest.hexdigest()[:32]


class ChunkPlan:
    """A study's chunks, made as they are iterated (each key hashes its states): one grid
    point and up to ``size`` initial states each, in run order. ``len`` counts them from the
    chunk sizes of the settings axes alone (a parameter does not change a chunk's size)."""

    def __init__(self, study: Study):
        self.study = study

    def __iter__(self):
        study = self.study
        base = {**study.identity(), "grid": None, "x0": None}  # once: it holds the grid
        count = len(study.x0)
        for point_index, point in enumerate(itertools.product(*study.grid.values())):
            settings, params, inputs, size = study._point(point)
            for first in range(0, count, size):
                states = study.x0[first:first + size]
                start = point_index * count + first
                chunk = Chunk(settings, params, inputs, first, states,
                              range(start, start + len(states)))
                yield Chunk(**{**chunk.__dict__, "key": study._key(chunk, base)})

    @functools.cached_property
    def _length(self) -> int:
        study = self.study
        names = list(study.grid)
        setting_axes = [name for name in names if name in SETTINGS]
        others = math.prod(len(study.grid[name]) for name in names if name not in SETTINGS)
        total = 0
        for values in itertools.product(*(study.grid[name] for name in setting_axes)):
            fixed = dict(zip(setting_axes, values))
            point = tuple(fixed.get(name, study.grid[name][0]) for name in names)
            size = study._point(point)[3]
            total += -(-len(study.x0) // size)
        return total * others

    def __len__(self) -> int:
        return self._length

    def __getitem__(self, index: int) -> Chunk:
        if not isinstance(index, int):
            raise TypeError("chunks are asked for one at a time")
        position = index + len(self) if index < 0 else index
        if not 0 <= position < len(self):
            raise IndexError(index)
        return next(itertools.islice(iter(self), position, None))


#: How plan()'s errors name its inputs: as the Python arguments of sweep() ...
PYTHON_NAMES = {"grid": "grid[{name!r}]", "grid size": "grid", "x0": "x0", "mode": "mode",
                "noise": "noise", "plant": "plant", "chunk": "chunk",
                "huge": "allow_huge=True", "pi": "mode='pi'", "seed": "seed"}
#: ... or as the command line's options.
OPTION_NAMES = {"grid": "--set {name}", "grid size": "--set", "x0": "--x0-box",
                "mode": "--mode", "noise": "--noise", "plant": "--plant-set",
                "chunk": "--chunk", "huge": "--yes", "pi": "--mode pi", "seed": "--seed"}


def plan(model, grid: Mapping[str, Sequence[float]], x0, *, seed: int = 0, mode: str = "pi",
         noise: float = 0.0, plant: Mapping[str, float] | None = None, limits=None,
         chunk: int = CHUNK_RUNS, allow_huge: bool = False,
         names: Mapping[str, str] = PYTHON_NAMES, robot: Mapping | None = None,
         substeps: int | None = None) -> Study:
    """Check a study's inputs against the model (UsageError naming the input as ``names``
    spells it: the Python arguments by default, the options from the command line).
    ``substeps``: what the model's package runs where the grid does not set them
    (:func:`~gradflow_codegen.codegen.pipeline.package_substeps`; None: derived here)."""
    if substeps is None:
        from ..derivation.derive import derive

        substeps = model.simulation.substeps or derive(model).substeps
    if mode not in MODES:
        raise UsageError(f"expected one of {list(MODES)}, got {mode!r}", field=names["mode"])
    parameters = dict(model.plant.parameters)
    checked = {name: _swept_values(model, name, values, names["grid"].format(name=name))
               for name, values in grid.items()}
    x0 = np.ascontiguousarray(x0, dtype=float)
    if x0.ndim != 2 or x0.shape[1] != model.n or not len(x0) or not np.all(np.isfinite(x0)):
        raise UsageError(f"initial states must be a non-empty (N, {model.n}) array of finite "
                         "numbers", field=names["x0"])
    if not (math.isfinite(noise * MAX_NOISE_SIGMAS) and noise >= 0):
        raise UsageError(f"expected a noise level >= 0, got {noise}", field=names["noise"])
    plant = dict(plant or {})
    for name, value in plant.items():
        if name not in parameters:
            raise UsageError(f"unknown parameter {name!r} (parameters: "
                             f"{', '.join(parameters) or 'none'})", field=names["plant"])
        if not math.isfinite(value):
            raise UsageError(f"expected a finite value for {name}", field=names["plant"])
    if (noise or plant) and mode != "pi":
        raise UsageError("measurement noise and plant mismatch act on the sampled controller: "
                         f"use {names['pi']}", field=names["noise"] if noise else names["plant"])
    if not (isinstance(chunk, int) and chunk >= 1):
        raise UsageError(f"expected a chunk size >= 1, got {chunk!r}", field=names["chunk"])
    check_seed(seed, names["seed"])
    _check_horizons(model, checked, names["grid"], substeps)
    robot = {key: value for key, value in (robot or {}).items() if value is not None}
    study = Study(model, checked, x0, substeps, int(seed), mode, float(noise), plant, limits,
                  chunk, robot)
    if study.runs > MAX_RUNS and not allow_huge:
        raise UsageError(f"the grid has {study.runs:,} runs, more than {MAX_RUNS:,}; give "
                         f"{names['huge']} to run it anyway", field=names["grid size"])
    return study


def _check_horizons(model, grid: dict, field: str, substeps: int) -> None:
    """Every grid point's run fits the runtime's limits and has at least one interval:
    refused here, before anything is generated or written, naming the swept input."""
    def extreme(name, pick, default):
        return pick(grid[name]) if name in grid else default

    def where(*names):
        swept = [name for name in names if name in grid]
        return field.format(name=swept[0]) if swept else "simulation"

    longest = extreme("t_final", max, model.simulation.t_final) - model.simulation.t0
    shortest = extreme("t_final", min, model.simulation.t_final) - model.simulation.t0
    finest, coarsest = extreme("epsilon", min, model.controller.epsilon), extreme("epsilon", max,
                                                                       model.controller.epsilon)
    substeps = extreme("substeps", max, substeps)
    if substeps > MAX_SUBSTEPS:
        raise UsageError(f"{substeps:g} substeps is more than {MAX_SUBSTEPS}",
                         field=where("substeps"))
    if finest < MIN_EPSILON:
        raise UsageError(f"epsilon must be at least {MIN_EPSILON:g}, got {finest:g}",
                         field=where("epsilon"))
    steps = longest / finest * substeps
    if not math.isfinite(steps) or steps > MAX_STEPS:
        raise UsageError(f"(t_final - t0) / epsilon x substeps = {steps:.3g} RK4 steps is "
                         f"more than {MAX_STEPS} per run", field=where("t_final", "epsilon",
                                                                      "substeps"))
    if interval_count(0.0, shortest, coarsest) < 1:
        raise UsageError(f"epsilon = {coarsest:g} is longer than the horizon t_final - t0 = "
                         f"{shortest:g}: a run would have no sampling interval",
                         field=where("epsilon", "t_final"))


def metric_columns(controls) -> list[str]:
    """The metric columns of a study's table, in order (:func:`.metrics.columns`)."""
    return (["final_distance", "final_potential", "time_to_tolerance", "min_clearance"]
            + [f"max_abs_u_{name}" for name in controls]
            + ["control_energy", "intervals", "status", "failure_time"])


def _table_columns(model) -> set[str]:
    """The columns a study's table has besides the swept inputs."""
    return {"seed", "run", *(f"x0_{state}" for state in model.plant.states),
            *metric_columns(model.plant.controls)}


def _swept_values(model, name: str, values, field: str) -> tuple[float, ...]:
    """One swept input's values, checked."""
    parameters = dict(model.plant.parameters)
    if name not in SETTINGS and name not in parameters:
        raise UsageError(f"unknown swept name {name!r}: sweep {', '.join(SETTINGS)} or a "
                         f"parameter ({', '.join(parameters) or 'the model has none'})",
                         field=field)
    if name in SETTINGS and name in parameters:
        raise UsageError(f"{name!r} names both the controller's {name} and a parameter of the "
                         "model, so a sweep cannot tell which to vary: rename the parameter "
                         "in the model file", field=field)
    if name in _table_columns(model):
        raise UsageError(f"a parameter named {name!r} would share its column with the study "
                         "table's own (seed, run, x0_<state> and the metrics): rename the "
                         "parameter in the model file", field=field)
    try:
        values = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise UsageError(f"expected numbers, got {values!r}", field=field) from None
    if not values or not all(math.isfinite(v) for v in values):
        raise UsageError("expected at least one finite value", field=field)
    if name in ("epsilon", "gamma") and min(values) <= 0:
        raise UsageError(f"{name} must be positive", field=field)
    if name == "substeps" and any(v != int(v) or v < 1 for v in values):
        raise UsageError("substeps must be whole numbers >= 1", field=field)
    if name == "t_final" and min(values) <= model.simulation.t0:
        raise UsageError(f"t_final must exceed t0 = {model.simulation.t0:g}", field=field)
    return values
