"""``gradflow-gen report MODEL.yaml [-o FILE]``: the derived formulas as Markdown."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import UsageError
from .common import check_output_path, derive_model


def add_arguments(parser) -> None:
    parser.add_argument("model", help="the model file (YAML)")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="the file that gets the Markdown (default: stdout)")


def run(args) -> int:
    from ..analysis.report import report_markdown
    from ..budget import derivation_budget

    if args.output is not None:
        check_output_path(args.model, "-o", args.output, None)
    derivation = derive_model(args.model)
    with derivation_budget(derivation.model.file):
        text = report_markdown(derivation)
    if args.output is not None:
        from ..scratch import replace_with

        try:  # a complete file renamed into place: a link swapped in meanwhile is replaced
            replace_with(Path(args.output), text.encode("utf-8"))
        except OSError as error:
            raise UsageError(f"cannot write {args.output}: {error.strerror}",
                             file=args.model, field="-o") from None
        print(f"wrote {args.output}")
    else:
        sys.stdout.write(text)
    return 0
