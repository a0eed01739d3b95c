"""``gradflow-gen check MODEL.yaml``: the basis, the rank condition and a nominal run's
feasibility, without writing anything but the package the run needs."""

from __future__ import annotations

from ..errors import UsageError
from .common import (feasibility_lines, load, package_line, package_outdir, print_warnings,
                     removed_on_failure)


def add_arguments(parser) -> None:
    parser.add_argument("model", help="the model file (YAML)")
    parser.add_argument("-o", "--outdir", default=None,
                        help="the folder that gets OUTDIR/<name>/, the package of the nominal "
                             "run (default: the per-user cache, where compile_model looks)")


def run(args) -> int:
    from ..analysis.check import check_text
    from ..budget import derivation_budget
    from ..codegen.pipeline import generate_model, import_package
    from ..derivation.derive import derive

    model = load(args.model)
    print_warnings(model)
    with removed_on_failure(package_outdir(model, args.outdir), model.name):
        # one budget for all of it, and one derivation: the report's and the package's
        with derivation_budget(model.file):
            derivation = derive(model)
            # refused before anything is written, at the substeps the package will run
            _check_nominal_run(args, model, derivation.substeps)
            print(check_text(derivation))
            result = generate_model(model, package_outdir(model, args.outdir, create=True),
                                    derivation)
        status = _feasibility(args, model, import_package(result.path))
    print(package_line(result))
    return status


def _feasibility(args, model, package) -> int:
    """The nominal runs' feasibility lines (and warnings) of a generated package."""
    from ..analysis.feasibility import flat_potential_warning, jump_warning, manoeuvre

    flat = flat_potential_warning(package, model)
    print("feasibility along the nominal pi_eps run without limits (eps = "
          f"{model.controller.epsilon:g}), "
          "until the target is reached:")
    free = {"limits": {}, "rate_limits": {}, "hold": 0, "smooth": False, "sampling": "fixed"}
    try:
        nominal, arrived = manoeuvre(package, model, **free)
    except package.SimulationError as error:
        print(f"  the run fails: {error}")
        print(flat or "", end="\n" if flat else "")
        return 0
    except package.ArgumentError as error:  # the model's own settings refused, as simulate does
        raise UsageError(f"the nominal run is refused: {error}", file=args.model,
                         field="simulation") from None
    limited_model = bool(package.LIMITS or package.RATE_LIMITS)
    _print_run(package, model, nominal, arrived, free, hint=not limited_model)
    for warning in (flat, jump_warning(package, model, nominal)):
        if warning is not None:
            print(warning)
    if limited_model:
        bounds = {"limits": package.LIMITS, "rate_limits": package.RATE_LIMITS}
        print(f"with the model's limits {package.LIMITS}, rate limits {package.RATE_LIMITS}"
              f"{', smooth controls' if model.robot.smoothing else ''}, "
              f"{model.robot.sampling} sampling:")
        try:
            limited, arrived = manoeuvre(package, model)
        except package.SimulationError as error:
            print(f"  the run fails: {error}")
            return 0
        _print_run(package, model, limited, arrived, bounds, nominal)
        if package.TARGET is not None:
            print(_predicted_times(package, model, limited))
    return 0


def _predicted_times(package, model, limited) -> str:
    """The model's predicted time to the target under its limits with fixed and with
    adaptive sampling (the run just made is one of them)."""
    from ..analysis.feasibility import REACH_TOLERANCE, manoeuvre, reach_time

    times = {}
    for sampling in ("fixed", "adaptive"):
        try:
            run = limited if sampling == model.robot.sampling else \
                manoeuvre(package, model, sampling=sampling)[0]
            times[sampling] = reach_time(package, run)
        except package.SimulationError:
            times[sampling] = float("nan")
    said = {k: "not reached" if v != v else f"{v:.4g} s" for k, v in times.items()}
    return (f"  predicted time to within {REACH_TOLERANCE} of the target under the limits: "
            f"{said['fixed']} with fixed sampling, {said['adaptive']} with adaptive sampling "
            f"(the model's controller.sampling: {model.robot.sampling})")


def _check_nominal_run(args, model, substeps: int) -> None:
    """The runtime's own checks of the nominal run (the model's horizon, the package's
    ``substeps`` and the output size), asked before generating: a run that simulate would
    refuse leaves -o as it was."""
    from ..runtime.errors import ArgumentError
    from ..runtime.simulation import check_horizon, check_output, kept_rows

    try:
        intervals = check_horizon(model.simulation.t0, model.simulation.t_final,
                                  model.controller.epsilon, substeps)
        check_output(kept_rows(intervals, substeps, "all"), 1, 1 + model.n + model.m, "all")
    except ArgumentError as error:
        raise UsageError(f"the nominal run is refused: {error}", file=args.model,
                         field="simulation") from None


def _print_run(package, model, run, arrived: bool, settings: dict, unlimited=None,
               hint: bool = True) -> None:
    ended = f"t = {run.t[-1]:.4g}"
    print(f"  run to {ended}" + ("" if package.TARGET is None or arrived
                                 else " (the cap: the target was not reached)"))
    for line in feasibility_lines(package, model, run, settings, unlimited, hint=hint):
        print(line)
