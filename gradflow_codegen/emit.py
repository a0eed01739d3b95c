"""Emit stage: CasADi functions -> the generated package on disk.

The only stage that touches the disk. The package is rendered and compiled in a private
temporary folder next to the target and then swapped in atomically (``renameat2`` with
``RENAME_EXCHANGE`` where the kernel has it), under a lock, so that a failure, a kill or a
concurrent run never leaves a half-written package where a finished one was. A package
whose stored model hash matches is reused without recompiling.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import functools
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import casadi
import jinja2

from .basis import entry_degree, entry_inputs
from .derive import Derivation
from .budget import compile_seconds, stage
from .errors import BudgetExceeded, CompileError, ModelError, UsageError
from .functions import CONTROLLER_FUNCTIONS, FUNCTION_NAMES, PYTHON_FUNCTIONS, Functions
from .runtime import constants
from .version import __version__

HASH_FILE = "model.sha256"
MODEL_FILE = "model.json"
#: The cache key: the model hash plus everything else that shapes the package.
BUILD_KEY_FILE = "build.key"
COMPILE_FLAGS = ("-O3", "-fPIC", "-shared", "-std=c99", "-pthread")
#: C files larger than this (big obstacle maps) are compiled at ``-O1``: their straight-line
#: arithmetic gains little from -O2/-O3, whose time and memory grow faster than the file
#: (1,000 disks: 24 s and 1.1 GB per file at -O2, 11 s and 0.5 GB at -O1).
LARGE_SOURCE_BYTES = 256 * 1024
LARGE_SOURCE_FLAG = "-O1"
#: The package's runtime: gradflow_codegen/runtime/, copied whole into this subfolder.
RUNTIME_FOLDER = "_runtime"
#: The generator's modules whose code shapes a package's files (the build key hashes them
#: with the templates and the runtime); the command line, plots, studies and analysis do not.
OUTPUT_MODULES = ("basis.py", "derive.py", "emit.py", "expressions.py", "functions.py",
                  "model.py", "numeric.py", "obstacles.py", "reader.py", "schema.py",
                  "sugar.py", "translate.py", "yamlsafe.py")


@dataclass(frozen=True)
class EmitResult:
    """What :func:`emit_package` made (or found already made)."""

    path: Path
    files: tuple[str, ...]
    cached: bool
    compiled: bool
    seconds: float
    note: str = ""


def template_folder():
    """The templates: installed as ``gradflow_codegen.templates`` (pyproject maps the top-level
    ``templates/`` there), or ``templates/`` beside the package in a source checkout."""
    try:
        return resources.files("gradflow_codegen.templates")
    except ModuleNotFoundError:
        return Path(__file__).resolve().parent.parent / "templates"


def template_environment() -> jinja2.Environment:
    """Jinja2 over the packaged templates, strict about undefined values."""
    folder = template_folder()
    environment = jinja2.Environment(
        loader=jinja2.FunctionLoader(lambda name: (folder / name).read_text(encoding="utf-8")),
        undefined=jinja2.StrictUndefined, keep_trailing_newline=True, autoescape=False)
    environment.filters["pyrepr"] = repr
    environment.filters["c_double"] = c_double
    return environment


def c_double(value: float) -> str:
    """A C literal of the double ``value``, exact (Python's repr round-trips)."""
    text = repr(float(value))
    return text if any(sign in text for sign in ".en") else text + ".0"


def c_literal(value) -> str:
    """A C literal: ints as ints (array sizes, codes), floats exactly."""
    return str(value) if isinstance(value, int) else c_double(value)


def build_key(model_hash: str) -> str:
    """What a package is reused on: everything that shapes it. The model hash, the tool's
    version, a hash of the sources that shape the output (:data:`OUTPUT_MODULES`, the
    runtime, the templates), the CasADi version, the compile flags and the compiler's
    identity and version."""
    digest = hashlib.sha256(f"{model_hash}\ngradflow-codegen {__version__}\n"
                            f"casadi {casadi.__version__}\nflags {' '.join(COMPILE_FLAGS)}\n"
                            f"large {LARGE_SOURCE_BYTES} {LARGE_SOURCE_FLAG}\n"
                            f"compiler {compiler_identity(find_compiler())}\n".encode())
    digest.update(generator_digest())
    return digest.hexdigest()


def generator_digest() -> bytes:
    """SHA-256 over the sources that shape a package and the templates (by name and
    content)."""
    digest = hashlib.sha256()
    here = Path(__file__).resolve().parent
    sources = [here / name for name in OUTPUT_MODULES]
    runtime = sorted((here / "runtime").glob("*.py"))
    templates = sorted((entry for entry in template_folder().iterdir()
                        if entry.name.endswith(".j2")), key=lambda entry: entry.name)
    for entry in (*sources, *runtime, *templates):
        digest.update(entry.name.encode() + b"\0" + entry.read_bytes() + b"\0")
    return digest.digest()


@functools.lru_cache(maxsize=8)
def compiler_identity(compiler: str | None) -> str:
    """The compiler's resolved path and its ``--version`` text ("none" without one)."""
    if compiler is None:
        return "none"
    try:
        result = subprocess.run([compiler, "--version"], capture_output=True, text=True,
                                timeout=30)
        version = (result.stdout or result.stderr).strip()
    except (OSError, subprocess.SubprocessError) as error:
        version = f"unknown ({type(error).__name__})"
    return f"{os.path.realpath(compiler)}\n{version}"


def package_is_current(outdir: str | os.PathLike, name: str, model_hash: str,
                       key: str | None = None) -> bool:
    """True when OUTDIR/<name> holds a finished package of this exact model, tool and
    templates (and its library, unless there is no compiler to make one). ``key``: the
    model's build key, when the caller has it already."""
    target = Path(outdir) / name
    try:
        stored = (target / BUILD_KEY_FILE).read_text().strip()
    except OSError:
        return False
    key = build_key(model_hash) if key is None else key
    return stored == key and _manifest_holds(target) \
        and ((target / library_name(name, key)).exists() or find_compiler() is None)


#: SHA-256 of every file of a finished package (the library included), one line per file:
#: a package with a deleted or truncated file is not reused.
MANIFEST_FILE = "manifest.sha256"


def _write_manifest(folder: Path) -> None:
    lines = [f"{_file_digest(path)}  {path.relative_to(folder).as_posix()}"
             for path in sorted(folder.rglob("*")) if path.is_file() and path.name != MANIFEST_FILE]
    (folder / MANIFEST_FILE).write_text("\n".join(lines) + "\n")


def _manifest_holds(folder: Path) -> bool:
    try:
        lines = (folder / MANIFEST_FILE).read_text().splitlines()
        return bool(lines) and (folder / RUNTIME_FOLDER / "__init__.py").exists() and all(
            _file_digest(folder / relative) == digest
            for digest, relative in (line.split("  ", 1) for line in lines))
    except (OSError, ValueError):
        return False


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def library_name(name: str, key: str) -> str:
    """The compiled library's file name: it carries the build key, so that a process that
    read one build's ``__init__`` cannot load another build's library (a regeneration in
    between) without noticing: the name it looks for is not there."""
    return f"lib{name}-{key[:16]}.so"


def find_compiler() -> str | None:
    """The C compiler: $CC if set (and found), else cc or gcc on the PATH."""
    chosen = os.environ.get("CC")
    if chosen:
        return shutil.which(chosen)
    return shutil.which("cc") or shutil.which("gcc")


def render_sources(derivation: Derivation, functions: Functions) -> dict[str, bytes]:
    """Every source file of the package, by name (pure: nothing is written)."""
    model, basis = derivation.model, derivation.basis
    name = model.name
    simulation = [short for short in FUNCTION_NAMES if short not in CONTROLLER_FUNCTIONS]
    casadi_c, casadi_h = _casadi_code(name, [functions[short] for short in simulation])
    controller_c, _ = _casadi_code(f"{name}_controller",
                                   [functions[short] for short in CONTROLLER_FUNCTIONS])
    environment = template_environment()
    values = _loop_values(derivation, functions)
    key = build_key(model.hash)
    loop_header = environment.get_template("loop.h.j2").render(values)
    loop_c = environment.get_template("loop.c.j2").render(values)
    init = environment.get_template("package_init.py.j2").render(
        name=name, version=__version__, description=_docstring_safe(model.description or ""),
        states=list(model.states), controls=list(model.controls), time=model.time,
        parameters=dict(model.parameters), basis=basis.names(model.controls),
        gamma=model.gamma, epsilon=model.epsilon,
        simulation={"x0": list(model.x0), "t0": model.t0, "t_final": model.t_final,
                    "substeps": model.substeps},
        s1=tuple(basis.fields), kappa=tuple(basis.kappa),
        brackets=tuple(entry_inputs(entry)[:2] for entry in basis.brackets),
        degrees=tuple(values["degrees"]), signs=tuple(values["signs"]),
        model_hash=model.hash, library=library_name(name, key), function_names=PYTHON_FUNCTIONS,
        build_key=key,
        limits=dict(model.limits), angles=list(model.angles),
        target=None if model.target is None else list(model.target_values),
        has_feedforward=values["has_feedforward"], angle_indices=tuple(values["angles"]))
    normalized = {"tool": f"gradflow-codegen {__version__}", "hash": model.hash,
                  "basis": basis.names(model.controls), "model": json.loads(model.normalized)}
    files = {
        "__init__.py": init.encode(),
        **runtime_sources(),
        f"{name}.c": (_quiet_unused_parameters(casadi_c) + loop_header + loop_c).encode(),
        f"{name}.h": (casadi_h + loop_header).encode(),
        f"{name}_controller.c": environment.get_template("controller.c.j2").render(
            values, casadi=_quiet_unused_parameters(controller_c)).encode(),
        f"{name}_controller.h": environment.get_template("controller.h.j2").render(
            values).encode(),
        MODEL_FILE: (json.dumps(normalized, indent=2, sort_keys=False) + "\n").encode(),
        HASH_FILE: (model.hash + "\n").encode(),
        BUILD_KEY_FILE: (key + "\n").encode(),
    }
    files.update(_serialized(functions))
    return files


def c_sources(name: str) -> list[str]:
    """The C files of a package's library, in compile order."""
    return [f"{name}.c", f"{name}_controller.c"]


def _casadi_code(file_stem: str, functions: list) -> tuple[str, str]:
    """CasADi's generated C and header of these functions (their names are their own; the
    file stem prefixes CasADi's internal symbols)."""
    with tempfile.TemporaryDirectory(prefix="gradflow-casadi-") as scratch:
        generator = casadi.CodeGenerator(f"{file_stem}.c", {"with_header": True})
        for function in functions:
            generator.add(function)
        generator.generate(scratch + os.sep)
        return (Path(scratch, f"{file_stem}.c").read_text(),
                Path(scratch, f"{file_stem}.h").read_text())


def _serialized(functions: Functions) -> dict[str, bytes]:
    """The functions Python calls, serialized (for a package without a compiled library)."""
    with tempfile.TemporaryDirectory(prefix="gradflow-casadi-") as scratch:
        serialized = {}
        for short in PYTHON_FUNCTIONS:
            path = Path(scratch, f"{short}.casadi")
            functions[short].save(str(path))
            serialized[f"functions/{short}.casadi"] = path.read_bytes()
        return serialized


def _work_sizes(functions: list, prefix: str = "") -> dict:
    """The work array sizes CasADi's functions need (one padding entry: no empty arrays)."""
    return {f"{prefix}sz_arg": max(f.sz_arg() for f in functions),
            f"{prefix}sz_res": max(f.sz_res() for f in functions),
            f"{prefix}sz_iw": max(f.sz_iw() for f in functions) + 1,
            f"{prefix}sz_w": max(f.sz_w() for f in functions) + 1}


def _loop_values(derivation: Derivation, functions: Functions) -> dict:
    """The values the C templates fill in (sizes, the basis as indices, work arrays, the
    runtime's shared numbers)."""
    model, basis = derivation.model, derivation.basis
    simulation = [functions[short] for short in FUNCTION_NAMES
                  if short not in CONTROLLER_FUNCTIONS]
    return {
        "prefix": model.name, "PREFIX": model.name.upper(),
        "n": model.n, "m": model.m, "nb": len(basis.brackets),
        "n_params": len(model.parameters),
        "parameter_names": [key for key, _ in model.parameters],
        "s1": list(basis.fields), "kappa": list(basis.kappa),
        "first": [entry_inputs(entry)[0] for entry in basis.brackets],
        "second": [entry_inputs(entry)[1] for entry in basis.brackets],
        "signs": [entry_inputs(entry)[2] for entry in basis.brackets],
        "degrees": [entry_degree(entry) for entry in basis.brackets],
        "has_feedforward": any(expr != 0 for expr in model.feedforward),
        "angles": [model.states.index(name) for name in model.angles],
        "angle_names": list(model.angles),
        **_work_sizes(simulation),
        **_work_sizes([functions[short] for short in CONTROLLER_FUNCTIONS], "controller_"),
        "constants": [(name, c_literal(value)) for name, value in constants.C_CONSTANTS],
        "status_codes": constants.STATUS_CODES,
        "modes": constants.MODES, "keeps": constants.KEEP,
        "tableau": {"c": constants.DP_C, "a": constants.DP_A, "b": constants.DP_B,
                    "e": constants.DP_E},
    }


def runtime_sources() -> dict[str, bytes]:
    """gradflow_codegen/runtime/*.py, the package's ``_runtime/``."""
    folder = Path(__file__).resolve().parent / "runtime"
    return {f"{RUNTIME_FOLDER}/{path.name}": path.read_bytes()
            for path in sorted(folder.glob("*.py"))}


def _quiet_unused_parameters(casadi_c: str) -> str:
    """CasADi's function signatures have parameters that a given function may not use
    (``iw``, ``w``, ``mem``): keep -Wextra -Werror builds of the whole file clean by silencing
    only that warning, only around CasADi's part. The loop code after it is warning-free."""
    return ("#if defined(__GNUC__)\n#pragma GCC diagnostic push\n"
            "#pragma GCC diagnostic ignored \"-Wunused-parameter\"\n#endif\n"
            + casadi_c + "\n#if defined(__GNUC__)\n#pragma GCC diagnostic pop\n#endif\n")


def _docstring_safe(text: str) -> str:
    return text.strip().replace("\\", "\\\\").replace('"""', "'''")


def reused_package(model, outdir: str | os.PathLike = "build",
                   key: str | None = None) -> EmitResult | None:
    """The finished package of this exact model in OUTDIR, or None when it must be made
    (``key``: the model's build key, when the caller has it already)."""
    start = time.perf_counter()
    target = Path(outdir) / model.name
    key = build_key(model.hash) if key is None else key
    if not package_is_current(outdir, model.name, model.hash, key):
        return None
    return EmitResult(target, tuple(sorted(p.name for p in target.iterdir())), cached=True,
                      compiled=(target / library_name(model.name, key)).exists(),
                      seconds=time.perf_counter() - start)


def emit_package(derivation: Derivation, functions: Functions,
                 outdir: str | os.PathLike = "build") -> EmitResult:
    """Write, compile and atomically install OUTDIR/<name>/ (an unchanged one is reused)."""
    start = time.perf_counter()
    model = derivation.model
    outdir = Path(outdir)
    target = outdir / model.name
    key = build_key(model.hash)
    reused = reused_package(model, outdir, key)
    if reused is not None:
        return reused
    with stage("the C code"):
        sources = render_sources(derivation, functions)
    with _disk_errors(model.file, outdir):
        _prepare_outdir(outdir)
        _refuse_foreign(target)
        scratch = Path(tempfile.mkdtemp(prefix=f".{model.name}.tmp-{os.getpid()}-", dir=outdir))
        os.chmod(scratch, 0o777 & ~_umask())  # mkdtemp makes it 0700 whatever the umask
    try:
        with _disk_errors(model.file, outdir):
            for relative, content in sources.items():
                path = scratch / relative
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(content)
            compiled, note = _compile(scratch, model.name, key, model.file)
            _write_manifest(scratch)
            _install(scratch, target)
    finally:
        if scratch.exists():
            shutil.rmtree(scratch, ignore_errors=True)
    files = tuple(sorted(p.name for p in target.iterdir()))
    return EmitResult(target, files, cached=False, compiled=compiled,
                      seconds=time.perf_counter() - start, note=note)


@contextlib.contextmanager
def _disk_errors(model_file: str, outdir: Path):
    """Turn a failure to write into a UsageError naming the model file and the folder."""
    try:
        yield
    except OSError as error:
        raise UsageError(f"cannot write into the output folder {outdir}: {error.strerror}",
                         file=model_file, field="-o") from None
    except UsageError as error:
        raise error.located(file=model_file) from None


def _prepare_outdir(outdir: Path) -> None:
    if outdir.is_dir():
        if not os.access(outdir, os.W_OK | os.X_OK):
            raise UsageError(f"the output folder {outdir} is not writable", field="-o")
        return
    if outdir.exists():
        raise UsageError(f"the output path {outdir} exists and is not a folder", field="-o")
    parent = outdir.parent
    if not parent.is_dir():
        raise UsageError(f"the parent folder {parent} of the output folder does not exist",
                         field="-o")
    try:
        outdir.mkdir(exist_ok=True)
    except OSError as error:
        raise UsageError(f"cannot create the output folder {outdir}: {error.strerror}",
                         field="-o") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _refuse_foreign(target: Path) -> None:
    if target.is_symlink():
        raise UsageError(f"{target} is a symbolic link; the package must be a real folder: "
                         "remove the link or choose another -o", field="-o")
    if target.exists() and not (target / HASH_FILE).exists():
        raise UsageError(f"{target} exists and is not a package made by gradflow-codegen; "
                         "move it away or choose another -o", field="-o")


def _compile(folder: Path, name: str, key: str, model_file: str) -> tuple[bool, str]:
    compiler = find_compiler()
    if compiler is None:
        return False, ("no C compiler found ($CC, cc, gcc): the package has its model "
                       "functions but cannot simulate or control until one is installed "
                       "and the package is generated again")
    seconds = compile_seconds()
    try:
        with stage("compiling the C code"):
            result = _run_compiler(compiler, folder, name, key, seconds)
    except subprocess.TimeoutExpired:
        raise BudgetExceeded(ModelError(
            f"the C compiler ran longer than {seconds:g} s (set GRADFLOW_COMPILE_SECONDS or "
            "GRADFLOW_DERIVE_SECONDS to allow more); the old package is kept",
            file=model_file, field="compilation")) from None
    if result.returncode != 0:
        output = (result.stderr or result.stdout).strip()
        detail = output.splitlines()[:3]
        if any(sign in output for sign in _IO_FAILURES):
            raise UsageError("the C compiler could not write its output "
                             f"({' / '.join(detail)}); the old package is kept", field="-o")
        raise CompileError(f"{model_file}: the C compiler rejected the generated code "
                           f"({' / '.join(detail)}): a bug of gradflow-codegen or of the "
                           "compiler, please report it with the model file; the old "
                           "package is kept")
    return True, ""


def _run_compiler(compiler: str, folder: Path, name: str, key: str, seconds: float):
    """One compiler run when every source is small; else one object per source (each at its
    own level) and a link. The completed process of the first failing step, or the last."""
    sources = c_sources(name)
    library = library_name(name, key)
    if all((folder / source).stat().st_size <= LARGE_SOURCE_BYTES for source in sources):
        return subprocess.run([compiler, *COMPILE_FLAGS, "-o", library, *sources, "-lm"],
                              cwd=folder, capture_output=True, text=True, timeout=seconds)
    deadline = time.monotonic() + seconds
    flags = [flag for flag in COMPILE_FLAGS if flag != "-shared"]
    objects = []
    for source in sources:
        level = LARGE_SOURCE_FLAG if (folder / source).stat().st_size > LARGE_SOURCE_BYTES \
            else flags[0]
        objects.append(source[:-2] + ".o")
        result = subprocess.run([compiler, level, *flags[1:], "-c", "-o", objects[-1], source],
                                cwd=folder, capture_output=True, text=True,
                                timeout=max(deadline - time.monotonic(), 0.1))
        if result.returncode != 0:
            return result
    result = subprocess.run([compiler, *COMPILE_FLAGS, "-o", library, *objects, "-lm"],
                            cwd=folder, capture_output=True, text=True,
                            timeout=max(deadline - time.monotonic(), 0.1))
    for item in objects:
        (folder / item).unlink(missing_ok=True)
    return result


#: What a compiler says when the disk, not the code, is at fault: the generation fails as
#: a write error naming -o (keeping the old package), not as a CompileError.
_IO_FAILURES = ("No space left on device", "Disk quota exceeded", "Input/output error",
                "Read-only file system", "File too large")


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(first: Path, second: Path) -> bool:
    """Swap two folders atomically (Linux renameat2); False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(first), _AT_FDCWD, os.fsencode(second),
                 _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(second))


def _install(scratch: Path, target: Path) -> None:
    """Put ``scratch`` in place of ``target`` under a lock; the old package ends in scratch."""
    lock_path = target.parent / f".{target.name}.lock"
    try:  # never through a planted symlink (it would create or lock the file it points to)
        descriptor = os.open(lock_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NOFOLLOW,
                             0o666)
    except OSError as error:
        raise UsageError(f"cannot use the lock file {lock_path} ({error.strerror}); remove "
                         "it if it is a symlink", field="-o") from None
    with os.fdopen(descriptor, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        _remove_stale(target)
        _refuse_foreign(target)
        if not target.exists():
            os.rename(scratch, target)
        elif not _exchange(scratch, target):
            # No atomic exchange here: move the old package aside first. A kill between the
            # two renames leaves it complete under .<name>.old-*, never half-written.
            aside = target.parent / f".{target.name}.old-{os.getpid()}"
            os.rename(target, aside)
            os.rename(scratch, target)
            shutil.rmtree(aside, ignore_errors=True)


def _remove_stale(target: Path) -> None:
    """Remove temporary folders left by killed runs (their process is gone)."""
    for leftover in target.parent.glob(f".{target.name}.tmp-*"):
        pid = leftover.name[len(f".{target.name}.tmp-"):].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(leftover, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
