"""The stages chained: model file -> generated package, loading that package, and the
per-user cache that :func:`compile_model` (and ``sweep``) generate into."""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
import tempfile
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from ..errors import UsageError
from ..runtime.manifest import read_capped
from .files import RUNTIME_FOLDER
from .trust import SourceLoader, private_folder, source_finder, untrusted

if TYPE_CHECKING:
    from ..frontend.model import Model
    from .emit import EmitResult

# The model, the derivation and the code generator (sympy, CasADi) are imported by the
# functions that need them: a cache hit of compile_model loads neither (docs/python.md).


def generate(model_path: str, outdir: str | os.PathLike = "build") -> tuple[Model, EmitResult]:
    """Load, derive, build and emit; reuses an unchanged package without deriving again.

    Parameters
    ----------
    model_path : str
        The model file.
    outdir : str or PathLike
        The folder that gets ``<name>/`` (created if missing).

    Returns
    -------
    (Model, EmitResult)
        The loaded model and what was emitted (``.path``: the package's folder).

    Raises
    ------
    ModelError
        A bad model file (naming the file, the line and the field).
    UsageError
        An output folder that cannot be used (a foreign package, a link, not writable).
    CompileError, BudgetExceeded
        The C compiler failed, or a stage ran out of its time budget.
    """
    from ..frontend.model import load_model

    model = load_model(model_path)
    return model, generate_model(model, outdir)


def generate_model(model: Model, outdir: str | os.PathLike = "build",
                   derivation=None) -> EmitResult:
    """Derive, build and emit a loaded model (or reuse its unchanged package).

    Parameters
    ----------
    model : Model
    outdir : str or PathLike
        The folder that gets ``<name>/``.
    derivation : Derivation, optional
        A caller that derived the model already passes it: the model is not derived twice.

    Returns
    -------
    EmitResult

    Raises
    ------
    UsageError, CompileError, BudgetExceeded
        As :func:`generate`.
    """
    from .emit import emit_package, reused_package

    reused = reused_package(model, outdir)
    if reused is not None:
        return reused
    from ..budget import stage
    from ..derivation.derive import derive
    from .functions import build_functions

    derivation = derive(model) if derivation is None else derivation
    with stage("the CasADi functions (translation and differentiation)"):
        functions = build_functions(derivation)
    return emit_package(derivation, functions, outdir)


def package_substeps(model: Model, outdir: str | os.PathLike = "build"):
    """(substeps, derivation): the RK4 steps per interval the model's package runs (the
    model's own, else the package's rule for its fastest dither tone), for the checks made
    before anything is generated. The derivation is the one made to learn it (None when the
    model gives substeps or its package in OUTDIR is current): pass it on to
    :func:`generate_model`, which then does not derive again."""
    from .emit import reused_package

    if model.simulation.substeps is not None:
        return model.simulation.substeps, None
    reused = reused_package(model, outdir)
    if reused is not None:
        from ..runtime.spec import ControllerSpec

        return ControllerSpec.load(reused.path).simulation["substeps"], None
    from ..derivation.derive import derive

    derivation = derive(model)
    return derivation.substeps, derivation


