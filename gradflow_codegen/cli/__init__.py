"""The command line: one module per command (generate, check, report, simulate, sweep;
``schema`` prints the JSON Schema), what they share in ``common``. The only package that
prints.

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
import re
import sys
import time

from .. import budget
from ..errors import BudgetExceeded, CompileError, ModelError, UsageError, printable
from ..version import __version__
from . import check, common, generate, report, simulate, sweep

COMMANDS = ("simulate", "check", "report", "sweep", "schema")
_COMMANDS = {"simulate": simulate, "check": check, "report": report, "sweep": sweep}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse would print the usage too)
        option = re.match(r"argument ([-\w/]+): expected one argument", message)
        words = getattr(self, "words", [])
        if option:  # a value that starts with "-" reads as an option: say how to give it
            names = option.group(1).split("/")
            at = next((i for i, word in enumerate(words) if word in names), None)
            value = words[at + 1] if at is not None and at + 1 < len(words) else ""
            if re.match(r"-[\d.]", value):  # a negative number, not the next option
                message += f" (a value that starts with '-' goes after '=': {words[at]}={value})"
        command = self.prog.removeprefix("gradflow-gen").strip() or None
        raise UsageError(f"{message} (see {self.prog} --help)", file=command)


def _unknown_command(argv: list[str]) -> None:
    """A first word that is neither a command nor a file but reads like a command's typo
    (``simulte``) is refused as such, not as a model file with stray arguments."""
    import difflib

    word = argv[0] if argv else ""
    if word.startswith("-") or word in COMMANDS or os.path.exists(word) or "." in word \
            or os.sep in word:  # an option, a command, or a file's name (missing or not)
        return
    match = difflib.get_close_matches(word, COMMANDS, n=1, cutoff=0.6)
    if match:
        raise UsageError(f"no command or model file {word!r}: did you mean {match[0]}? "
                         f"(commands: {', '.join(COMMANDS)}; a model file alone generates "
                         "its package)")


def _parser(command: str | None) -> argparse.ArgumentParser:
    version = f"gradflow-gen {__version__}"
    if command is None:
        parser = _Parser(prog="gradflow-gen", description=(
            "Generate a controller package from a model file. Other commands: "
            "gradflow-gen simulate|check|report|sweep MODEL.yaml, gradflow-gen schema "
            "(each has --help)."))
        parser.add_argument("--version", action="version", version=version)
        generate.add_arguments(parser)
        _add_progress(parser)
        return parser
    module = _COMMANDS.get(command)
    parser = _Parser(prog=f"gradflow-gen {command}",
                     description=_description(module) if module else
                     "Print the model file's JSON Schema (draft 2020-12).")
    parser.add_argument("--version", action="version", version=version)
    if command != "schema":  # schema prints the model file's JSON Schema; no arguments
        module.add_arguments(parser)
        _add_progress(parser)
    return parser


def _description(module) -> str:
    """A command's --help description: its module's docstring, first paragraph, as text."""
    first = (module.__doc__ or "").strip().split("\n\n")[0]
    return " ".join(first.replace("``", "").split())


def _add_progress(parser) -> None:
    parser.add_argument("--progress", action="store_true",
                        help="print a progress line for each slow stage on stderr even when "
                             "it is not a terminal (on a terminal they are always printed)")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and argv[0] in COMMANDS else None
    if sys.stdout is None:  # started with its standard output closed (>&-)
        print("gradflow-gen: stdout: standard output is closed; redirect it to a file or "
              "/dev/null", file=sys.stderr)
        return 2
    common.STARTED[0] = time.perf_counter()
    try:
        _unknown_command(argv)
        parser = _parser(command)
        parser.words = argv[1:] if command else argv  # for the error's hint
        args = parser.parse_args(parser.words)
        budget.PROGRESS = True if getattr(args, "progress", False) else None
        if getattr(args, "outdir", None) == "":
            raise UsageError("-o needs a folder (give . for the current one)", field="-o")
        status = _run(command, args)
        sys.stdout.flush()  # inside the handlers: a closed pipe is reported here, not at exit
        return status
    except ModelError as error:
        print(f"gradflow-gen: {error.render()}", file=sys.stderr)
        return 2
    except BudgetExceeded as exceeded:
        print(f"gradflow-gen: {exceeded.error.render()}", file=sys.stderr)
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
    except OSError as error:
        if error.filename is not None:  # a file's error the command did not expect
            return _internal(error)
        # writing the standard output failed (a full disk, /dev/full): say so once and
        # leave nothing buffered for the interpreter to fail on again at exit
        print(f"gradflow-gen: stdout: cannot write the standard output: "
              f"{error.strerror or error}", file=sys.stderr)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 2
    except Exception as error:  # an internal error: say so plainly
        return _internal(error)


def _internal(error: Exception) -> int:
    """An internal error in one escaped line (the traceback with GRADFLOW_DEBUG=1); exit 1."""
    if os.environ.get("GRADFLOW_DEBUG"):
        raise error
    print(f"gradflow-gen: internal error: {type(error).__name__}: {printable(str(error))} "
          "(set GRADFLOW_DEBUG=1 for the traceback)", file=sys.stderr)
    return 1


def _run(command: str | None, args) -> int:
    if command == "schema":
        from ..frontend.schema import schema_text

        sys.stdout.write(schema_text())
        return 0
    return (_COMMANDS[command] if command else generate).run(args)
