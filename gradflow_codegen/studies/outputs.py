"""A study's folder and what goes into it: the table (Parquet and CSV), the Markdown
summary and the figures."""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path

import numpy as np

from ..analysis.feasibility import REACH_TOLERANCE
from ..errors import UsageError
from .grid import Study


#: The largest study.json read (it holds a few hashes and the grid's values).
MAX_RECORD_BYTES = 4 * 2 ** 20
#: What the study writes into OUTDIR besides chunks/ (each replaced atomically, never written
#: through a link).
OUTPUT_FILES = ("sweep.parquet", "sweep.csv", "summary.md")


def check_outdir(study: Study, outdir: Path) -> None:
    """Refuse, before anything is generated or written, an OUTDIR that is not this study's
    folder: a file, a link, another study, a damaged record, a missing or linked chunks/, or an
    output name that is a folder or a link. Every refusal names what is wrong (exit 2)."""
    def fail(message: str):
        return UsageError(message, field="-o")

    if outdir.is_symlink() or (outdir.exists() and not outdir.is_dir()):
        raise fail(f"{outdir} is not a folder (a file or a link); give a folder for the study")
    if not outdir.exists():
        return
    record = outdir / "study.json"
    if not record.exists():
        if any(outdir.iterdir()):
            raise fail(f"{outdir} exists and is not a study's folder; choose another -o")
        return
    stored = _read_record(record, fail)
    identity = study.identity()
    different = [key for key in identity if stored.get(key) != identity[key]]
    if different:
        raise fail(f"{outdir} holds chunks of another study (its {', '.join(different)} "
                   "differ); choose another -o or remove it")
    chunks = outdir / "chunks"
    if chunks.is_symlink() or not chunks.is_dir():
        raise fail(f"{chunks} is missing or not a folder (a link or a file): the study's "
                   "folder is damaged; remove it or choose another -o")
    names = OUTPUT_FILES + tuple(f"sweep_{name}.png" for name in study.grid) + tuple(
        f"heatmap_{a}_{b}.png" for a, b in itertools.combinations(study.grid, 2))
    for name in names:
        target = outdir / name
        if target.is_symlink() or (target.exists() and not target.is_file()):
            raise fail(f"{target} is a link or not a file; remove it (nothing is written "
                       "through a link)")


def _read_record(record: Path, fail) -> dict:
    """study.json as a dict, or the refusal that names it."""
    if record.is_symlink() or not record.is_file():
        raise fail(f"{record} is a link or not a file; remove it")
    try:
        with record.open("rb") as handle:
            text = handle.read(MAX_RECORD_BYTES + 1)
    except OSError as error:
        raise fail(f"{record} cannot be read: {error.strerror}") from None
    if len(text) > MAX_RECORD_BYTES:
        raise fail(f"{record} is larger than {MAX_RECORD_BYTES // 2 ** 20} MB: not a study "
                   "record")
    try:
        stored = json.loads(text)
    except (ValueError, RecursionError):
        raise fail(f"{record} is not a study record (not JSON, or nested too deeply); move "
                   "the folder away") from None
    if not isinstance(stored, dict):
        raise fail(f"{record} is not a study record (a JSON {type(stored).__name__}, not an "
                   "object); move the folder away")
    return stored


def prepare_outdir(study: Study, outdir: Path) -> None:
    """Create OUTDIR (or check that it holds this study): study.json names the study."""
    check_outdir(study, outdir)
    record = outdir / "study.json"
    if record.exists():
        return
    try:
        (outdir / "chunks").mkdir(parents=True, exist_ok=True)
        _replace(record, (json.dumps(study.identity(), indent=1) + "\n").encode())
    except OSError as error:
        raise UsageError(f"cannot write into {outdir}: {error.strerror}", field="-o") from None


def _replace(target: Path, data: bytes) -> None:
    """Write a file by renaming a complete temporary one over it (a link is replaced, not
    followed)."""
    scratch = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    scratch.write_bytes(data)
    os.replace(scratch, target)


def write_outputs(study: Study, table, outdir: Path) -> list[Path]:
    """sweep.parquet, sweep.csv, summary.md and one heatmap per pair of swept inputs."""
    written = [outdir / name for name in OUTPUT_FILES]
    _replace(written[0], table.to_parquet(index=False))
    _replace(written[1], table.to_csv(index=False, float_format="%.17g").encode())
    _replace(written[2], summary(study, table).encode())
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
    _save(figure, path)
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
    _save(figure, path)
    plt.close(figure)
    return path


def _save(figure, path: Path) -> None:
    """A PNG written beside its name and renamed over it (never through a link)."""
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, dpi=100, format="png")
    _replace(path, buffer.getvalue())
