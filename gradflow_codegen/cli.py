"""The command line (DESIGN.md section 3). The only module that prints.

    gradflow-gen MODEL.yaml [-o OUTDIR]
    gradflow-gen simulate MODEL.yaml [--mode pi|classical|gradient|all] [--csv F] [--plot F.png]
    gradflow-gen check MODEL.yaml
    gradflow-gen report MODEL.yaml [-o FILE]

Exit status: 0 success; 2 bad model or usage (one line on stderr naming the file and the
field); 1 internal error.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time

from .errors import ModelError, UsageError

COMMANDS = ("simulate", "check", "report")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse would print the usage too)
        raise UsageError(f"{message} (see gradflow-gen --help)", file=self.prog)


def _parser(command: str | None) -> argparse.ArgumentParser:
    if command is None:
        parser = _Parser(prog="gradflow-gen", description=(
            "Generate a controller package from a model file. Other commands: "
            "gradflow-gen simulate|check|report MODEL.yaml (each has --help)."))
        parser.add_argument("model", help="the model file (YAML)")
        parser.add_argument("-o", "--outdir", default="build",
                            help="where OUTDIR/<name>/ goes (default: build)")
        return parser
    parser = _Parser(prog=f"gradflow-gen {command}")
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
        parser.add_argument("-o", "--outdir", default="build",
                            help="where the generated package is kept (default: build)")
    if command == "report":
        parser.add_argument("-o", "--output", help="write the Markdown here (default: stdout)")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and argv[0] in COMMANDS else None
    try:
        args = _parser(command).parse_args(argv[1:] if command else argv)
        if command == "check":
            return _check(args)
        if command == "report":
            return _report(args)
        if command == "simulate":
            return _simulate(args)
        return _generate(args)
    except ModelError as error:
        print(f"gradflow-gen: {error.render()}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gradflow-gen: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # an internal error: say so plainly
        if os.environ.get("GRADFLOW_DEBUG"):
            raise
        print(f"gradflow-gen: internal error: {type(error).__name__}: {error} "
              "(set GRADFLOW_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1


#: Longest the command line lets the loading of one model file take, in seconds
#: ($GRADFLOW_LOAD_SECONDS overrides). Shipped models load in about a second; the limits of
#: the expression language keep hostile files far below this: it is a last safety net.
LOAD_SECONDS = 30.0


def _load(path: str):
    """load_model under a wall-clock budget (the CLI runs in the main thread: a timer signal)."""
    from .model import load_model

    seconds = float(os.environ.get("GRADFLOW_LOAD_SECONDS", LOAD_SECONDS))

    def expired(signum, frame):
        raise ModelError(f"loading took longer than {seconds:g} s: the expressions are too "
                         "costly to build", file=path)

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        return load_model(path)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _derivation(path: str):
    from .derive import derive

    return derive(_load(path))


def _check(args) -> int:
    from .check import check_text

    print(check_text(_derivation(args.model)))
    return 0


def _report(args) -> int:
    from .report import report_markdown

    text = report_markdown(_derivation(args.model))
    if args.output:
        try:
            with open(args.output, "w", encoding="utf-8") as handle:
                handle.write(text)
        except OSError as error:
            raise UsageError(f"cannot write {args.output}: {error.strerror}",
                             field="-o") from None
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(text)
    return 0


def _generate(args) -> int:
    from .pipeline import generate_model

    start = time.perf_counter()
    model = _load(args.model)
    result = generate_model(model, args.outdir)
    _print_generated(model, result, time.perf_counter() - start)
    return 0


def _print_generated(model, result, seconds: float) -> None:
    import json

    basis = json.loads((result.path / "model.json").read_text())["basis"]
    state = "unchanged, reused" if result.cached else "generated"
    print(f"{model.name}: {state} in {seconds:.2f} s -> {result.path}")
    print(f"  basis: S1 = {basis['fields']}, S2 = {basis['brackets']}, kappa = {basis['kappa']}")
    print(f"  files: {', '.join(result.files)}")
    print("  " + ("compiled C library" if result.compiled else "no compiled library: "
                  + (result.note or "CasADi serialized functions")))


def _simulate(args) -> int:
    import numpy as np

    from .pipeline import generate_model, import_package

    start = time.perf_counter()
    model = _load(args.model)
    result = generate_model(model, args.outdir)
    package = import_package(result.path)
    modes = ("pi", "classical", "gradient") if args.mode == "all" else (args.mode,)
    trajectories = {}
    try:
        for mode in modes:
            trajectories[mode] = package.simulate(mode=mode, t_final=args.t_final,
                                                  epsilon=args.epsilon, gamma=args.gamma,
                                                  substeps=args.substeps)
    except package.ArgumentError as error:  # a bad option value; other errors are bugs
        raise UsageError(str(error), file=args.model, field="simulate") from None
    except package.SimulationError as error:
        raise ModelError(f"simulation failed ({mode}): {error}", file=args.model,
                         field="simulation") from None
    potentials = {mode: np.array([package.potential(x, t) for t, x in zip(tr.t, tr.x)])
                  for mode, tr in trajectories.items()}
    for mode, trajectory in trajectories.items():
        final = ", ".join(f"{s} = {v:.6g}" for s, v in zip(model.states, trajectory.x[-1]))
        print(f"{mode}: {len(trajectory.t)} points on [{trajectory.t[0]:g}, "
              f"{trajectory.t[-1]:g}]; final {final}; P = {potentials[mode][-1]:.6g}")
    if args.csv:
        _write_csv(args.csv, model, trajectories, potentials)
        print(f"wrote {args.csv}")
    if args.plot:
        from .plot import Curves, plot

        plot(Curves(title=f"{model.name}", states=model.states, trajectories=trajectories,
                    potentials=potentials, obstacles=model.obstacles), args.plot)
        print(f"wrote {args.plot}")
    print(f"done in {time.perf_counter() - start:.2f} s")
    return 0


def _write_csv(path: str, model, trajectories, potentials) -> None:
    import numpy as np

    header = ["mode", model.time, *model.states, *(f"u_{c}" for c in model.controls), "P"]
    try:
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(",".join(header) + "\n")
            for mode, trajectory in trajectories.items():
                table = np.column_stack([trajectory.t, trajectory.x, trajectory.u,
                                         potentials[mode]])
                for row in table:
                    handle.write(mode + "," + ",".join(f"{value:.17g}" for value in row) + "\n")
    except OSError as error:
        raise UsageError(f"cannot write {path}: {error.strerror}", field="--csv") from None


if __name__ == "__main__":
    sys.exit(main())
