"""Files written whole or not at all: a temporary name in the same folder, fsync, rename, fsync of the folder.

Every file slgcm writes (checkpoints, activation exports, snapshots, evaluation tables and figures, every rewrite
of the metrics log; Lightning appends its rows, and a line cut by a kill is dropped on resume) goes through
:func:`atomic_path`, so a kill or a full disk in the middle of a write leaves the previous file
of that name intact and never a truncated one under the final name. The temporary name is in the destination
folder, never in ``$TMPDIR``: a rename is atomic only within one filesystem, and a move across filesystems (a run
folder on shared scratch, ``/tmp`` local, the usual cluster layout) is a copy that a kill cuts short.

A write that fails for lack of space raises :class:`~slgcm.errors.StorageError` with one line naming the
filesystem and its free space.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path

from slgcm.errors import StorageError

__all__ = ["atomic_path", "commit", "remove", "temp_name", "sweep_stale_temps", "check_free_space",
           "storage_error", "mount_point", "fsync_dir", "save_figure"]

#: errno values that mean "the filesystem is full" (space or quota)
FULL = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
_TMP = ".tmp-"


def _host_tag() -> str:
    """Eight hex digits of this host's name: a PID means nothing on another host sharing the folder."""
    return hashlib.sha1(socket.gethostname().encode()).hexdigest()[:8]


def temp_name(path: str | Path) -> Path:
    """``DIR/.NAME.tmp-PID-HOST``: the temporary sibling of ``path`` for this process on this host."""
    path = Path(path)
    return path.with_name(f".{path.name}{_TMP}{os.getpid()}-{_host_tag()}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def sweep_stale_temps(path: str | Path) -> list[Path]:
    """Remove temporaries of ``path`` left by killed processes of this host (``.NAME.tmp-PID-HOST`` whose PID is
    gone).

    A SIGKILL gives a writer no chance to clean up; the next writer of the same name does it. Temporaries of live
    processes (another writer at work) and of other hosts sharing the folder are left alone. Returns the paths
    removed.
    """
    path = Path(path)
    removed = []
    prefix = f".{path.name}{_TMP}"
    with contextlib.suppress(OSError):
        for p in path.parent.iterdir():
            if not p.name.startswith(prefix):
                continue
            pid, _, host = p.name[len(prefix):].split(".")[0].partition("-")  # .NAME.tmp-PID-HOST[.parts]
            if host == _host_tag() and pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
                remove(p)
                removed.append(p)
    return removed


def fsync_dir(folder: str | Path) -> None:
    """Flush a folder's entries (a rename is durable only once its folder is); a no-op where unsupported."""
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


def fsync_file(path: str | Path) -> None:
    """Flush a file's data to its disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _existing(path: str | Path) -> Path:
    """``path``, or its nearest parent that exists (a file about to be written)."""
    p = Path(path).resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def mount_point(path: str | Path) -> Path:
    """The mount point of the filesystem holding ``path`` (or its nearest existing parent)."""
    p = _existing(path)
    while not os.path.ismount(p) and p != p.parent:
        p = p.parent
    return p


def _free_bytes(path: str | Path) -> int | None:
    try:
        st = os.statvfs(_existing(path))
    except (OSError, AttributeError):
        return None
    return st.f_bavail * st.f_frsize


def storage_error(path: str | Path) -> StorageError:
    """The one-line error for a write to ``path`` (a file, or a folder when the file is not known) that ran out of
    space, naming the filesystem and its free space."""
    folder = Path(path) if Path(path).is_dir() else Path(path).parent
    free = _free_bytes(folder)
    room = f" ({free / 1e6:.1f} MB free)" if free is not None else ""
    target = f"in {path}" if Path(path).is_dir() else str(path)
    return StorageError(f"expected room to write {target}, got no space left on the filesystem at "
                        f"{mount_point(folder)}{room}; free space there or write to another disk, then rerun "
                        "(finished files are kept)")


def check_free_space(path: str | Path, n_bytes: float, *, margin: float = 1.05) -> None:
    """Refuse a write of about ``n_bytes`` into ``path``'s folder when its filesystem has less room.

    HDF5 (through h5py) can crash the process when the disk fills up under it, so large writes check first.

    Raises
    ------
    StorageError
    """
    free = _free_bytes(Path(path).parent)
    if free is not None and free < n_bytes * margin:
        need = f"{n_bytes / 1e6:.1f} MB"
        raise StorageError(f"expected {need} free to write {path}, got {free / 1e6:.1f} MB on the filesystem at "
                           f"{mount_point(Path(path).parent)}; free space there or write to another disk")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success flush it to disk and rename it to ``path``.

    On any exception (KeyboardInterrupt and SystemExit included) the temporary is removed and ``path`` is left as
    it was. An ``OSError`` from a full disk, in the body or in the flush, becomes a :class:`StorageError`.
    """
    path = Path(path)
    sweep_stale_temps(path)
    tmp = temp_name(path)
    try:
        yield tmp
        commit(tmp, path)
    except OSError as exc:
        remove(tmp)
        if exc.errno in FULL:
            raise storage_error(path) from None
        raise
    except BaseException:
        remove(tmp)
        raise


def commit(tmp: str | Path, path: str | Path) -> None:
    """Flush the finished temporary ``tmp`` to disk, rename it to ``path`` and flush their folder."""
    fsync_file(tmp)
    os.replace(tmp, path)
    fsync_dir(Path(path).parent)


def remove(path: str | Path) -> None:
    """Remove a temporary file or folder, if it is there."""
    path = Path(path)
    with contextlib.suppress(OSError):
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()


def save_figure(fig, path: str | Path, *, dpi: int = 100) -> Path:
    """Save a matplotlib figure atomically (format from the suffix of ``path``) and close it, also on failure."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path
