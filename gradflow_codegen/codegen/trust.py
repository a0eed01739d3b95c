"""What this user may load. A generated package runs code (its Python and its compiled
library), so it is reused or imported only when this user owns every entry in it, none is
a symbolic link, and no other user can write to any of it. Packages are written that way
(folders 0755 and files 0644, less the umask: never group- or world-writable) and the
per-user cache is private (0700); :func:`import_package` compiles the package's Python
from source, never from a ``__pycache__`` another process could have left there."""

from __future__ import annotations

import importlib.machinery
import os
import stat
from pathlib import Path

#: Permission bits that let others change a file or a folder's entries.
OTHERS_WRITE = stat.S_IWGRP | stat.S_IWOTH


def _problems(folder: Path):
    """(reason, foreign) for each entry this user must not load: foreign when the entry is a
    symbolic link or another user's (not this user's to replace either), else writable by
    its group or by others."""
    uid = os.getuid()
    if folder.is_symlink():
        yield f"{folder} is a symbolic link", True
        return
    for root, folders, files in os.walk(folder, followlinks=False):
        for entry in [root] + [os.path.join(root, name) for name in folders + files]:
            info = os.lstat(entry)
            if stat.S_ISLNK(info.st_mode):
                yield f"{entry} is a symbolic link", True
            elif info.st_uid != uid:
                yield f"{entry} belongs to another user (uid {info.st_uid})", True
            elif info.st_mode & OTHERS_WRITE:
                yield f"{entry} can be changed by its group or by other users", False


def untrusted(folder: Path) -> str | None:
    """Why this user must not load what ``folder`` holds, or None when it may: every entry
    owned by this user, none a symbolic link, none writable by its group or by others."""
    return next((reason for reason, _ in _problems(folder)), None)


def foreign(folder: Path) -> str | None:
    """Why ``folder`` is not this user's to replace (a symbolic link, or an entry of
    another user's), or None."""
    return next((reason for reason, is_foreign in _problems(folder) if is_foreign), None)


def seal(folder: Path) -> None:
    """Take group and world write away from ``folder`` and everything in it."""
    for root, folders, files in os.walk(folder, followlinks=False):
        for entry in [root] + [os.path.join(root, name) for name in folders + files]:
            mode = os.lstat(entry).st_mode
            if not stat.S_ISLNK(mode) and mode & OTHERS_WRITE:
                os.chmod(entry, stat.S_IMODE(mode) & ~OTHERS_WRITE)


def private_folder(folder: Path) -> str | None:
    """Why ``folder`` cannot serve as this user's private cache, or None: it must be this
    user's own folder, not a symbolic link, and closed to everyone else (no group or other
    permission at all)."""
    if folder.is_symlink():
        return f"{folder} is a symbolic link"
    info = folder.stat()
    if info.st_uid != os.getuid():
        return f"{folder} belongs to another user (uid {info.st_uid})"
    if info.st_mode & 0o077:
        return f"{folder} is open to other users (mode {stat.S_IMODE(info.st_mode):04o}; " \
               "chmod 700 it)"
    return None


class SourceLoader(importlib.machinery.SourceFileLoader):
    """Compiles a module from its source every time: never reads ``__pycache__`` (a planted
    ``.pyc`` would run instead of the verified source) and never writes it."""

    def get_code(self, fullname):
        path = self.get_filename(fullname)
        return self.source_to_code(self.get_data(path), path)


def source_finder(folder: Path) -> importlib.machinery.FileFinder:
    """A finder of ``.py`` modules and packages in ``folder`` that loads them from source."""
    return importlib.machinery.FileFinder(str(folder), (SourceLoader, [".py"]))
