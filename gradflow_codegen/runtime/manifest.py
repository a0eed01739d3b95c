"""A package's manifest, ``manifest.sha256``: one line per file, its SHA-256 and its path
relative to the package (two spaces between). The generator writes it; the generator
checks a package against it before reusing or importing it, and the runtime checks the
compiled library against it before loading it."""

from __future__ import annotations

import hashlib
from pathlib import Path

#: The manifest's file name in a package.
MANIFEST_FILE = "manifest.sha256"
#: The largest manifest read (a package lists a few dozen files).
MAX_MANIFEST_BYTES = 2 ** 20


def read_capped(path: Path, limit: int) -> bytes:
    """A regular file's bytes, at most ``limit`` of them (ValueError beyond: a planted
    /dev/zero or a huge file is never read whole; OSError for anything but a file)."""
    if path.is_symlink() or not path.is_file():
        raise OSError(f"{path} is not a regular file")
    with path.open("rb") as handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{path} is larger than {limit} bytes")
    return data


def file_digest(path: Path) -> str:
    """SHA-256 of a file, read in blocks (a package's library or C file may be large)."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(2 ** 20), b""):
            digest.update(block)
    return digest.hexdigest()


def listed_digests(folder: Path) -> dict[str, str]:
    """What the package's manifest lists: relative path -> digest (OSError or ValueError
    when there is no readable manifest)."""
    lines = read_capped(folder / MANIFEST_FILE, MAX_MANIFEST_BYTES).decode().splitlines()
    return dict(reversed(line.split("  ", 1)) for line in lines)
