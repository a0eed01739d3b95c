"""``gradflow-gen sweep MODEL.yaml --set NAME=VALUES ...``: a study over a grid of
settings times initial states, on local threads or Dask."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import UsageError, printable
from .common import add_robot_arguments, load, package_outdir, robot_options


def add_arguments(parser) -> None:
    parser.add_argument("model", help="the model file (YAML)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUES",
                        help="sweep epsilon, gamma, substeps, t_final or a parameter over "
                             "a:b:n (n values from a to b) or v1,v2,... (repeatable; "
                             "the grid is the full product)")
    parser.add_argument("--x0-box", action="append", default=[], dest="x0_box",
                        metavar="[STATE=]LO,HI",
                        help="draw initial states uniformly from this box (every state, "
                             "or one state per option)")
    parser.add_argument("--samples", type=int, default=100,
                        help="how many initial states --x0-box draws (default 100)")
    parser.add_argument("--x0-file", dest="x0_file", metavar="F.csv",
                        help="initial states from a CSV file whose header names the states")
    parser.add_argument("--seed", type=int, default=0,
                        help="seeds the initial states and the noise (default 0)")
    parser.add_argument("--mode", choices=("pi", "classical", "gradient"), default="pi",
                        help="which closed loop each run integrates (default: pi, the "
                             "sampled one)")
    parser.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                        help="Gaussian measurement noise on the sampled state (pi mode)")
    parser.add_argument("--plant-set", action="append", default=[], dest="plant_set",
                        metavar="PARAM=VALUE",
                        help="run the plant with this parameter value (the controller "
                             "keeps the model's): a model mismatch (pi mode)")
    add_robot_arguments(parser)
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="tcp://host:port of a Dask scheduler, or local:N for a "
                             "LocalCluster of N worker processes (default: local threads)")
    parser.add_argument("--chunk", type=int, default=1000,
                        help="initial states per chunk (one task; default 1000)")
    parser.add_argument("--yes", action="store_true",
                        help="run a grid of more than 10^8 runs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("-o", "--outdir", default=None,
                        help="the study's folder: its tables, figures and report (default: "
                             "sweeps/<name>)")
    parser.add_argument("--build", default=None,
                        help="the folder that gets BUILD/<name>/, the package the runs use "
                             "(default: the per-user cache, where compile_model looks)")


def run(args) -> int:
    """gradflow-gen sweep: a study over a grid of run-time inputs and initial states."""
    from ..budget import derivation_budget
    from ..codegen.pipeline import package_substeps
    from ..studies.engines import engine
    from ..studies.grid import OPTION_NAMES, box_states, file_states, parse_assignments, plan
    from ..studies.outputs import check_outdir, prepare_outdir
    from ..studies.sweep import execute

    from ..studies.sweep import require_studies

    require_studies("sweep")
    model = load(args.model)
    located = {"file": args.model}
    try:
        grid = parse_assignments(args.set, "--set")
        plant = {}
        for name, values in parse_assignments(args.plant_set, "--plant-set").items():
            if len(values) != 1:
                raise UsageError(f"give one value for {name}", field="--plant-set")
            plant[name] = values[0]
        if args.x0_file and args.x0_box:
            raise UsageError("give --x0-box or --x0-file, not both", field="--x0-file")
        if args.x0_file:
            x0 = file_states(model, args.x0_file)
        elif args.x0_box:
            x0 = box_states(model, args.x0_box, args.samples, args.seed)
        else:
            import numpy as np

            x0 = np.array([model.simulation.x0])
        robot = robot_options(args, model)
        with derivation_budget(model.file):
            substeps, derivation = package_substeps(model, package_outdir(model, args.build))
        study = plan(model, grid, x0, seed=args.seed, mode=args.mode, noise=args.noise,
                     plant=plant, limits=robot.pop("limits"), chunk=args.chunk,
                     allow_huge=args.yes, names=OPTION_NAMES, robot=robot, substeps=substeps)
        outdir = Path(args.outdir or f"sweeps/{model.name}")
        check_outdir(study, outdir)  # a foreign or damaged OUTDIR: before --build is written
        runner = engine(args.scheduler)  # before anything is written
    except UsageError as error:
        raise error.located(**located) from None
    try:
        package_path = str(_generated_in_build(model, args.build, derivation).path)
        prepare_outdir(study, outdir)
        start = time.perf_counter()
        try:
            _, computed = execute(study, package_path, outdir, progress=not args.quiet,
                                  engine_object=runner, collect=False)
        except KeyboardInterrupt:
            done = len(list((outdir / "chunks").glob("*.parquet")))
            print(f"gradflow-gen: interrupted; {done} of {len(study.chunks)} chunks are kept "
                  f"in {outdir}: run the same command again to resume", file=sys.stderr)
            return 130
    except UsageError as error:
        raise error.located(**located) from None
    finally:
        runner.close()
    written, totals = _outputs(study, outdir, args.quiet, located)
    _report(model, study, totals, computed, time.perf_counter() - start, runner.name, written)
    return 0


def _outputs(study, outdir: Path, quiet: bool, located: dict):
    """The table, summary and figures from the chunk files (said on stderr first, after the
    bar's 100 %: they take a while for big studies)."""
    from ..studies.outputs import write_outputs
    from ..studies.sweep import chunk_tables

    if not quiet:
        print(f"gradflow-gen: writing the table, summary and figures to "
              f"{printable(str(outdir))} ...", file=sys.stderr, flush=True)
    try:
        return write_outputs(study, outdir, chunk_tables(study, outdir))
    except UsageError as error:
        raise error.located(**located) from None


def _generated_in_build(model, build: str | None, derivation):
    """The package generated in --build (the generator names its folder -o: here it is
    --build's)."""
    from ..codegen.pipeline import generate_model

    try:
        return generate_model(model, package_outdir(model, build, create=True), derivation)
    except UsageError as error:
        if error.field != "-o":
            raise
        raise UsageError(error.message, file=error.file, field="--build",
                         line=error.line) from None


def _report(model, study, totals, computed: int, seconds: float, engine_name: str,
            written) -> None:
    print(f"{model.name}: {totals.runs:,} runs ({computed} chunks run now, "
          f"{len(study.chunks) - computed} reused) in {seconds:.2f} s on {engine_name}; "
          f"status {dict(totals.statuses.most_common())}")
    print(f"  reached the target: {totals.share:.1%} of the runs")
    print(f"  wrote {', '.join(str(path) for path in written)}")
