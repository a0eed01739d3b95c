"""``gradflow-gen check MODEL.yaml``: the basis, the rank condition and a nominal run's
feasibility, without writing anything but the package the run needs."""

from __future__ import annotations

from ..errors import UsageError
from .common import feasibility_lines, load, print_warnings


def add_arguments(parser) -> None:
    parser.add_argument("model", help="the model file (YAML)")
    parser.add_argument("-o", "--outdir", default="build",
                        help="where the package for the nominal run is kept "
                             "(default: build)")


def run(args) -> int:
    from ..analysis.check import check_text
    from ..budget import derivation_budget
    from ..codegen.pipeline import generate_model, import_package
    from ..derivation.derive import derive

    model = load(args.model)
    print_warnings(model)
    # one budget for all of it, and one derivation: the report's and the package's
    with derivation_budget(model.file):
        derivation = derive(model)
        print(check_text(derivation))
        result = generate_model(model, args.outdir, derivation)
    package = import_package(result.path)
    print(f"feasibility along the nominal pi_eps run (eps = {model.epsilon:g}, "
          f"t_final = {model.t_final:g}):")
    from ..analysis.feasibility import flat_potential_warning, jump_warning

    flat = flat_potential_warning(package, model)
    try:
        nominal = package.simulate(limits={})
    except package.SimulationError as error:
        print(f"  the run fails: {error}")
        print(flat or "", end="\n" if flat else "")
        return 0
    except package.ArgumentError as error:  # the model's own settings refused, as simulate does
        raise UsageError(f"the nominal run is refused: {error}", file=args.model,
                         field="simulation") from None
    for line in feasibility_lines(package, model, nominal, limits={}):
        print(line)
    for warning in (flat, jump_warning(package, model, nominal)):
        if warning is not None:
            print(warning)
    if model.limits:
        limited = package.simulate()
        print(f"with the model's limits {dict(model.limits)}:")
        for line in feasibility_lines(package, model, limited, limits=dict(model.limits),
                                 unlimited=nominal):
            print(line)
    return 0
