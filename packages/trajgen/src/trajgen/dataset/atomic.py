"""Atomic, durable file writes: every file trajgen writes goes through :func:`atomic_write`.

A file is written to a hidden temporary sibling ``.NAME.tmp-PID`` (same directory, so the rename cannot cross a
file system), flushed and fsynced, renamed over ``NAME`` with :func:`os.replace`, and the directory is fsynced so
that the rename itself survives a power cut. Readers therefore see the old file or the new one, never half of
one, and a killed writer leaves at most a hidden temporary file, which every reader ignores and the next writer
of the same file removes. A full disk becomes :class:`~trajgen.errors.NoSpaceError` with the free space named.
"""

from __future__ import annotations

import errno
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from trajgen.errors import DatasetError, NoSpaceError

NO_SPACE_ERRNOS = (errno.ENOSPC, errno.EDQUOT)
#: Free space kept beyond a large write's own size: file-system block rounding and metadata, the receipt and
#: the manifest that follow, and whatever other writers of the same disk add meanwhile.
SPACE_MARGIN_BYTES = 1 << 20
#: Temporary files this process is writing right now: what a worker whose parent died removes before it exits.
ACTIVE_TEMPS: set[Path] = set()


def temp_path(path: Path) -> Path:
    """The temporary sibling of ``path`` this process writes: ``.NAME.tmp-PID``."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def remove_stale_temps(path: Path) -> list[Path]:
    """Remove every ``.NAME.tmp-*`` left beside ``path`` by killed writers; return what was removed.

    Only call this while holding the lock that every writer of ``path`` holds, so that no live writer's
    temporary file is removed.
    """
    removed = []
    if path.parent.is_dir():
        for tmp in path.parent.glob(f".{path.name}.tmp-*"):
            try:
                tmp.unlink()
                removed.append(tmp)
            except OSError:  # gone already, or a read-only folder: a hidden leftover that every reader ignores
                pass
    return removed


def fsync_dir(folder: Path) -> None:
    """fsync a directory so that a rename in it is durable; a no-op where the OS or file system refuses."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # e.g. EINVAL on file systems that cannot sync a directory
        pass
    finally:
        os.close(fd)


def mount_point(path: Path) -> Path:
    """The mount point of the file system holding ``path`` (for messages)."""
    p = Path(os.path.abspath(path))
    while not p.exists():
        p = p.parent
    dev = p.stat().st_dev
    while p.parent != p and p.parent.stat().st_dev == dev:
        p = p.parent
    return p


def free_bytes(folder: Path) -> int:
    """Bytes an unprivileged process may still write to the file system of ``folder``."""
    st = os.statvfs(folder)
    return st.f_bavail * st.f_frsize


def no_space(path: Path, exc: OSError | None = None) -> NoSpaceError:
    """The one-line error for a full disk while writing ``path``."""
    folder = path.parent if path.parent.exists() else mount_point(path)
    try:
        free = f"{free_bytes(folder) / 1e6:.1f} MB free on {mount_point(folder)}"
    except OSError:
        free = "free space unknown"
    what = "disk quota exceeded" if exc is not None and exc.errno == errno.EDQUOT else "no space left on device"
    return NoSpaceError(f"{what} writing {path} ({free}); free space or choose another --out")


def ensure_free(path: Path, nbytes: int) -> None:
    """Raise :class:`NoSpaceError` before writing ``nbytes`` to ``path`` unless they fit with a margin.

    A check, not a reservation: another writer can still fill the disk, which :func:`atomic_write` then reports
    the same way. Its job is to fail before a library that handles a full disk badly is given the chance.
    """
    if free_bytes(path.parent) < nbytes + SPACE_MARGIN_BYTES:
        raise no_space(path)


@contextmanager
def atomic_write(path: Path, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary sibling of ``path`` for writing; on success make it ``path``, durably.

    Parameters
    ----------
    path : Path
        The file to (re)place. Its folder is created if needed.
    mode : str
        ``"wb"`` or ``"w"`` (text, UTF-8).

    Yields
    ------
    The open temporary file. On any exception, KeyboardInterrupt and SystemExit included, it is closed and
    removed and ``path`` is untouched; ENOSPC or EDQUOT become :class:`NoSpaceError`, a folder at ``path``
    :class:`~trajgen.errors.DatasetError`.
    """
    path = Path(path)
    if path.is_dir():  # os.replace would fail naming the temporary file
        raise DatasetError(f"expected a file, got {path} which is a folder; remove it and rerun")
    tmp = temp_path(path)
    done = False
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        encoding = None if "b" in mode else "utf-8"
        ACTIVE_TEMPS.add(tmp)
        with open(tmp, mode, encoding=encoding) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        done = True
        fsync_dir(path.parent)
    except OSError as exc:
        if exc.errno in NO_SPACE_ERRNOS:
            _remove(tmp)  # first, so that the message counts the space the temporary file held
            raise no_space(path, exc) from None
        if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):  # name the file, not its temporary sibling
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    finally:
        if not done:
            _remove(tmp)
        ACTIVE_TEMPS.discard(tmp)


def _remove(tmp: Path) -> None:
    try:
        tmp.unlink()
    except OSError:  # never there (open failed) or already gone: nothing to clean
        pass


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    with atomic_write(path, "wb") as f:
        f.write(data)


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically."""
    write_text(path, json_text(obj))


def json_text(obj: Any) -> str:
    """The JSON text trajgen writes for ``obj`` (indented, key order kept, a final newline)."""
    return json.dumps(obj, indent=2, sort_keys=False) + "\n"