def import_package(path: str | os.PathLike) -> ModuleType:
    """Import a generated package from its folder, registered under its own name.

    It is imported from its sources: a ``__pycache__`` in it is neither read nor written.

    Parameters
    ----------
    path : str or PathLike
        The package's folder (``EmitResult.path``).

    Returns
    -------
    module
        The package (``simulate``, ``SampledController``, ``coefficients`` ...).

    Raises
    ------
    ImportError
        When this user did not build what the folder holds: files that differ from the
        package's manifest, a folder another user owns or can write (see :mod:`.trust`).
    """
    from .cache import manifest_holds

    path = Path(path)
    reason = untrusted(path) if path.is_dir() else f"{path} is not a folder"
    if reason is None and not manifest_holds(path):  # before any of its code runs
        reason = "its files differ from its manifest (manifest.sha256): regenerate it"
    if reason is not None:
        raise ImportError(f"not importing {path}: {reason}")
    path = path.resolve()
    name = path.name
    for folder in (path, path / RUNTIME_FOLDER):
        sys.path_importer_cache[str(folder)] = source_finder(folder)
    init = str(path / "__init__.py")
    spec = importlib.util.spec_from_file_location(name, init, loader=SourceLoader(name, init),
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
    """The per-user package cache.

    Returns
    -------
    Path
        ``$GRADFLOW_CACHE``, else ``$XDG_CACHE_HOME/gradflow-codegen``, else
        ``~/.cache/gradflow-codegen``. A model's package goes to ``<cache>/<hash prefix>/<name>``
        (:func:`cached_outdir`), so two models of one name never share a folder.
    """
    chosen = os.environ.get("GRADFLOW_CACHE")
    if chosen:
        return Path(chosen)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gradflow-codegen"


def cache_location(model: Model) -> Path:
    """The cache folder that gets ``<name>/`` for this model, whether or not it exists yet
    (:func:`cached_outdir` makes it)."""
    return cache_folder() / model.hash[:16]


def cached_outdir(model: Model) -> Path:
    """The cache folder that gets ``<name>/`` for this model, made if missing. The cache and
    its entries are private (0700): a cache that another user owns or can open is refused
    (UsageError naming GRADFLOW_CACHE), never used."""
    cache = cache_folder()
    folder = cache_location(model)
    for entry in (cache, folder):
        try:
            entry.mkdir(mode=0o700, parents=True, exist_ok=True)
            reason = private_folder(entry)
        except OSError as error:
            raise UsageError(f"cannot use the package cache {entry}: {error.strerror}",
                             field="GRADFLOW_CACHE") from None
        if reason is not None:
            raise UsageError(f"the package cache is not private: {reason}",
                             field="GRADFLOW_CACHE")
    return folder


def compile_model(model_or_path, outdir=None) -> ModuleType:
    """Generate (or reuse) the package of a Model or a model file and import it.

    Parameters
    ----------
    model_or_path : Model, str or PathLike
        A model, or a model file's path.
    outdir : str or PathLike, optional
        The folder that gets ``<name>/``. By default the per-user cache
        (:func:`cached_outdir`), keyed like every package: a changed model, tool or compiler
        rebuilds it. A model file whose bytes this cache built a current package from is
        not loaded at all (no sympy, no CasADi before the package's own): the start costs
        about what importing the package does.

    Returns
    -------
    module
        The imported package.

    Raises
    ------
    ModelError
        A bad model file, or something that is neither a Model nor a path.
    UsageError
        A cache that is not private, or an output folder that cannot be used.
    CompileError, BudgetExceeded
        As :func:`generate`.

    Examples
    --------
    >>> import gradflow_codegen
    >>> unicycle = gradflow_codegen.compile_model("models/unicycle_stabilize.yaml")  # doctest: +SKIP
    >>> unicycle.simulate(mode="pi").x[-1].round(3)  # doctest: +SKIP
    array([ 1.   , -1.   ,  3.142])
    """
    raw = None
    if isinstance(model_or_path, (str, os.PathLike)) and outdir is None:
        raw = _model_bytes(os.fspath(model_or_path))
        module = _cached_by_source(raw) if raw is not None else None
        if module is not None:
            return module
    from ..frontend.model import as_model

    chosen = as_model(model_or_path)
    folder = Path(outdir) if outdir is not None else cached_outdir(chosen)
    module = import_package(generate_model(chosen, folder).path)
    if raw is not None:
        _remember_source(raw, chosen)
    return module


#: The source index's entries: <cache>/sources/<sha256 of a model file's bytes>, holding
#: "<hash prefix>/<name>" and the model hash of the package built from those bytes.
SOURCES = "sources"
_ENTRY = re.compile(r"([0-9a-f]{16})/([A-Za-z_][A-Za-z0-9_]*)\n([0-9a-f]{64})\n")


def _model_bytes(path: str) -> bytes | None:
    """The model file's bytes (None when unreadable or too large: the model loader then
    says why)."""
    from ..frontend.sizes import MAX_FILE_BYTES

    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError:
        return None
    return raw if len(raw) <= MAX_FILE_BYTES else None


def _cached_by_source(raw: bytes) -> ModuleType | None:
    """The cached package this cache built from a model file of exactly these bytes, still
    current for this tool and compiler (its build key and manifest), imported without
    loading the model: no sympy and no CasADi. None when there is none (a model file holds
    the whole model: the bytes decide it)."""
    cache = cache_folder()
    try:
        match = _ENTRY.fullmatch(read_capped(cache / SOURCES / hashlib.sha256(raw).hexdigest(),
                                             256).decode())
    except (OSError, ValueError):
        return None
    if match is None:
        return None
    from .cache import package_is_current

    prefix, name, model_hash = match.groups()
    outdir = cache / prefix
    if any(private_folder(entry) is not None for entry in (cache, cache / SOURCES, outdir)) \
            or not package_is_current(outdir, name, model_hash):
        return None
    try:
        return import_package(outdir / name)
    except ImportError:
        return None


def _remember_source(raw: bytes, model: Model) -> None:
    """Record which cached package these model bytes made (atomically; a cache that cannot
    be written is only slower next time)."""
    folder = cache_folder() / SOURCES
    entry = f"{model.hash[:16]}/{model.name}\n{model.hash}\n"
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        if private_folder(folder) is not None:
            return
        handle, temporary = tempfile.mkstemp(dir=folder, prefix=".entry-")
    except OSError:
        return
    try:
        with os.fdopen(handle, "w") as stream:
            stream.write(entry)
        os.replace(temporary, folder / hashlib.sha256(raw).hexdigest())
    except OSError:
        Path(temporary).unlink(missing_ok=True)
