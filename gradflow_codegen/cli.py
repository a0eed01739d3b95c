"""The command line. The only module that prints.

    gradflow-gen MODEL.yaml [-o OUTDIR]
    gradflow-gen simulate MODEL.yaml [--mode pi|classical|gradient|all] [--csv F] [--plot F.png]
    gradflow-gen check MODEL.yaml
    gradflow-gen report MODEL.yaml [-o FILE]
    gradflow-gen sweep MODEL.yaml --set NAME=VALUES ... [--scheduler ADDRESS] [-o OUTDIR]
    gradflow-gen schema                       # the model file's JSON Schema (draft 2020-12)

Exit status: 0 success; 2 bad model or usage (one line on stderr naming the file and the
field); 1 internal error.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from .errors import BudgetExceeded, CompileError, ModelError, UsageError, printable

COMMANDS = ("simulate", "check", "report", "sweep", "schema")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse would print the usage too)
        raise UsageError(f"{message} (see gradflow-gen --help)", file=self.prog)


def _parser(command: str | None) -> argparse.ArgumentParser:
    if command is None:
        parser = _Parser(prog="gradflow-gen", description=(
            "Generate a controller package from a model file. Other commands: "
            "gradflow-gen simulate|check|report|sweep MODEL.yaml, gradflow-gen schema "
            "(each has --help)."))
        parser.add_argument("model", help="the model file (YAML)")
        parser.add_argument("-o", "--outdir", default="build",
                            help="where OUTDIR/<name>/ goes (default: build)")
        return parser
    parser = _Parser(prog=f"gradflow-gen {command}")
    if command == "schema":
        return parser  # prints the model file's JSON Schema; no arguments
    parser.add_argument("model", help="the model file (YAML)")
    if command == "simulate":
        parser.add_argument("--mode", choices=("pi", "classical", "gradient", "all"),
                            default="pi")
        parser.add_argument("--csv", help="write the trajectories to this CSV file")
        parser.add_argument("--plot", help="write a figure to this PNG file")
        parser.add_argument("--t-final", type=float, dest="t_final")
        parser.add_argument("--epsilon", type=float)
        parser.add_argument("--gamma", type=float)
        parser.add_argument("--substeps", type=int)
        parser.add_argument("--limit", action="append", default=[], metavar="CONTROL=U",
                            help="bound |u_CONTROL| <= U by local time scaling (repeatable; "
                                 "adds to or overrides the model's controller.limits)")
        parser.add_argument("--no-limits", action="store_true",
                            help="ignore the model's controller.limits")
        parser.add_argument("--slow-down", type=float, dest="slow_down", metavar="C",
                            help="run the whole controller C times slower (gamma/C, C eps, "
                                 "C t_final): the same path, every control C times smaller")
        parser.add_argument("--animate", metavar="F.gif",
                            help="write an animation of the robot along its path")
        parser.add_argument("-o", "--outdir", default="build",
                            help="where the generated package is kept (default: build)")
    if command == "sweep":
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
        parser.add_argument("--mode", choices=("pi", "classical", "gradient"), default="pi")
        parser.add_argument("--noise", type=float, default=0.0, metavar="SIGMA",
                            help="Gaussian measurement noise on the sampled state (pi mode)")
        parser.add_argument("--plant-set", action="append", default=[], dest="plant_set",
                            metavar="PARAM=VALUE",
                            help="run the plant with this parameter value (the controller "
                                 "keeps the model's): a model mismatch (pi mode)")
        parser.add_argument("--limit", action="append", default=[], metavar="CONTROL=U")
        parser.add_argument("--no-limits", action="store_true")
        parser.add_argument("--scheduler", metavar="ADDRESS",
                            help="tcp://host:port of a Dask scheduler, or local:N for a "
                                 "LocalCluster of N worker processes (default: local threads)")
        parser.add_argument("--chunk", type=int, default=1000,
                            help="initial states per chunk (one task; default 1000)")
        parser.add_argument("--yes", action="store_true",
                            help="run a grid of more than 10^8 runs")
        parser.add_argument("--quiet", action="store_true", help="no progress bar")
        parser.add_argument("-o", "--outdir", default=None,
                            help="the study's folder (default: sweeps/<name>)")
        parser.add_argument("--build", default="build",
                            help="where the generated package is kept (default: build)")
    if command == "report":
        parser.add_argument("-o", "--output", help="write the Markdown here (default: stdout)")
    if command == "check":
        parser.add_argument("-o", "--outdir", default="build",
                            help="where the package for the nominal run is kept "
                                 "(default: build)")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and argv[0] in COMMANDS else None
    try:
        args = _parser(command).parse_args(argv[1:] if command else argv)
        if getattr(args, "outdir", None) == "":
            raise UsageError("-o needs a folder (give . for the current one)", field="-o")
        status = _run(command, args)
        sys.stdout.flush()  # inside the handlers: a closed pipe is reported here, not at exit
        return status
    except ModelError as error:
        print(f"gradflow-gen: {error.render()}", file=sys.stderr)
        return 2
    except BudgetExceeded as budget:
        print(f"gradflow-gen: {budget.error.render()}", file=sys.stderr)
        return 2
    except CompileError as error:  # generated code rejected: a bug, not the user's input
        print(f"gradflow-gen: {printable(str(error))}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("gradflow-gen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (| head): stop quietly, as cat does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except Exception as error:  # an internal error: say so plainly
        if os.environ.get("GRADFLOW_DEBUG"):
            raise
        print(f"gradflow-gen: internal error: {type(error).__name__}: {error} "
              "(set GRADFLOW_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


def _run(command: str | None, args) -> int:
    if command == "check":
        return _check(args)
    if command == "report":
        return _report(args)
    if command == "schema":
        from .schema import schema_text

        sys.stdout.write(schema_text())
        return 0
    if command == "simulate":
        return _simulate(args)
    if command == "sweep":
        return _sweep(args)
    return _generate(args)


#: Longest the command line lets the loading of one model file take, in seconds
#: ($GRADFLOW_LOAD_SECONDS overrides). Shipped models load in about a second; the limits of
#: the expression language keep hostile files far below this: it is a last safety net.
LOAD_SECONDS = 30.0


def _load(path: str):
    """load_model under a wall-clock budget (the CLI runs in the main thread: a timer signal)."""
    from .model import load_model

    seconds = float(os.environ.get("GRADFLOW_LOAD_SECONDS", LOAD_SECONDS))

    def expired(signum, frame):
        raise BudgetExceeded(ModelError(f"loading took longer than {seconds:g} s: the "
                                        "expressions are too costly to build", file=path))

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        return load_model(path)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _derivation(path: str):
    from .budget import derivation_budget
    from .derive import derive

    model = _load(path)
    with derivation_budget(model.file):
        return derive(model)


def _generated(model, outdir):
    """generate_model under the derivation budget, with the model's warnings on stderr."""
    from .budget import derivation_budget
    from .pipeline import generate_model

    for warning in model.warnings:
        print(f"gradflow-gen: warning: {warning}", file=sys.stderr)
    with derivation_budget(model.file):
        return generate_model(model, outdir)


