"""``gradflow-gen simulate MODEL.yaml``: pi_eps, classical and gradient-flow runs, their
feasibility lines, a CSV, a figure and an animation."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ModelError, UsageError
from ..extras import require
from .common import (add_robot_arguments, check_output_path, elapsed, feasibility_lines,
                     generated, load, package_line, package_outdir, position_states,
                     removed_on_failure, robot_options, scratch_path)


def add_arguments(parser) -> None:
    parser.add_argument("model", help="the model file (YAML)")
    parser.add_argument("--mode", choices=("pi", "classical", "gradient", "all"),
                        default="pi",
                        help="pi: the sampled closed loop (the pi_eps-solution); classical: a "
                             "re-solved at every instant; gradient: the reference flow xdot = "
                             "-gamma grad P; all: the three (default: pi)")
    parser.add_argument("--csv", help="write the trajectories to this CSV file")
    parser.add_argument("--plot", help="write a figure to this PNG file")
    parser.add_argument("--t-final", type=float, dest="t_final", metavar="T",
                        help="end time (default: the model's simulation.t_final)")
    parser.add_argument("--epsilon", type=float, metavar="EPS",
                        help="sampling interval and dither period (default: the model's "
                             "controller.epsilon)")
    parser.add_argument("--gamma", type=float,
                        help="gain of the gradient flow (default: the model's "
                             "controller.gamma)")
    parser.add_argument("--substeps", type=int, metavar="S",
                        help="RK4 steps per interval (default: the model's, else 16 per "
                             "period of the fastest dither tone, at least 50)")
    add_robot_arguments(parser)
    parser.add_argument("--slow-down", type=float, dest="slow_down", metavar="C",
                        help="run the whole controller C times slower (gamma/C, C eps, "
                             "C t_final): the same path, every control C times smaller")
    parser.add_argument("--animate", metavar="F.gif",
                        help="write an animation of the robot along its path")
    parser.add_argument("-o", "--outdir", default=None,
                        help="the folder that gets OUTDIR/<name>/, the package the runs use "
                             "(default: the per-user cache, where compile_model looks)")


def run(args) -> int:
    from ..budget import derivation_budget
    from ..codegen.pipeline import import_package, package_substeps

    model = load(args.model)
    settings = _run_settings(args, model)  # checked before anything is derived or written
    _check_simulate_outputs(args, model)
    substeps, derivation = settings["substeps"], None
    if substeps is None:  # the model's, else the package's own choice
        with derivation_budget(model.file):
            substeps, derivation = package_substeps(model, package_outdir(model, args.outdir))
    _check_horizon(args, model, settings, substeps)
    with removed_on_failure(package_outdir(model, args.outdir), model.name):
        result = generated(model, args.outdir, derivation)
        package = import_package(result.path)
        trajectories, unlimited = _run_modes(package, args, settings)
    potentials = {mode: package.potential(tr.x, tr.t) for mode, tr in trajectories.items()}
    for mode, trajectory in trajectories.items():
        final = ", ".join(f"{s} = {v:.6g}" for s, v in zip(model.plant.states, trajectory.x[-1]))
        print(f"{mode}: {len(trajectory.t)} points on [{trajectory.t[0]:g}, "
              f"{trajectory.t[-1]:g}]; final {final}; P = {potentials[mode][-1]:.6g}")
        for line in feasibility_lines(package, model, trajectory, settings,
                                      unlimited.get(mode)):
            print(line)
    _write_simulate_outputs(args, model, trajectories, potentials)
    if args.animate:
        from ..viz.animate import animate

        animate(model, next(iter(trajectories.values())), args.animate,
                position=position_states(model))
        print(f"wrote {args.animate}")
    print(package_line(result))
    print(f"done in {elapsed():.2f} s")
    return 0


def _check_simulate_outputs(args, model) -> None:
    """The output paths and what --animate needs, checked before anything runs."""
    for option, suffixes in (("--csv", None), ("--plot", (".png",)), ("--animate", (".gif",))):
        value = getattr(args, option[2:])
        if value is not None:
            check_output_path(args.model, option, value, suffixes)
    for option in ("--plot", "--animate"):
        if getattr(args, option[2:]) is not None:
            require("plots", option, "a figure", file=args.model)
    if args.animate and position_states(model) is None:
        raise UsageError("an animation needs the position states: declare obstacles.coordinates "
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
            if settings["limits"] or settings["rate_limits"]:
                unlimited[mode] = package.simulate(mode=mode, **{
                    **settings, "limits": {}, "rate_limits": {}, "smooth": False})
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
        from ..viz.plot import Curves, plot

        figure = scratch_path(args.plot)
        position = position_states(model)
        try:
            plot(Curves(title=f"{model.name}", states=model.plant.states,
                        trajectories=trajectories,
                        potentials=potentials, obstacles=model.objective.obstacles,
                        plane=position[:2] if position else (0, 1),
                        units=dict(model.robot.units[0]),
                        time_unit="s" if any(model.robot.units) else ""), figure)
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

    settings = {"t_final": args.t_final, "epsilon": args.epsilon, "gamma": args.gamma,
                "substeps": args.substeps, **robot_options(args, model)}
    if args.slow_down is not None:
        slow = args.slow_down
        if not (math.isfinite(slow) and slow > 0):
            raise fail("--slow-down", f"expected a positive number, got {slow:g}")
        settings["t_final"] = slow * (model.simulation.t_final if args.t_final is None
                                      else args.t_final)
        settings["epsilon"] = slow * (model.controller.epsilon if args.epsilon is None
                                      else args.epsilon)
        settings["gamma"] = (model.controller.gamma if args.gamma is None else args.gamma) / slow
    _check_run(args, model, settings)
    return settings


def _check_run(args, model, settings: dict) -> None:
    """The runtime's own checks of eps and gamma, asked before anything is derived or
    generated (a refused run leaves the output folder as it was), naming the option."""
    from ..runtime.arguments import epsilon as checked_epsilon, positive

    slowed = args.slow_down is not None
    _refused(args, "--slow-down" if slowed else "--epsilon",
             lambda: checked_epsilon(_value(model, settings, "epsilon"), model.controller.epsilon))
    _refused(args, "--slow-down" if slowed else "--gamma",
             lambda: positive(_value(model, settings, "gamma"), model.controller.gamma, "gamma"))


def _check_horizon(args, model, settings: dict, substeps: int) -> None:
    """The run's horizon and output size at the ``substeps`` it will take (the package's
    rule when neither the option nor the model gives them), before anything is written."""
    from ..runtime.simulation import check_horizon, check_output, kept_rows

    t_final, epsilon = _value(model, settings, "t_final"), _value(model, settings, "epsilon")
    option = "--slow-down" if args.slow_down is not None else \
        "--t-final" if args.substeps is None else "--substeps"
    _refused(args, option, lambda: check_output(
        kept_rows(check_horizon(model.simulation.t0, t_final, epsilon, substeps), substeps,
                  "all"), 1,
        1 + model.n + model.m, "all"))


def _value(model, settings: dict, name: str):
    """The run's eps, gamma or t_final: the option's, else the model's."""
    if settings[name] is not None:
        return settings[name]
    return {"epsilon": model.controller.epsilon, "gamma": model.controller.gamma,
            "t_final": model.simulation.t_final}[name]


