"""Write files completely or not at all.

A missing folder of the target is created first (as ``mkdir -p`` would). The content goes
to a temporary file beside the target, which is flushed to the disk
(``fsync``) and renamed into place; the directory is then flushed too, so that after a
crash the target holds either its old content or the new one, never a part. The
temporary file is created with the permissions a plain ``open()`` would give (the
process's umask applies, as the kernel applies it; the umask itself is never changed),
and an existing target keeps its permissions.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
from collections.abc import Callable
from typing import IO

__all__ = ["atomic_write_text", "atomic_write", "make_parent"]


def make_parent(path: str | os.PathLike[str]) -> None:
    """Create the folder that will hold ``path``, and its missing parents (``mkdir -p``).

    Parameters
    ----------
    path : path-like
        A file to be written.

    Raises
    ------
    NotADirectoryError
        If a part of the folder's path is a file (naming it).
    """
    directory = os.path.dirname(os.path.abspath(os.fspath(path)))
    try:
        os.makedirs(directory, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        # "a/b: not a folder" rather than "File exists": some part of the path is a file.
        blocked = directory
        while os.path.dirname(blocked) != blocked and not os.path.isfile(blocked):
            blocked = os.path.dirname(blocked)
        raise NotADirectoryError(
            errno.ENOTDIR, "is a file, not a folder; cannot write into it", blocked
        ) from None


def _create_beside(path: str) -> tuple[int, str]:
    """A new, empty file in the target's folder (created if missing): (descriptor, path)."""
    make_parent(path)
    directory, name = os.path.split(os.path.abspath(path))
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = os.path.join(directory, f".tmp-{secrets.token_hex(6)}-{name}")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"{path}: could not create a temporary file beside it")


def _fsync_directory(directory: str) -> None:
    """Flush a folder's entries (the rename) to the disk, where the system allows it."""
    flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)
    try:
        fd = os.open(directory, flags)
    except OSError:  # e.g. Windows: folders cannot be opened
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems refuse fsync on a folder
        pass
    finally:
        os.close(fd)


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[str]], None]) -> None:
    """Call ``write(fh)`` on a temporary file beside ``path`` and rename it into place.

    A failure part-way leaves no file at ``path`` (and any earlier file untouched). The
    folders of ``path`` that do not exist are created.

    Parameters
    ----------
    path : path-like
        The file to write.
    write : callable
        Called with the open text file (UTF-8); writes the content.
    """
    path = os.fspath(path)
    fd, tmp = _create_beside(path)
    try:
        with contextlib.suppress(FileNotFoundError):
            os.chmod(tmp, stat.S_IMODE(os.stat(path).st_mode))  # keep the target's mode
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_directory(os.path.dirname(os.path.abspath(path)))


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8).

    Parameters
    ----------
    path : path-like
        The file to write.
    text : str
        Its whole content.
    """
    atomic_write(path, lambda fh: fh.write(text))
