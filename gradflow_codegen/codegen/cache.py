"""What a package is reused on: its build key (everything that shapes its files) and a
manifest of every file's digest, so that a changed tool, flag or compiler, or a damaged file,
makes it be rebuilt."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from ..runtime.manifest import MANIFEST_FILE, file_digest, listed_digests, read_capped
from ..version import __version__
from . import compiler
from .files import BUILD_KEY_FILE, PACKAGE, RUNTIME_FOLDER, library_name, template_folder
from .trust import untrusted

#: What shapes a package's files, below PACKAGE (the build key hashes these sources with the
#: templates): the front end, the derivation, code generation, the runtime and the
#: translator; not the command line, analysis, studies or figures.
OUTPUT_SOURCES = ("frontend", "derivation", "codegen", "runtime", "translate.py")


def build_key(model_hash: str) -> str:
    """What a package is reused on: everything that shapes it. The model hash, the tool's
    version, a hash of the sources that shape the output (:data:`OUTPUT_SOURCES` and the
    templates), the CasADi version, the compile flags (libmvec's among them) and the
    compiler's identity and version."""
    found = compiler.find_compiler()
    identity = compiler.compiler_identity(found)
    vector = compiler.vector_math_flags(found)
    digest = hashlib.sha256(
        f"{model_hash}\ngradflow-codegen {__version__}\ncasadi {_casadi_version()}\n"
        f"flags {' '.join(compiler.COMPILE_FLAGS)} {' '.join(vector[0] + vector[1])}\n"
        f"large units {compiler.LARGE_SOURCE_BYTES} {compiler.LARGE_SOURCE_FLAG}\n"
        f"compiler {identity}\n".encode())
    digest.update(generator_digest())
    return digest.hexdigest()


def _casadi_version() -> str:
    """The CasADi the packages run (imported here, not at the module's import: the package
    a cache hit imports loads it anyway)."""
    import casadi

    return casadi.__version__


def generator_digest() -> bytes:
    """SHA-256 over the sources that shape a package (the runtime's static C included) and
    the templates (by name and content)."""
    digest = hashlib.sha256()
    sources = []
    for name in OUTPUT_SOURCES:
        entry = PACKAGE / name
        sources += sorted(path for path in entry.rglob("*") if path.suffix in (".py", ".c", ".h")
                          and "__pycache__" not in path.parts) if entry.is_dir() else [entry]
    templates = sorted((entry for entry in template_folder().iterdir()
                        if entry.name.endswith(".j2")), key=lambda entry: entry.name)
    for entry in sources:
        name = entry.relative_to(PACKAGE).as_posix()
        digest.update(name.encode() + b"\0" + entry.read_bytes() + b"\0")
    for entry in templates:
        digest.update(entry.name.encode() + b"\0" + entry.read_bytes() + b"\0")
    return digest.digest()


def package_is_current(outdir: str | os.PathLike, name: str, model_hash: str,
                       key: str | None = None) -> bool:
    """True when OUTDIR/<name> holds a finished package of this exact model, tool and
    templates (and its library, unless there is no compiler to make one). ``key``: the
    model's build key, when the caller has it already."""
    target = Path(outdir) / name
    if not target.is_dir() or untrusted(target) is not None:
        return False
    try:
        stored = read_capped(target / BUILD_KEY_FILE, 1024).decode().strip()
    except (OSError, ValueError):
        return False
    key = build_key(model_hash) if key is None else key
    return stored == key and manifest_holds(target) \
        and ((target / library_name(name, key)).exists() or compiler.find_compiler() is None)


def write_manifest(folder: Path) -> None:
    lines = [f"{file_digest(path)}  {path.relative_to(folder).as_posix()}"
             for path in sorted(folder.rglob("*")) if path.is_file() and path.name != MANIFEST_FILE]
    (folder / MANIFEST_FILE).write_text("\n".join(lines) + "\n")


def manifest_holds(folder: Path) -> bool:
    """Every file in the manifest has its digest, and no other file is there (bytecode
    caches aside: packages are imported from source)."""
    try:
        listed = listed_digests(folder)
    except (OSError, ValueError):
        return False
    present = {path.relative_to(folder).as_posix() for path in folder.rglob("*")
               if path.is_file() and path.name != MANIFEST_FILE
               and "__pycache__" not in path.relative_to(folder).parts}
    try:
        return bool(listed) and present == set(listed) \
            and (folder / RUNTIME_FOLDER / "__init__.py").exists() \
            and all(file_digest(folder / relative) == digest
                    for relative, digest in listed.items())
    except OSError:
        return False
