"""Emit stage: CasADi functions -> the generated package on disk.

The only stage that touches the disk. The package is rendered (``render``) and compiled
(``compiler``) in a private temporary folder next to the target and then swapped in
atomically (``renameat2`` with ``RENAME_EXCHANGE`` where the kernel has it), under a lock,
so that a failure, a kill or a concurrent run never leaves a half-written package where a
finished one was. A package whose build key and manifest match is reused (``cache``).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ..budget import stage
from ..derivation.derive import Derivation
from ..errors import UsageError
from .cache import build_key, package_is_current, write_manifest
from .compiler import compile_library
from .files import HASH_FILE, library_name
from .functions import Functions
from .render import render_sources
from .trust import foreign, seal


@dataclass(frozen=True)
class EmitResult:
    """What :func:`emit_package` made (or found already made)."""

    path: Path
    files: tuple[str, ...]
    cached: bool
    compiled: bool
    seconds: float
    note: str = ""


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
    """Write, compile and atomically install OUTDIR/<name>/ (an unchanged one is reused).

    Parameters
    ----------
    derivation : Derivation
    functions : Functions
        What :func:`~gradflow_codegen.codegen.functions.build_functions` made of it.
    outdir : str or PathLike
        The folder that gets ``<name>/``.

    Returns
    -------
    EmitResult
        ``path`` (the package's folder), whether it was reused, and timings.

    Raises
    ------
    UsageError
        An output folder that cannot be used (a link, a foreign or another user's package).
    CompileError
        The C compiler failed (its first error line is in the message).
    """
    start = time.perf_counter()
    model = derivation.model
    outdir = Path(outdir)
    target = outdir / model.name
    key = build_key(model.hash)
    reused = reused_package(model, outdir, key)
    if reused is not None:
        return reused
    with stage("the C code"):
        sources = render_sources(derivation, functions, key)
    created = not os.path.lexists(outdir)  # removed again if this build fails
    with _disk_errors(model.file, outdir):
        _prepare_outdir(outdir)
        _refuse_foreign(target)
        scratch = Path(tempfile.mkdtemp(prefix=f".{model.name}.tmp-{os.getpid()}-", dir=outdir))
        # mkdtemp makes it 0700 whatever the umask; never writable by group or others
        os.chmod(scratch, 0o755 & ~_umask())
    try:
        with _disk_errors(model.file, outdir):
            for relative, content in sources.items():
                path = scratch / relative
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(content)
            compiled, note = compile_library(scratch, model.name, key, model.file)
            seal(scratch)
            write_manifest(scratch)
            seal(scratch)
            _install(scratch, target)
    except BaseException:  # a failed or killed build leaves OUTDIR as it was
        shutil.rmtree(scratch, ignore_errors=True)
        if created:
            _remove_if_empty(outdir)
        raise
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


def _remove_if_empty(folder: Path) -> None:
    """Remove a folder this build created, if nothing else was put in it meanwhile (its lock
    file is this build's)."""
    try:
        for leftover in folder.glob(".*.lock"):
            leftover.unlink()
        folder.rmdir()
    except OSError:
        pass  # another run's files are in it: it stays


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
    reason = foreign(target) if target.exists() else None
    if reason is not None:  # not this user's: neither loaded nor replaced
        raise UsageError(f"{target} is not this user's own package ({reason}); move it away "
                         "or choose another -o", field="-o")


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
