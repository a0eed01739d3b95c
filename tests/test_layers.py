"""The folders show the pipeline and the imports run one way: each module imports only its
own layer and the layers below (every import statement counts, at module level or inside a
function), the runtime that is copied into each package imports nothing of the generator,
and every module and function stays small enough to read in one sitting."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from .conftest import ROOT

PACKAGE = ROOT / "gradflow_codegen"

#: The pipeline's layers, lowest first: what every package runs, the helpers all stages
#: share, then model file -> Model -> Derivation -> CasADi functions -> package on disk, then
#: what uses packages, then the command line and the package's front door. Each is a folder
#: of gradflow_codegen (or a few top-level helper modules).
LAYERS = (
    ("runtime", {"runtime"}),
    ("shared helpers", {"errors", "version", "budget", "translate", "maps"}),
    ("front end", {"frontend"}),
    ("derivation", {"derivation"}),
    ("code generation", {"codegen"}),
    ("analysis", {"analysis"}),
    ("studies and figures", {"studies", "viz"}),
    ("command line and package", {"cli", "__init__"}),
)
LEVEL = {module: level for level, (_, modules) in enumerate(LAYERS) for module in modules}


def top_module(path: Path) -> str:
    """The first part below gradflow_codegen: ``emit``, ``runtime``, ``__init__``."""
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return parts[0]


def imported_modules(path: Path) -> set[str]:
    """Every module of gradflow_codegen that the file imports (first part below it)."""
    package_parts = ("gradflow_codegen", *path.relative_to(PACKAGE).parent.parts)
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_parts[:len(package_parts) - node.level + 1]
                target = [*base, *(node.module.split(".") if node.module else [])]
            else:
                target = (node.module or "").split(".")
            if target[0] != "gradflow_codegen":
                continue
            if len(target) > 1:
                found.add(target[1])
            else:  # from gradflow_codegen import x / from . import x
                found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "gradflow_codegen":
                    found.add(parts[1] if len(parts) > 1 else "__init__")
    return found


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer():
    assert {top_module(path) for path in SOURCES} == set(LEVEL)


@pytest.mark.parametrize("path", SOURCES, ids=[str(p.relative_to(PACKAGE)) for p in SOURCES])
def test_imports_point_down(path):
    own = top_module(path)
    upward = sorted(module for module in imported_modules(path) - {own}
                    if LEVEL.get(module, -1) > LEVEL[own])
    assert not upward, (f"{path.relative_to(ROOT)} ({LAYERS[LEVEL[own]][0]}) imports "
                        f"{upward} from a higher layer")
    if own == "runtime":
        assert imported_modules(path) <= {"runtime"}, "the runtime imports the generator"


def test_the_checker_sees_function_level_and_relative_imports():
    module = PACKAGE / "runtime" / "library.py"
    assert imported_modules(module) == set()
    assert "runtime" in imported_modules(PACKAGE / "runtime" / "core.py")
    assert {"codegen", "studies"} <= imported_modules(PACKAGE / "studies" / "sweep.py")
    assert "analysis" in imported_modules(PACKAGE / "studies" / "metrics.py")
    assert "cli" not in imported_modules(PACKAGE / "codegen" / "emit.py")


#: The largest module and function (or method) the codebase allows, in lines (a function's
#: docstring not counted: its parameters, returns, raises and examples are documentation).
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60


def _function_lines(node) -> int:
    lines = node.end_lineno - node.lineno + 1
    first = node.body[0] if node.body else None
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
            and isinstance(first.value.value, str):
        lines -= first.end_lineno - first.lineno + 1
    return lines


@pytest.mark.parametrize("path", SOURCES, ids=[str(p.relative_to(PACKAGE)) for p in SOURCES])
def test_modules_and_functions_are_small(path):
    text = path.read_text(encoding="utf-8")
    assert text.count("\n") <= MAX_MODULE_LINES, f"{path.name} has {text.count(chr(10))} lines"
    long = [(node.name, _function_lines(node)) for node in ast.walk(ast.parse(text))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and _function_lines(node) > MAX_FUNCTION_LINES]
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: {long}"