def _check(args) -> int:
    from .budget import derivation_budget
    from .check import check_text
    from .pipeline import import_package

    derivation = _derivation(args.model)
    model = derivation.model
    with derivation_budget(model.file):
        text = check_text(derivation)
    print(text)
    package = import_package(_generated(model, args.outdir).path)
    print(f"feasibility along the nominal pi_eps run (eps = {model.epsilon:g}, "
          f"t_final = {model.t_final:g}):")
    from .feasibility import flat_potential_warning, jump_warning

    flat = flat_potential_warning(package, model)
    try:
        nominal = package.simulate(limits={})
    except package.SimulationError as error:
        print(f"  the run fails: {error}")
        print(flat or "", end="\n" if flat else "")
        return 0
    for line in _feasibility(package, model, nominal, limits={}):
        print(line)
    for warning in (flat, jump_warning(package, model, nominal)):
        if warning is not None:
            print(warning)
    if model.limits:
        limited = package.simulate()
        print(f"with the model's limits {dict(model.limits)}:")
        for line in _feasibility(package, model, limited, limits=dict(model.limits),
                                 unlimited=nominal):
            print(line)
    return 0


def _report(args) -> int:
    from .report import report_markdown

    from .budget import derivation_budget

    derivation = _derivation(args.model)
    with derivation_budget(derivation.model.file):
        text = report_markdown(derivation)
    if args.output:
        try:
            with open(args.output, "w", encoding="utf-8") as handle:
                handle.write(text)
        except OSError as error:
            raise UsageError(f"cannot write {args.output}: {error.strerror}",
                             file=args.model, field="-o") from None
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(text)
    return 0


