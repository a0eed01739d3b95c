"""The stages chained: model file -> generated package, loading that package, and the
per-user cache that :func:`compile_model` (and ``sweep``) generate into."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

from ..errors import ModelError
from ..frontend.expressions import describe
from ..frontend.model import Model, load_model
from .emit import EmitResult, emit_package, reused_package


def generate(model_path: str, outdir: str | os.PathLike = "build") -> tuple[Model, EmitResult]:
    """Load, derive, build and emit; reuses an unchanged package without deriving again."""
    model = load_model(model_path)
    return model, generate_model(model, outdir)


def generate_model(model: Model, outdir: str | os.PathLike = "build") -> EmitResult:
    """Derive, build and emit a loaded model (or reuse its unchanged package)."""
    reused = reused_package(model, outdir)
    if reused is not None:
        return reused
    from ..budget import stage
    from ..derivation.derive import derive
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


def cache_folder() -> Path:
    """The per-user package cache: $GRADFLOW_CACHE, else $XDG_CACHE_HOME/gradflow-codegen,
    else ~/.cache/gradflow-codegen. A model's package goes to ``<cache>/<hash prefix>/<name>``
    (:func:`cached_outdir`), so two models of one name never share a folder."""
    chosen = os.environ.get("GRADFLOW_CACHE")
    if chosen:
        return Path(chosen)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gradflow-codegen"


def cached_outdir(model: Model) -> Path:
    """The cache folder that gets ``<name>/`` for this model (made if missing)."""
    folder = cache_folder() / model.hash[:16]
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def compile_model(model_or_path, outdir=None) -> ModuleType:
    """Generate (or reuse) the package of a Model or a model file and import it.

    By default the package goes to the per-user cache (:func:`cached_outdir`), keyed like
    every package (a changed model, tool or compiler rebuilds it); ``outdir`` chooses the
    folder that gets ``<name>/``.
    """
    if isinstance(model_or_path, Model):
        chosen = model_or_path
    elif isinstance(model_or_path, (str, os.PathLike)):
        chosen = load_model(os.fspath(model_or_path))
    else:
        raise ModelError(f"expected a Model or a model file's path, got {describe(model_or_path)}")
    folder = Path(outdir) if outdir is not None else cached_outdir(chosen)
    return import_package(generate_model(chosen, folder).path)
