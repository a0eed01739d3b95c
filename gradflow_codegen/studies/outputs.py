"""A study's folder and what goes into it: the table (Parquet and CSV), the Markdown
summary, the figures and report.html (all of it on one self-contained page)."""

from __future__ import annotations

import contextlib
import itertools
import json
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..analysis.feasibility import REACH_TOLERANCE
from ..errors import UsageError
from ..scratch import replace_with, scratch_file
from .grid import Study


#: The largest study.json read (it holds a few hashes and the grid's values).
MAX_RECORD_BYTES = 4 * 2 ** 20
#: What the study writes into OUTDIR besides chunks/ (each replaced atomically, never written
#: through a link).
OUTPUT_FILES = ("sweep.parquet", "sweep.csv", "summary.md", "report.html")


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
    replace_with(target, data)


#: The metrics whose medians per grid point the summary shows.
SHOWN_METRICS = ("final_distance", "time_to_tolerance", "min_clearance", "control_energy")


def shown_metrics(study: Study) -> list[str]:
    """The summary's and the report's metric columns: the clearance only where the model
    has obstacles (elsewhere it is NaN in every row)."""
    return [name for name in SHOWN_METRICS
            if name != "min_clearance" or study.model.objective.obstacles is not None]


@dataclass
class Totals:
    """What the outputs learn while they stream: runs by status, runs that reached the
    target, and one row per grid point (its inputs, runs, share reached, medians)."""

    statuses: Counter = field(default_factory=Counter)
    runs: int = 0
    reached: int = 0
    points: list = field(default_factory=list)

    @property
    def share(self) -> float:
        return self.reached / self.runs if self.runs else float("nan")


