"""The files of a generated package, by name: what the code generator writes, the cache
checks and the runtime loads."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..runtime import manifest

#: gradflow_codegen's folder.
PACKAGE = Path(__file__).resolve().parent.parent
#: The static C sources every package compiles against its generated <name>_model.h.
STATIC_C = PACKAGE / "runtime" / "c"

HASH_FILE = "model.sha256"
MODEL_FILE = "model.json"
#: The cache key: the model hash plus everything else that shapes the package.
BUILD_KEY_FILE = "build.key"
#: The package's runtime: gradflow_codegen/runtime/, copied whole into this subfolder.
RUNTIME_FOLDER = "_runtime"
#: SHA-256 of every file of a finished package (the library included), one line per file:
#: a package with a deleted or truncated file is not reused (runtime/manifest.py reads it).
MANIFEST_FILE = manifest.MANIFEST_FILE


def library_name(name: str, key: str) -> str:
    """The compiled library's file name: it carries the build key, so that a process that
    read one build's ``__init__`` cannot load another build's library (a regeneration in
    between) without noticing: the name it looks for is not there."""
    return f"lib{name}-{key[:16]}.so"


def c_sources(name: str) -> list[str]:
    """The translation units of a package's library, in compile order: CasADi's code of the
    model functions Python and the loop call, the batch's lane kernel, and the controller
    with the loop (which includes ``<name>_controller.c``, the firmware's unit, and the
    static sources)."""
    return [f"{name}_casadi.c", f"{name}_lanes.c", f"{name}.c"]


def template_folder():
    """The templates: installed as ``gradflow_codegen.templates`` (pyproject maps the top-level
    ``templates/`` there), or ``templates/`` beside the package in a source checkout."""
    try:
        return resources.files("gradflow_codegen.templates")
    except ModuleNotFoundError:
        return PACKAGE.parent / "templates"
