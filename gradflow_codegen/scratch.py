"""Temporary files beside an output, renamed over it when complete: created exclusively
under a name nobody can guess (a link planted at a predictable name was written through),
with the permissions a plain new file gets (0666 less the umask)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def scratch_file(target: Path) -> Path:
    """A new, empty, exclusively created file in ``target``'s folder, for its contents."""
    target = Path(target)
    descriptor, name = tempfile.mkstemp(prefix=f".{target.name}.tmp-{os.getpid()}-",
                                        suffix=target.suffix, dir=target.parent)
    try:
        os.fchmod(descriptor, 0o666 & ~_umask())
    finally:
        os.close(descriptor)
    return Path(name)


def replace_with(target: Path, data: bytes) -> None:
    """Write ``target`` by renaming a complete scratch file over it (a link at ``target`` is
    replaced, not followed)."""
    scratch = scratch_file(target)
    try:
        with open(scratch, "r+b") as file:  # the file just made: no O_CREAT, no link
            file.write(data)
        os.replace(scratch, target)
    except BaseException:
        scratch.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
