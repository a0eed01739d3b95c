"""A study's folder and what goes into it: the table (Parquet and CSV), the Markdown
summary and the figures."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np

from ..analysis.feasibility import REACH_TOLERANCE
from ..errors import UsageError
from .grid import Study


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
