"""The folders show the pipeline and the imports run one way, checked on the module graph
(tests/module_graph.py): every import statement (module level or inside a function)
resolved to the module it loads, which must exist; each module imports only its own layer
and the layers below; the runtime that is copied into each package imports nothing of the
generator; no group of modules imports itself round (function-level imports included;
``if TYPE_CHECKING:`` blocks do not run and are not counted); code is loaded dynamically
(importlib, ``__import__``) only by the one loader of generated packages; and every module
and function stays small enough to read in one sitting."""

from __future__ import annotations

import ast
import shutil
import subprocess
from pathlib import Path

import pytest

from .conftest import PYTHON, ROOT, clean_env
from .module_graph import Graph

PACKAGE = ROOT / "gradflow_codegen"

#: The pipeline's layers, lowest first: what every package runs, the helpers all stages
#: share, then model file -> Model -> Derivation -> CasADi functions -> package on disk, then
#: what uses packages, then the command line and the package's front door. Each is a folder
#: of gradflow_codegen (or a few top-level helper modules).
LAYERS = (
    ("runtime", {"runtime"}),
    ("shared helpers", {"errors", "version", "budget", "translate", "maps", "scratch",
                        "extras"}),
    ("front end", {"frontend"}),
    ("derivation", {"derivation"}),
    ("code generation", {"codegen"}),
    ("analysis", {"analysis"}),
    ("studies and figures", {"studies", "viz"}),
    ("command line and package", {"cli", "__init__"}),
)
LEVEL = {part: level for level, (_, parts) in enumerate(LAYERS) for part in parts}
#: The modules that load generated packages' code (the one place importlib imports code).
LOADERS = {"gradflow_codegen.codegen.pipeline", "gradflow_codegen.codegen.trust"}


def layer(module: str) -> str:
    """The part of a dotted module name that names its layer (``__init__``: the package)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def violations(root: Path) -> list[str]:
    """Everything the layer contract refuses in the package at ``root``."""
    graph = Graph(root)
    found = [f"{p.module}:{p.line}: {p.what}" for p in graph.problems]
    for edge in graph.imports:
        source, target = layer(edge.source), layer(edge.target)
        if source not in LEVEL:
            found.append(f"{edge.source}: no layer (add it to LAYERS)")
        elif LEVEL[target] > LEVEL[source]:  # the runtime is lowest: it imports only itself
            found.append(f"{edge.source}:{edge.line}: imports {edge.target} from a higher "
                         f"layer ({LAYERS[LEVEL[target]][0]})")
    for module, lines in graph.loaders.items():
        if module not in LOADERS:
            found.append(f"{module}:{lines[0]}: loads code through importlib or __import__ "
                         "(only the package loader may)")
    found += [f"an import cycle: {' -> '.join(group)}" for group in graph.cycles()]
    return found


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_importing_the_tool_to_load_a_model_does_not_load_casadi():
    script = ("import sys, gradflow_codegen as g\n"
              "assert 'sympy' not in sys.modules and 'numpy' not in sys.modules\n"
              "g.load_model('models/unicycle_stabilize.yaml')\n"
              "assert 'casadi' not in sys.modules, 'casadi loaded'\n"
              "g.compile_model\n"
              "assert 'casadi' not in sys.modules, 'the pipeline loaded casadi'\n"
              "g.build_functions\n"
              "assert 'casadi' in sys.modules\n")
    result = subprocess.run([PYTHON, "-c", script], capture_output=True, text=True, cwd=ROOT,
                            env=clean_env(), timeout=120)
    assert result.returncode == 0, result.stderr


def test_every_module_has_a_layer():
    assert {layer(name) for name in Graph(PACKAGE).modules} == set(LEVEL)


def test_the_package_keeps_the_layer_contract():
    assert violations(PACKAGE) == []


@pytest.mark.parametrize("path, line, found", [
    ("frontend/model.py", "from gradflow_codegen import compile_model",
     "imports gradflow_codegen from a higher layer"),
    ("frontend/model.py", "def late():\n    from ..codegen import emit",
     "imports gradflow_codegen.codegen.emit from a higher layer"),
    ("runtime/core.py", "import importlib\nimportlib.import_module('gradflow_codegen.cli')",
     "loads code through importlib"),
    ("runtime/core.py", "from importlib import import_module as load\nload('x')",
     "loads code through importlib"),
    ("derivation/basis.py", "helper = __import__('gradflow_codegen.viz')",
     "loads code through importlib or __import__"),
    ("runtime/core.py", "from ..frontend import model",
     "imports gradflow_codegen.frontend.model from a higher layer (front end)"),
    ("frontend/model.py", "from gradflow_codegen.frontend.nothing_here import x",
     "imports gradflow_codegen.frontend.nothing_here, which is not a module"),
    ("frontend/model.py", "import gradflow_codegen.nothing_here",
     "imports gradflow_codegen.nothing_here, which is not a module"),
    ("derivation/screen.py", "def late():\n    from . import basis",
     "an import cycle"),
])
def test_a_broken_contract_is_found_in_a_scratch_copy(tmp_path, path, line, found):
    """The reviewer's bypasses, added to a copy of the package, are each caught."""
    copy = tmp_path / "gradflow_codegen"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "c"))
    target = copy / path
    target.write_text(target.read_text(encoding="utf-8") + "\n\n" + line + "\n")
    assert any(found in problem for problem in violations(copy)), violations(copy)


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


def test_a_cache_hit_loads_no_sympy(tmp_path):
    """compile_model on a model file whose bytes this cache built a current package from
    imports that package without loading the model (no sympy); other bytes are loaded."""
    model = tmp_path / "unicycle.yaml"
    model.write_text((ROOT / "models" / "unicycle_stabilize.yaml").read_text())
    env = {**clean_env(), "GRADFLOW_CACHE": str(tmp_path / "cache")}
    script = ("import sys, gradflow_codegen as g\n"
              f"package = g.compile_model({str(model)!r})\n"
              "package.simulate(t_final=0.2)\n"
              "print('sympy' in sys.modules)\n")

    def run():
        result = subprocess.run([PYTHON, "-c", script], capture_output=True, text=True,
                                cwd=ROOT, env=env, timeout=300)
        assert result.returncode == 0, result.stderr
        return result.stdout.split()[-1]

    assert run() == "True"    # built: the model was loaded
    assert run() == "False"   # the same bytes: the package alone
    model.write_text(model.read_text() + "\n# the same model, other bytes\n")
    assert run() == "True"    # other bytes: loaded (and its package reused by model hash)
    assert run() == "False"
    entries = list((tmp_path / "cache" / "sources").iterdir())
    assert len(entries) == 2 and all(entry.stat().st_mode & 0o077 == 0 for entry in entries)
    entries[0].write_text("0123456789abcdef/unicycle_stabilize\n" + "0" * 64 + "\n")
    entries[1].write_text("garbage")  # neither entry names a current package: loaded again
    assert run() == "True"
