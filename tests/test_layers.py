"""The imports run one way: each module imports only its own layer and the layers below
(every import statement counts, at module level or inside a function), and the runtime that
is copied into each package imports nothing of the generator."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from .conftest import ROOT

PACKAGE = ROOT / "gradflow_codegen"

#: The pipeline's layers, lowest first: model file -> Model -> Derivation -> CasADi
#: functions -> package on disk, then what uses packages, then the front ends.
LAYERS = (
    ("runtime", {"runtime"}),
    ("front end", {"errors", "version", "budget", "yamlsafe", "expressions", "reader",
                   "schema", "translate", "obstacles", "sugar", "model", "python_api"}),
    ("derivation", {"numeric", "basis", "derive"}),
    ("code generation", {"functions", "emit", "pipeline"}),
    ("analysis", {"check", "report", "feasibility", "maps"}),
    ("studies and figures", {"studies", "plot", "animate"}),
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
    assert {"pipeline", "feasibility"} <= imported_modules(PACKAGE / "studies.py")
    assert "cli" not in imported_modules(PACKAGE / "emit.py")
