"""``gradflow-gen MODEL.yaml [-o OUTDIR]``: generate (or reuse) the controller package."""

from __future__ import annotations

from .common import elapsed, generated, load


def add_arguments(parser) -> None:
    parser.add_argument("model", help="the model file (YAML)")
    parser.add_argument("-o", "--outdir", default="build",
                        help="where OUTDIR/<name>/ goes (default: build)")


def run(args) -> int:
    model = load(args.model)
    result = generated(model, args.outdir)
    _print_generated(model, result, elapsed())
    return 0


def _print_generated(model, result, seconds: float) -> None:
    import json

    from ..derivation.basis import names_summary

    basis = json.loads((result.path / "model.json").read_text())["basis"]
    state = "unchanged, reused" if result.cached else "generated"
    print(f"{model.name}: {state} in {seconds:.2f} s -> {result.path}")
    print(f"  basis: {names_summary(basis)}")
    print(f"  files: {', '.join(result.files)}")
    print("  " + ("compiled C library" if result.compiled else "no compiled library: "
                  + (result.note or "CasADi serialized functions")))