def write_outputs(study: Study, outdir: Path, tables) -> tuple[list[Path], Totals]:
    """sweep.parquet, sweep.csv, summary.md and the figures, from ``tables`` (DataFrames in
    run order, e.g. :func:`.sweep.chunk_tables`): streamed, so that memory holds one grid
    point's rows at a time whatever the study's size."""
    import pandas as pd

    names, per_point = list(study.grid), len(study.x0)
    parquet, csv = outdir / OUTPUT_FILES[0], outdir / OUTPUT_FILES[1]
    totals, pending = Totals(), None
    with _StreamedFile(parquet) as parquet_file, _StreamedFile(csv) as csv_file:
        writer = None
        try:
            for table in tables:
                if writer is None:
                    writer = _parquet_writer(parquet_file, table)
                writer.write_table(_arrow(table, writer.schema))
                table.to_csv(csv_file, index=False, header=csv_file.tell() == 0,
                             float_format="%.17g")
                for point, rows in table.groupby(table["run"] // per_point, sort=True):
                    if pending is not None and pending[0] != point:
                        _close_point(totals, names, pending[1])
                        pending = None
                    pending = (point, rows if pending is None
                               else pd.concat([pending[1], rows]))
            if pending is not None:
                _close_point(totals, names, pending[1])
        except BaseException:
            if writer is not None:  # closed now, quietly: not by its finalizer at exit,
                with contextlib.suppress(Exception):  # after the one-line error
                    writer.close()
            raise
        if writer is not None:
            writer.close()
    points = pd.DataFrame(totals.points)
    text, report = outdir / OUTPUT_FILES[2], outdir / OUTPUT_FILES[3]
    _replace(text, summary(study, totals, points).encode())
    figures = []
    for first, second in itertools.combinations(names, 2):
        figures.append(heatmap(points, first, second, outdir, exact=len(names) == 2))
    if len(names) == 1:
        figures.append(line_plot(points, names[0], outdir))
    _replace(report, report_html(study, totals, points, figures).encode())
    return [parquet, csv, text, *figures, report], totals


def _close_point(totals: Totals, names: list[str], rows) -> None:
    reached = success(rows)
    totals.statuses.update(rows["status"].tolist())
    totals.runs += len(rows)
    totals.reached += int(reached.sum())
    totals.points.append({**{name: rows[name].iloc[0] for name in names}, "runs": len(rows),
                          "reached": float(reached.mean()),
                          **{name: float(rows[name].median()) for name in SHOWN_METRICS}})


class _StreamedFile:
    """A file written in pieces into a private temporary beside it and renamed over the
    target when complete (never written through a link; removed on failure)."""

    def __init__(self, target: Path):
        self.target = target

    def __enter__(self):
        self.scratch = scratch_file(self.target)
        descriptor = os.open(self.scratch, os.O_RDWR | os.O_NOFOLLOW)
        self.file = os.fdopen(descriptor, "w+b" if self.target.suffix == ".parquet" else "w+",
                              newline="" if self.target.suffix != ".parquet" else None)
        return self.file

    def __exit__(self, kind, value, traceback):
        self.file.close()
        if kind is None:
            os.replace(self.scratch, self.target)
        else:
            self.scratch.unlink(missing_ok=True)
        return False


def _parquet_writer(file, table):
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pq.ParquetWriter(file, pa.Table.from_pandas(table, preserve_index=False).schema)


def _arrow(table, schema):
    import pyarrow as pa

    return pa.Table.from_pandas(table, schema=schema, preserve_index=False)


def success(table):
    """Whether each run ended ok within the tolerance of the target."""
    return (table["status"] == "ok") & (table["final_distance"] <= REACH_TOLERANCE)


def summary(study: Study, totals: Totals, points) -> str:
    """The study in Markdown: inputs, counts by status, and per grid point the success rate
    and the medians of the metrics."""
    names = list(study.grid)
    lines = [f"# Sweep of {study.model.name}", "",
             f"{totals.runs:,} runs: {', '.join(f'{k} ({len(v)} values)' for k, v in study.grid.items())}"
             f" x {len(study.x0)} initial states; mode {study.mode}, seed {study.seed}"
             + (f", noise {study.noise:g}" if study.noise else "")
             + (f", plant {study.plant}" if study.plant else "") + ".", "",
             "| status | runs |", "|---|---|"]
    for status, count in totals.statuses.most_common():
        lines.append(f"| {status} | {count} |")
    lines += ["", f"Per grid point: share of runs within {REACH_TOLERANCE} of the target, and medians.",
              "", "| " + " | ".join(names + ["reached"] + shown_metrics(study)) + " |",
              "|" + "---|" * (len(names) + 1 + len(shown_metrics(study)))]
    for _, point in points.iterrows():
        cells = [f"{point[name]:.4g}" for name in names] + [f"{point['reached']:.0%}"]
        cells += [f"{point[name]:.4g}" for name in shown_metrics(study)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def heatmap(points, first: str, second: str, outdir: Path, exact: bool = True) -> Path:
    """The heatmap figure (:func:`heatmap_figure`) saved as OUTDIR/heatmap_<first>_<second>.png."""
    import matplotlib.pyplot as plt

    figure = heatmap_figure(points, first, second, exact)
    path = outdir / f"heatmap_{first}_{second}.png"
    _save(figure, path)
    plt.close(figure)
    return path


def heatmap_figure(points, first: str, second: str, exact: bool = True):
    """Share reaching the target (a fixed 0-1 scale), median final distance and median
    control energy (log scales) over a pair of swept inputs, each cell annotated with its
    value. With more than
    two swept inputs a cell pools the grid points that share its pair: their mean share
    and the median of their medians (said in the title)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm, Normalize

    rate = points.pivot_table(index=second, columns=first, values="reached", aggfunc="mean")
    distance, energy = (points.pivot_table(index=second, columns=first, values=name,
                                           aggfunc="median")
                        for name in ("final_distance", "control_energy"))
    pooled = "" if exact else "\n(median of the grid points' medians)"
    figure, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    panels = ((axes[0], rate, "share reaching the target", "viridis", "{:.0%}"),
              (axes[1], distance, "median final distance" + pooled, "magma", "{:.2g}"),
              (axes[2], energy, "median control energy" + pooled, "cividis", "{:.3g}"))
    labelled = []
    for ax, values, title, cmap, text in panels:
        array = values.to_numpy(dtype=float)
        finite = array[np.isfinite(array)]
        ax.set_title(title, fontsize=10)
        if values.empty or not finite.size:
            ax.text(0.5, 0.5, "no values (no target declared?)", ha="center",
                    transform=ax.transAxes)
            continue
        if ax is axes[0]:
            norm = Normalize(vmin=0.0, vmax=1.0)
        else:
            positive = finite[finite > 0]
            low = positive.min() if positive.size else 1e-16
            high = positive.max() if positive.size else 1.0
            norm = LogNorm(vmin=low, vmax=high if high > low else low * 10)
            array = np.where(array > 0, array, low)
        image = ax.imshow(array, origin="lower", aspect="auto", cmap=cmap, norm=norm)
        ax.set_xticks(range(len(values.columns)), [f"{v:.3g}" for v in values.columns],
                      rotation=45)
        ax.set_yticks(range(len(values.index)), [f"{v:.3g}" for v in values.index])
        ax.set_xlabel(first)
        ax.set_ylabel(second)
        figure.colorbar(image, ax=ax)
        labelled.append((ax, values.to_numpy(dtype=float), array, norm, text))
    figure.tight_layout()
    for ax, values, shown, norm, text in labelled:  # sized to the cells the layout gave
        _cell_labels(ax, values, shown, norm, text)
    return figure


#: Cell labels of a heatmap: their largest font size, and the smallest still drawn (a map of
#: cells too small for it shows colours only and says so).
LABEL_POINTS, SMALLEST_LABEL_POINTS = 9.0, 5.0


def _cell_labels(ax, values, shown, norm, text: str) -> None:
    """Each finite cell's value at the largest font size (up to LABEL_POINTS) at which the
    longest label fits its cell's width and height, none overlapping its neighbours."""
    labels = {cell: text.format(value) for cell, value in np.ndenumerate(values)
              if np.isfinite(value)}
    if not labels:
        return
    from matplotlib.font_manager import FontProperties

    renderer = ax.figure.canvas.get_renderer()
    box = ax.get_window_extent(renderer)
    width, height = box.width / values.shape[1], box.height / values.shape[0]  # pixels
    font = FontProperties(size=LABEL_POINTS)
    widest = max(renderer.get_text_width_height_descent(label, font, ismath=False)[0]
                 for label in labels.values())
    tallest = renderer.get_text_width_height_descent("0%", font, ismath=False)[1]
    # 0.85 of a cell's width keeps a gap between neighbours; 0.7 of its height
    size = LABEL_POINTS * min(1.0, 0.85 * width / widest, 0.7 * height / tallest)
    if size < SMALLEST_LABEL_POINTS:
        ax.set_title(ax.get_title() + " (cells too small to label)", fontsize=10)
        return
    for (row, column), label in labels.items():
        ax.text(column, row, label, ha="center", va="center", fontsize=size,
                color="black" if norm(shown[row, column]) > 0.6 else "white")


def line_plot(points, name: str, outdir: Path) -> Path:
    """Share reaching the target and median final distance against the one swept input."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = points.sort_values(name)
    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].plot(points[name], points["reached"], "o-")
    axes[0].set_ylim(-0.05, 1.05)
    axes[0].set_ylabel("share reaching the target")
    axes[1].semilogy(points[name], points["final_distance"], "o-")
    axes[1].set_ylabel("median final distance")
    for ax in axes:
        ax.set_xlabel(name)
        ax.grid(alpha=0.3)
    figure.tight_layout()
    path = outdir / f"sweep_{name}.png"
    _save(figure, path)
    plt.close(figure)
    return path


#: Values of a swept input the report lists before it says how many more there are.
SHOWN_VALUES = 12


def study_settings(study: Study) -> list[tuple[str, str]]:
    """(setting, value) of everything that shaped the study's runs, as the report lists it."""
    def values(items) -> str:
        shown = ", ".join(f"{value:.6g}" for value in list(items)[:SHOWN_VALUES])
        more = len(items) - SHOWN_VALUES
        return shown + (f", ... ({len(items)} values)" if more > 0 else "")

    rows = [("model", f"{study.model.name} ({study.model.file}, hash "
                      f"{study.model.hash[:16]})")]
    rows += [(f"swept: {name}", values(grid)) for name, grid in study.grid.items()]
    rows += [("initial states", f"{len(study.x0):,}"), ("mode", study.mode),
             ("seed", str(study.seed)), ("measurement noise", f"{study.noise:g}"),
             ("RK4 steps per interval", str(study.substeps)),
             ("runs per chunk", f"{study.chunk:,}")]
    rows += [(f"plant: {name}", f"{value:g}") for name, value in study.plant.items()]
    rows += [("limits", "the model's" if study.limits is None else str(study.limits))]
    rows += [(name.replace("_", " "), str(value)) for name, value in study.robot.items()]
    return rows


def report_html(study: Study, totals: Totals, points, figures) -> str:
    """One self-contained page: the counts, the table per grid point and the figures
    embedded (a file to mail or open anywhere: no other file, no network)."""
    import base64
    import html

    names = list(study.grid)
    title = html.escape(f"Sweep of {study.model.name}")
    head = (f"<p>{totals.runs:,} runs: " + html.escape(", ".join(
        f"{k} ({len(v)} values)" for k, v in study.grid.items()))
        + f" x {len(study.x0)} initial states; mode {html.escape(study.mode)}, seed "
        f"{study.seed}; {totals.share:.1%} reached the target (within {REACH_TOLERANCE}).</p>")
    statuses = "".join(f"<tr><td>{html.escape(str(status))}</td><td>{count}</td></tr>"
                       for status, count in totals.statuses.most_common())
    settings = "".join(f"<tr><th>{html.escape(name)}</th><td class=\"setting\">"
                       f"{html.escape(value)}</td></tr>" for name, value in study_settings(study))
    columns = names + ["reached"] + shown_metrics(study)
    rows = "".join("<tr>" + "".join(
        f"<td>{point[name]:.0%}</td>" if name == "reached" else f"<td>{point[name]:.4g}</td>"
        for name in columns) + "</tr>" for _, point in points.iterrows())
    images = "".join(
        f'<figure><img alt="{html.escape(path.stem)}" src="data:image/png;base64,'
        f'{base64.b64encode(path.read_bytes()).decode()}"><figcaption>'
        f"{html.escape(path.name)}</figcaption></figure>" for path in figures)
    style = ("body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
             "padding:.25em .6em;text-align:right}td.setting{text-align:left}"
             "img{max-width:100%}")
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{title}</title><link rel=\"icon\" href=\"data:,\"><style>{style}</style>"
            f"</head><body><h1>{title}</h1>{head}<h2>Settings</h2><table>{settings}</table>"
            "<h2>Runs by status</h2><table><tr><th>status"
            f"</th><th>runs</th></tr>{statuses}</table><h2>Per grid point (medians)</h2><table>"
            "<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in columns) + f"</tr>{rows}"
            f"</table><h2>Figures</h2>{images}</body></html>\n")


def _save(figure, path: Path) -> None:
    """A PNG written beside its name and renamed over it (never through a link)."""
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, dpi=100, format="png")
    _replace(path, buffer.getvalue())
