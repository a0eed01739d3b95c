"""Compiling a package's C: the compiler ($CC, cc or gcc), its identity for the build key,
the flags, and what a failure means (a disk error names -o; code the compiler rejects is a
CompileError: a bug, not bad input)."""

from __future__ import annotations

import functools
import os
import platform
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path

from ..budget import compile_seconds, stage
from ..errors import BudgetExceeded, CompileError, ModelError, UsageError
from .files import c_sources, library_name

#: The library exports only what is declared for export (GRADFLOW_EXPORT, CasADi's
#: functions): the law's toolkit and CasADi's helpers stay inside it.
COMPILE_FLAGS = ("-O3", "-fPIC", "-shared", "-std=c99", "-pthread", "-fvisibility=hidden")
#: C files larger than this (big obstacle maps) are compiled at ``-O1``: their straight-line
#: arithmetic gains little from -O2/-O3, whose time and memory grow faster than the file
#: (1,000 disks: 24 s and 1.1 GB per file at -O2, 11 s and 0.5 GB at -O1).
LARGE_SOURCE_BYTES = 256 * 1024
LARGE_SOURCE_FLAG = "-O1"


@functools.lru_cache(maxsize=8)
def vector_math_flags(compiler: str | None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(compile flags, link flags) of the lane kernel's vector sin and cos: glibc's libmvec
    on an x86-64 host whose compiler finds libmvec.so (``-print-file-name``), else none
    (libm lane by lane). Which functions run is the CPU's choice at run time
    (runtime/c/gradflow_lanes.c). A compiler that does not answer within 5 s is killed with
    its children and counts as none."""
    if compiler is None or platform.machine() not in ("x86_64", "AMD64"):
        return (), ()
    command = [compiler, "-print-file-name=libmvec.so"]
    try:
        found = _finished(command, _started(command, Path.cwd()),
                          time.monotonic() + 5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return (), ()
    if os.path.isabs(found) and os.path.exists(found):
        return ("-DGRADFLOW_MVEC",), ("-lmvec",)
    return (), ()


def find_compiler() -> str | None:
    """The C compiler: $CC if set (and found), else cc or gcc on the PATH."""
    chosen = os.environ.get("CC")
    if chosen:
        return shutil.which(chosen)
    return shutil.which("cc") or shutil.which("gcc")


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


def compile_library(folder: Path, name: str, key: str, model_file: str) -> tuple[bool, str]:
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
    """One object per source, compiled side by side (each at its own level: -O1 for large
    ones), then a link. The completed process of the first failing step, or of the link.
    Each compiler runs in its own process group, killed whole when time runs out or a step
    fails (a compiler driver's children, cc1 and as, would run on)."""
    deadline = time.monotonic() + seconds
    vector_compile, vector_link = vector_math_flags(compiler)
    flags = [flag for flag in COMPILE_FLAGS if flag != "-shared"] + list(vector_compile)
    objects, running = [], []
    try:
        for source in c_sources(name):
            level = LARGE_SOURCE_FLAG if unit_bytes(folder, source) > LARGE_SOURCE_BYTES \
                else flags[0]
            objects.append(source[:-2] + ".o")
            command = [compiler, level, *flags[1:], "-c", "-o", objects[-1], source]
            running.append((command, _started(command, folder)))
        for command, process in running:
            result = _finished(command, process, deadline)
            if result.returncode != 0:
                return result
        link = [compiler, *COMPILE_FLAGS, "-o", library_name(name, key), *objects,
                *vector_link, "-lm"]
        running.append((link, _started(link, folder)))
        return _finished(link, running[-1][1], deadline)
    finally:
        for _, process in running:
            if process.poll() is None:
                _kill_group(process)
        for item in objects:
            (folder / item).unlink(missing_ok=True)


_LOCAL_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.MULTILINE)


def unit_bytes(folder: Path, source: str) -> int:
    """The size of a translation unit: the source and every file of the package it
    includes with quotes, each counted once (``<name>.c`` is a few lines that include the
    controller, which holds the model's functions: its size is the controller's)."""
    seen, pending, total = set(), [source], 0
    while pending:
        name = pending.pop()
        path = folder / name
        if name in seen or not path.is_file():
            continue  # (a system or compiler header: not the package's code)
        seen.add(name)
        total += path.stat().st_size
        pending.extend(_LOCAL_INCLUDE.findall(path.read_text(encoding="utf-8", errors="replace")))
    return total


def _started(command: list, folder: Path) -> subprocess.Popen:
    return subprocess.Popen(command, cwd=folder, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)


def _finished(command: list, process: subprocess.Popen, deadline: float):
    """The completed process; TimeoutExpired (its group killed) past the deadline."""
    try:
        stdout, stderr = process.communicate(timeout=max(deadline - time.monotonic(), 0.1))
    except subprocess.TimeoutExpired:
        _kill_group(process)
        raise
    return subprocess.CompletedProcess(command, process.returncode, stdout, stderr)


def _kill_group(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    process.communicate()


#: What a compiler says when the disk, not the code, is at fault: the generation fails as
#: a write error naming -o (keeping the old package), not as a CompileError.
_IO_FAILURES = ("No space left on device", "Disk quota exceeded", "Input/output error",
                "Read-only file system", "File too large")
