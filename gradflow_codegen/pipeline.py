"""The stages chained: model file -> generated package, and loading that package."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

from .emit import EmitResult, emit_package, reused_package
from .model import Model, load_model


def generate(model_path: str, outdir: str | os.PathLike = "build") -> tuple[Model, EmitResult]:
    """Load, derive, build and emit; reuses an unchanged package without deriving again."""
    model = load_model(model_path)
    return model, generate_model(model, outdir)


def generate_model(model: Model, outdir: str | os.PathLike = "build") -> EmitResult:
    """Derive, build and emit a loaded model (or reuse its unchanged package)."""
    reused = reused_package(model, outdir)
    if reused is not None:
        return reused
    from .budget import stage
    from .derive import derive
    from .functions import build_functions

    derivation = derive(model)
    with stage("the CasADi functions (translation and differentiation)"):
        functions = build_functions(derivation)
    return emit_package(derivation, functions, outdir)


def import_package(path: str | os.PathLike) -> ModuleType:
    """Import a generated package from its folder (registered under its own name)."""
    path = Path(path).resolve()
    name = path.name
    spec = importlib.util.spec_from_file_location(name, path / "__init__.py",
                                                  submodule_search_locations=[str(path)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module
