"""Atomic output: every file gridstats writes goes through :func:`atomic_write`.

A reader (or a later run) sees either the earlier complete file or the new complete file, never a part of
one: the bytes go to a temporary name in the same directory (so the rename stays on one file system), are
flushed and fsynced, and the temporary file is then renamed over the target. A failure at any point
removes the temporary file and leaves the target as it was.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

__all__ = ["GridstatsOutputError", "atomic_write", "write_bytes", "output_error"]

# EDQUOT (quota exceeded) is a full disk as far as the user is concerned; not every platform defines it.
_NO_SPACE = {errno.ENOSPC} | ({errno.EDQUOT} if hasattr(errno, "EDQUOT") else set())


# Looked up at each write, so that a test can give the writers a full disk where no tmpfs can be mounted.
_fdopen = os.fdopen


class GridstatsOutputError(OSError):
    """An output could not be written (disk full, unwritable folder): a runtime failure, not bad input."""


def _size(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1000
    raise AssertionError("unreachable")


def _free_space(folder: Path) -> str:
    try:
        return f"{_size(shutil.disk_usage(folder).free)} free"
    except OSError:
        return "free space unknown"


def output_error(exc: OSError, path: str | os.PathLike[str], *, action: str = "write") -> GridstatsOutputError:
    """Turn the OSError of a failed write of ``path`` into one line that says what to do.

    Parameters
    ----------
    exc : OSError
        The error raised while creating, writing, syncing or renaming the file.
    path : str or Path
        The output that was being written.
    action : str, keyword-only
        What failed, for the message ("write", "create the directory").

    Returns
    -------
    error : GridstatsOutputError
        With the same ``errno``; the CLI prints its message and exits with status 1.
    """
    path = Path(path)
    folder = path.parent
    code = getattr(exc, "errno", None)
    if code in _NO_SPACE:
        msg = (f"could not {action} {path}: expected room for it, got a full disk ({_free_space(folder)} in "
               f"{folder}); free some space there or write to another disk")  # fmt: skip
    elif code in (errno.EACCES, errno.EPERM):
        msg = (f"could not {action} {path}: expected a writable folder, got permission denied in {folder}; "
               "choose another output folder or fix its permissions")  # fmt: skip
    elif code == errno.EROFS:
        msg = f"could not {action} {path}: expected a writable folder, got a read-only file system; write elsewhere"
    elif code == errno.EISDIR:
        msg = f"could not {action} {path}: expected a file name, got an existing directory there; choose another name"
    else:
        reason = exc.strerror or str(exc) or type(exc).__name__
        msg = f"could not {action} {path}: {reason} ({_free_space(folder)} in {folder}); check the disk and retry"
    # One argument and no filename: str(err) is then the message alone, without "[Errno 28] ...: path".
    err = GridstatsOutputError(msg)
    err.errno = code
    return err


def _fsync_dir(folder: Path) -> None:
    # Makes the rename itself durable. Not every platform or file system can open a directory for this
    # (Windows, some network mounts): the file's own contents are already synced, so skip quietly.
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """Open a temporary file beside ``path`` for writing bytes; on success it replaces ``path``.

    Parameters
    ----------
    path : str or Path
        The output. Its directory must exist.

    Yields
    ------
    file : binary file object
        Write the whole content to it. On leaving the block it is flushed, fsynced and renamed to
        ``path``; an exception in the block (a full disk, Ctrl-C) removes it and leaves ``path`` untouched.

    Raises
    ------
    GridstatsOutputError
        For any OSError while creating, writing, syncing or renaming (message from :func:`output_error`).
    """
    path = Path(path)
    # pid and a random token: two processes (or threads) writing the same output never share a temporary file.
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
    try:
        # 0o666 filtered by the umask, as for any new file (tempfile.mkstemp would leave 0o600).
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    except OSError as exc:
        raise output_error(exc, path) from None
    try:
        with _fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError) and not isinstance(exc, GridstatsOutputError):
            raise output_error(exc, path) from None
        raise
    _fsync_dir(path.parent)


def write_bytes(data: bytes | memoryview, path: str | os.PathLike[str]) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`); return ``path`` as a Path."""
    path = Path(path)
    with atomic_write(path) as f:
        f.write(data)
    return path