def _generate(args) -> int:
    start = time.perf_counter()
    model = _load(args.model)
    result = _generated(model, args.outdir)
    _print_generated(model, result, time.perf_counter() - start)
    return 0


def _print_generated(model, result, seconds: float) -> None:
    import json

    from .basis import names_summary

    basis = json.loads((result.path / "model.json").read_text())["basis"]
    state = "unchanged, reused" if result.cached else "generated"
    print(f"{model.name}: {state} in {seconds:.2f} s -> {result.path}")
    print(f"  basis: {names_summary(basis)}")
    print(f"  files: {', '.join(result.files)}")
    print("  " + ("compiled C library" if result.compiled else "no compiled library: "
                  + (result.note or "CasADi serialized functions")))


def _simulate(args) -> int:
    from .pipeline import import_package

    start = time.perf_counter()
    model = _load(args.model)
    settings = _run_settings(args, model)  # checked before anything is written
    _check_simulate_outputs(args, model)
    package = import_package(_generated(model, args.outdir).path)
    trajectories, unlimited = _run_modes(package, args, settings)
    potentials = {mode: package.potential(tr.x, tr.t) for mode, tr in trajectories.items()}
    for mode, trajectory in trajectories.items():
        final = ", ".join(f"{s} = {v:.6g}" for s, v in zip(model.states, trajectory.x[-1]))
        print(f"{mode}: {len(trajectory.t)} points on [{trajectory.t[0]:g}, "
              f"{trajectory.t[-1]:g}]; final {final}; P = {potentials[mode][-1]:.6g}")
        for line in _feasibility(package, model, trajectory, settings["limits"],
                                 unlimited.get(mode), settings):
            print(line)
    _write_simulate_outputs(args, model, trajectories, potentials)
    if args.animate:
        from .animate import animate

        animate(model, next(iter(trajectories.values())), args.animate,
                position=_position(model))
        print(f"wrote {args.animate}")
    print(f"done in {time.perf_counter() - start:.2f} s")
    return 0


def _check_simulate_outputs(args, model) -> None:
    """The output paths and what --animate needs, checked before anything runs."""
    for option, suffixes in (("--csv", None), ("--plot", (".png",)), ("--animate", (".gif",))):
        value = getattr(args, option[2:])
        if value is not None:
            _check_output_path(args.model, option, value, suffixes)
    if args.animate and _position(model) is None:
        raise UsageError("--animate needs the position states: declare obstacles.coordinates "
                         "or plot: {position: [x, y]} in the model", file=args.model,
                         field="--animate")


def _run_modes(package, args, settings: dict) -> tuple[dict, dict]:
    """The runs of every asked mode, and the same without limits where limits apply."""
    modes = ("pi", "classical", "gradient") if args.mode == "all" else (args.mode,)
    trajectories, unlimited = {}, {}
    mode = modes[0]
    try:
        for mode in modes:
            trajectories[mode] = package.simulate(mode=mode, **settings)
            if settings["limits"]:
                unlimited[mode] = package.simulate(mode=mode, **{**settings, "limits": {}})
    except package.ArgumentError as error:  # a bad option value; other errors are bugs
        raise UsageError(str(error), file=args.model, field="simulate") from None
    except package.SimulationError as error:
        raise ModelError(f"simulation failed ({mode}): {error}", file=args.model,
                         field="simulation") from None
    return trajectories, unlimited


def _write_simulate_outputs(args, model, trajectories: dict, potentials: dict) -> None:
    """The figure (drawn first, to a temporary file: a figure that fails writes nothing),
    then the CSV, then the figure moved into place."""
    figure = None
    if args.plot:
        from .plot import Curves, plot

        figure = _scratch_path(args.plot)
        position = _position(model)
        try:
            plot(Curves(title=f"{model.name}", states=model.states, trajectories=trajectories,
                        potentials=potentials, obstacles=model.obstacles,
                        plane=position[:2] if position else (0, 1)), figure)
        except BaseException:
            Path(figure).unlink(missing_ok=True)
            raise
    try:
        if args.csv:
            _write_csv(args.csv, model, trajectories, potentials)
            print(f"wrote {args.csv}")
        if figure is not None:
            try:
                os.replace(figure, args.plot)
            except OSError as error:
                raise UsageError(f"cannot write {args.plot}: {error.strerror}",
                                 file=args.model, field="--plot") from None
            figure = None
            print(f"wrote {args.plot}")
    finally:
        if figure is not None:
            Path(figure).unlink(missing_ok=True)