def _refused(args, option: str, check) -> None:
    from ..runtime.errors import ArgumentError

    try:
        check()
    except ArgumentError as error:
        raise UsageError(str(error), file=args.model, field=option) from None


def csv_header(model) -> list[str]:
    """The CSV's columns: mode, time, the states, u_<control> and P; a fixed column whose
    name a state already has gets a leading underscore (a state named P keeps "P", the
    potential becomes "_P"), so that every column has its own name."""
    states = list(model.plant.states) + [model.plant.time]
    fixed = ["mode", *(f"u_{c}" for c in model.plant.controls), "P"]
    taken = set(states)
    renamed = []
    for name in fixed:
        while name in taken:
            name = "_" + name
        taken.add(name)
        renamed.append(name)
    return [renamed[0], model.plant.time, *model.plant.states, *renamed[1:]]


def _write_csv(path: str, model, trajectories, potentials) -> None:
    import numpy as np

    from ..scratch import scratch_file

    header = csv_header(model)
    try:  # a complete file renamed into place: a link swapped in meanwhile is replaced
        scratch = scratch_file(Path(path))
        try:
            with open(scratch, "r+", encoding="utf-8") as handle:
                handle.write(",".join(header) + "\n")
                for mode, trajectory in trajectories.items():
                    table = np.column_stack([trajectory.t, trajectory.x, trajectory.u,
                                             potentials[mode]])
                    for row in table:
                        handle.write(mode + "," + ",".join(f"{value:.17g}" for value in row)
                                     + "\n")
            os.replace(scratch, path)
        except BaseException:
            scratch.unlink(missing_ok=True)
            raise
    except OSError as error:
        raise UsageError(f"cannot write {path}: {error.strerror}", file=model.file,
                         field="--csv") from None
