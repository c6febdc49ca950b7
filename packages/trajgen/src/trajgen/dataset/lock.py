"""Locks that keep two writers of one dataset folder from interleaving (``fcntl.flock``, released by the kernel
when the holder dies, however it dies).

Three kinds, all advisory (readers take none: the manifest is written last and every file is replaced
atomically):

``DIR/.trajgen.lock`` — the folder lock, held for a whole command. Exclusive for the commands that own the
    whole dataset (``generate`` without ``--shard-range``, ``manifest``, ``card``); shared for ``generate
    --shard-range`` jobs, which may run side by side into one folder (cluster array jobs) but never beside an
    exclusive holder. Taken without waiting: a second writer fails at once, naming the holder recorded in the
    file (pid, host, start time, command).
``DIR/.trajgen.meta.lock`` — held briefly, waiting for it, around the steps that touch files shared by all
    jobs: checking the folder and saving ``_shards/config.json``, and writing the card and the manifest.
``DIR/_shards/.NAME.lock`` — held while shard NAME is made, written and receipted, so that two jobs with
    overlapping ranges never make the same shard at once; the second one leaves that shard to the first.

The meta and shard lock files are removed on release; a process that locked a file which was meanwhile removed
(or replaced) notices by its inode and locks again. The folder lock file stays (a shared holder cannot remove
it safely), emptied by its last holder; shared holders append their records, and a refused writer names the
live ones (on this host, records of dead processes are skipped). flock over NFS works only where the client and server support it (Linux
clients emulate it with byte-range locks since 2.6.12; mounts with ``nolock`` or ``local_lock`` make it local
to one host), which is the caveat of running ``--shard-range`` jobs on several hosts into one NFS folder.
"""

from __future__ import annotations

import datetime as _dt
import errno
import fcntl
import json
import os
import shlex
import socket
import sys
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path

from trajgen.errors import InputError, LockHeldError

FOLDER_LOCK = ".trajgen.lock"
META_LOCK = ".trajgen.meta.lock"
_READ_ONLY_ERRNOS = (errno.EACCES, errno.EROFS, errno.EPERM)
_HELD: dict[str, list] = {}  # lock file path -> [mode, depth]: this process's folder locks, so that they nest


def _command() -> str:
    return ("trajgen " + shlex.join(sys.argv[1:]))[:300]


def holder_record(mode: str, command: str | None = None) -> dict:
    """What a holder writes into a lock file: enough for the one-line message of a refused writer."""
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "mode": mode,
        "since": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "command": command or _command(),
    }


def _alive(record: dict) -> bool:
    """False only for a holder on this host whose process is gone (other hosts cannot be checked)."""
    if record.get("host") != socket.gethostname() or not isinstance(record.get("pid"), int):
        return True
    try:
        os.kill(record["pid"], 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: alive, someone else's
        return True
    return True


def read_holders(path: Path) -> list[dict]:
    """The live holders recorded in the lock file ``path``, oldest first (unreadable lines are skipped)."""
    try:
        text = Path(path).read_bytes().decode("utf-8", "replace")
    except OSError:
        return []
    records = []
    for line in text.splitlines():
        try:
            r = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(r, dict) and _alive(r):
            records.append(r)
    return records


def describe_holders(records: list[dict]) -> str:
    """``pid 12 on host since T (command)``, or a count and the latest one for several shared holders."""
    if not records:
        return "another process (which did not record itself yet)"
    r = records[-1]
    one = f"pid {r.get('pid')} on {r.get('host')} since {r.get('since')} ({r.get('command')})"
    return one if len(records) == 1 else f"{len(records)} processes, the latest pid {one[4:]}"


def _open_locked(path: Path, op: int, *, create: bool = True) -> int | None:
    """Open and flock ``path``; None if ``op`` has LOCK_NB and the lock is taken. Retries if the file was
    removed or replaced between open and flock (its holder released and removed it)."""
    while True:
        fd = os.open(path, (os.O_RDWR | os.O_CREAT | os.O_APPEND if create else os.O_RDONLY) | os.O_CLOEXEC, 0o666)
        try:
            fcntl.flock(fd, op)
        except BlockingIOError:
            os.close(fd)
            return None
        except BaseException:
            os.close(fd)
            raise
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)