def _run_settings(args, model) -> dict:
    """simulate's keyword arguments from the options, checked (exit 2 naming the option)."""
    import math

    def fail(option: str, message: str):
        return UsageError(message, file=args.model, field=option)

    limits = _limits(args, model)
    settings = {"t_final": args.t_final, "epsilon": args.epsilon, "gamma": args.gamma,
                "substeps": args.substeps, "limits": limits}
    if args.slow_down is not None:
        slow = args.slow_down
        if not (math.isfinite(slow) and slow > 0):
            raise fail("--slow-down", f"expected a positive number, got {slow:g}")
        settings["t_final"] = (model.t_final if args.t_final is None else args.t_final) * slow
        settings["epsilon"] = (model.epsilon if args.epsilon is None else args.epsilon) * slow
        settings["gamma"] = (model.gamma if args.gamma is None else args.gamma) / slow
    return settings


def _limits(args, model) -> dict:
    """The model's limits (unless --no-limits) with each --limit CONTROL=U over them."""
    import math

    def fail(option: str, message: str):
        return UsageError(message, file=args.model, field=option)

    limits = {} if args.no_limits else dict(model.limits)
    for item in args.limit:
        name, equals, text = item.partition("=")
        if not equals or name not in model.controls:
            raise fail("--limit", f"expected CONTROL=U with CONTROL one of "
                                  f"{list(model.controls)}, got {item!r}")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise fail("--limit", f"expected a positive number for {name}, got {text!r}")
        limits[name] = value
    return limits


def _sweep(args) -> int:
    """gradflow-gen sweep: a study over a grid of run-time inputs and initial states."""
    from . import studies as study_tool

    model = _load(args.model)
    located = {"file": args.model}
    try:
        grid = study_tool.parse_assignments(args.set, "--set")
        plant = {}
        for name, values in study_tool.parse_assignments(args.plant_set, "--plant-set").items():
            if len(values) != 1:
                raise UsageError(f"give one value for {name}", field="--plant-set")
            plant[name] = values[0]
        if args.x0_file and args.x0_box:
            raise UsageError("give --x0-box or --x0-file, not both", field="--x0-file")
        if args.x0_file:
            x0 = study_tool.file_states(model, args.x0_file)
        elif args.x0_box:
            x0 = study_tool.box_states(model, args.x0_box, args.samples, args.seed)
        else:
            import numpy as np

            x0 = np.array([model.x0])
        study = study_tool.plan(model, grid, x0, seed=args.seed, mode=args.mode,
                                noise=args.noise, plant=plant, limits=_limits(args, model),
                                chunk=args.chunk, allow_huge=args.yes)
        outdir = Path(args.outdir or f"sweeps/{model.name}")
        runner = study_tool.engine(args.scheduler)  # before anything is written
    except UsageError as error:
        raise error.located(**located) from None
    try:
        package_path = str(_generated(model, args.build).path)
        study_tool.prepare_outdir(study, outdir)
        start = time.perf_counter()
        try:
            table, computed = study_tool.execute(study, package_path, outdir,
                                                 progress=not args.quiet, engine_object=runner)
        except KeyboardInterrupt:
            done = len(list((outdir / "chunks").glob("*.parquet")))
            print(f"gradflow-gen: interrupted; {done} of {len(study.chunks)} chunks are kept "
                  f"in {outdir}: run the same command again to resume", file=sys.stderr)
            return 130
    except UsageError as error:
        raise error.located(**located) from None
    finally:
        runner.close()
    written = study_tool.write_outputs(study, table, outdir)
    seconds = time.perf_counter() - start
    counts = table["status"].value_counts().to_dict()
    print(f"{model.name}: {len(table):,} runs ({computed} chunks run now, "
          f"{len(study.chunks) - computed} reused) in {seconds:.2f} s on {runner.name}; "
          f"status {counts}")
    print(f"  reached the target: {study_tool.success(table).mean():.1%} of the runs")
    print(f"  wrote {', '.join(str(path) for path in written)}")
    return 0