def _record(fd: int, mode: str, command: str | None, *, truncate: bool) -> None:
    if truncate:
        os.ftruncate(fd, 0)
    try:
        os.write(fd, (json.dumps(holder_record(mode, command)) + "\n").encode())
    except OSError:  # a full disk must not stop the run here: the record only improves a refusal's message
        pass


@contextmanager
def folder_lock(folder: Path, *, shared: bool = False, command: str | None = None) -> Iterator[None]:
    """Hold the folder lock of ``folder`` (which must exist) for the ``with`` block.

    Parameters
    ----------
    shared : bool
        Shared (``generate --shard-range`` jobs) instead of exclusive (everything else that writes).
    command : str, optional
        Recorded for the message of a refused writer; default: this process's command line.

    Raises
    ------
    LockHeldError
        At once, without waiting, if another process holds the lock in a conflicting mode.

    Notes
    -----
    Nested calls in one process reuse the outer lock (an exclusive one covers a shared request). In a folder
    this process may not write (read-only file system, no permission) the lock is taken shared on the existing
    lock file, opened read-only, or not at all if there is none: no other writer can write there either, and
    every write the command then attempts fails on its own.
    """
    path = Path(folder) / FOLDER_LOCK
    key = os.path.realpath(path)
    mode = "shared" if shared else "exclusive"
    if key in _HELD:
        held = _HELD[key]
        if held[0] == "shared" and not shared:
            raise RuntimeError(f"{path}: cannot upgrade this process's shared lock to an exclusive one")
        held[1] += 1
        try:
            yield
        finally:
            held[1] -= 1
        return
    op = (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB
    existed = path.exists()
    try:
        fd = _open_locked(path, op)
        writable = True
    except OSError as exc:
        if exc.errno not in _READ_ONLY_ERRNOS:
            raise
        writable = False
        try:  # a read-only descriptor can hold a shared flock everywhere, an exclusive one not on NFS
            fd = _open_locked(path, fcntl.LOCK_SH | fcntl.LOCK_NB, create=False)
        except FileNotFoundError:
            fd = -1  # nothing to lock: nobody can have created the lock file in this folder either
    if fd is None:
        raise LockHeldError(
            f"{folder} is being written by {describe_holders(read_holders(path))}; "
            "wait for it to finish, or choose another --out"
        )
    if writable:
        _record(fd, mode, command, truncate=not shared)
    _HELD[key] = [mode, 1]
    try:
        yield
    except InputError:
        if writable and not existed and not shared:
            # the folder was refused (it holds something else): leave it as it was found
            path.unlink(missing_ok=True)
        raise
    finally:
        del _HELD[key]
        if fd >= 0:
            if writable:  # the last holder clears the records, so that the file names only live holders
                try:
                    if shared:  # only if no other shard-range job holds it still
                        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    os.ftruncate(fd, 0)
                except OSError:
                    pass
            os.close(fd)  # releases the flock


@contextmanager
def file_lock(path: Path, *, wait: bool) -> Iterator[bool | None]:
    """Hold an exclusive lock on the file ``path``, created for it and removed on release.

    Yields
    ------
    True while held; False (``wait=False`` only) if another process holds it; None if the folder cannot be
    written (read-only), when there is nothing to protect.
    """
    path = Path(path)
    op = fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = _open_locked(path, op)
    except OSError as exc:
        if exc.errno not in _READ_ONLY_ERRNOS:
            raise
        yield None
        return
    if fd is None:
        yield False
        return
    try:
        _record(fd, "exclusive", None, truncate=True)  # inside: an interruption here must remove the file too
        yield True
    finally:
        try:
            path.unlink()  # still holding it: a waiter on this inode notices the removal and locks again
        except OSError:
            pass
        os.close(fd)


def is_locked(path: Path) -> bool:
    """Whether another process holds the (meta or shard) lock file ``path`` now; a stale file is not a lock."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def meta_lock(folder: Path) -> AbstractContextManager[bool | None]:
    """The brief lock around the steps that write files shared by all jobs of ``folder`` (waits for it)."""
    return file_lock(Path(folder) / META_LOCK, wait=True)