def _feasibility(package, model, trajectory, limits, unlimited=None, settings=None):
    """The lines that say what a run asks of the actuators and what limits cost in time."""
    from .feasibility import (REACH_TOLERANCE, control_statistics, format_statistics, reach_time,
                              schedule_lag)

    settings = settings or {}
    epsilon = settings.get("epsilon") or model.epsilon
    substeps = settings.get("substeps") or model.substeps
    lines = format_statistics(control_statistics(
        package, trajectory, substeps, epsilon, limits, gamma=settings.get("gamma"),
        params=settings.get("params")))
    if trajectory.mode == "gradient":
        return lines
    if not limits:
        lines.append("  no actuator limits: declare controller.limits or give "
                     "--limit CONTROL=U")
    reached = reach_time(package, trajectory)
    if package.TARGET is not None:
        text = "never" if reached != reached else f"at t = {reached:.4g}"
        if unlimited is not None:
            free = reach_time(package, unlimited)
            text += " with the limits, " + ("never" if free != free else f"at t = {free:.4g}") \
                + " without them"
        lines.append(f"  within {REACH_TOLERANCE} of the target: {text}")
    if limits and trajectory.mode == "pi":
        stretched = int(sum(trajectory.stretch > 1))
        lines.append(f"  limits stretched {stretched} of {len(trajectory.stretch)} intervals "
                     f"(largest factor {trajectory.stretch.max(initial=1):.3g})")
        if _time_varying(model):
            lag = schedule_lag(trajectory, trajectory.t_samples[0], epsilon)
            lines.append(f"  time-varying model: the controller's schedule lags the model's "
                         f"clock by {lag:.4g} at t = {trajectory.t[-1]:.4g} (the limits cannot "
                         "keep up with the reference there)")
    return lines


def _time_varying(model) -> bool:
    t = model.time_symbol
    expressions = [model.potential, *model.feedforward,
                   *(e for column in model.vector_fields for e in column)]
    return any(t in expr.free_symbols for expr in expressions)


def _position(model):
    """(x index, y index, heading index or None) for drawing the robot, or None."""
    if model.plot is not None:
        (first, second), heading = model.plot
        return first, second, heading
    if model.obstacles is not None and len(model.obstacles.coordinates) == 2:
        first, second = model.obstacles.coordinates
        return first, second, None
    return None


def _check_output_path(model_file: str, option: str, path: str, suffixes) -> None:
    """An output file's path, checked before anything runs: the right suffix, not a folder,
    in an existing folder that can be written."""

    def fail(message: str):
        return UsageError(message, file=model_file, field=option)

    target = Path(path)
    if suffixes and target.suffix.lower() not in suffixes:
        raise fail(f"expected a file name ending in {' or '.join(suffixes)}, got {path!r}")
    if target.is_dir():
        raise fail(f"{path} is a folder; give a file name")
    parent = target.parent
    if not parent.is_dir():
        raise fail(f"the folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (target.exists()
                                                     and not os.access(target, os.W_OK)):
        raise fail(f"{path} cannot be written (permissions)")


def _scratch_path(path: str) -> str:
    """A temporary file next to ``path`` (renamed into place when complete)."""
    target = Path(path)
    return str(target.with_name(f".{target.stem}.tmp-{os.getpid()}{target.suffix}"))


def csv_header(model) -> list[str]:
    """The CSV's columns: mode, time, the states, u_<control> and P; a fixed column whose
    name a state already has gets a leading underscore (a state named P keeps "P", the
    potential becomes "_P"), so that every column has its own name."""
    states = list(model.states) + [model.time]
    fixed = ["mode", *(f"u_{c}" for c in model.controls), "P"]
    taken = set(states)
    renamed = []
    for name in fixed:
        while name in taken:
            name = "_" + name
        taken.add(name)
        renamed.append(name)
    return [renamed[0], model.time, *model.states, *renamed[1:]]


def _write_csv(path: str, model, trajectories, potentials) -> None:
    import numpy as np

    header = csv_header(model)
    try:
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(",".join(header) + "\n")
            for mode, trajectory in trajectories.items():
                table = np.column_stack([trajectory.t, trajectory.x, trajectory.u,
                                         potentials[mode]])
                for row in table:
                    handle.write(mode + "," + ",".join(f"{value:.17g}" for value in row) + "\n")
    except OSError as error:
        raise UsageError(f"cannot write {path}: {error.strerror}", file=model.file,
                         field="--csv") from None


if __name__ == "__main__":
    sys.exit(main())
