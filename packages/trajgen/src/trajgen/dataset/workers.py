"""Worker processes that make shards in parallel, and never outlive the run or leave a temporary file behind.

The pool is a :class:`~concurrent.futures.ProcessPoolExecutor` on the spawn context (pybullet clients must not
be forked). Progress is a shared counter (an ``mp.Value`` handed over by the pool's initializer) rather than a
Manager queue, whose server process survived a killed parent. Each worker

- ignores SIGINT: Ctrl-C reaches the whole process group, and the parent decides and stops the workers;
- turns SIGTERM into :class:`~trajgen.errors.Interrupted` while it makes a shard, so that the ``finally`` of the
  atomic writes removes the temporary files, then exits; an idle worker exits at once;
- notices a parent that died without stopping it (SIGKILL, a crash): on Linux the kernel sends it SIGTERM
  (``PR_SET_PDEATHSIG``), and everywhere a watchdog thread polls ``os.getppid()`` twice a second and sends
  SIGTERM to the worker's main thread; if the main thread does not exit within :data:`GRACE_S`, the watchdog
  removes the worker's temporary files itself and ends the process.

The parent, on any error or interruption, sends SIGTERM to every worker, waits :data:`GRACE_S`, kills the ones
left and removes whatever temporary files of theirs remain.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import trajgen.dataset.atomic as atomic
from trajgen.errors import Interrupted, WorkerError

if TYPE_CHECKING:
    from multiprocessing.sharedctypes import Synchronized

R = TypeVar("R")

GRACE_S = 5.0  # how long a stopped worker may take to remove its temporary files and exit
POLL_S = 0.5  # how often a worker checks that its parent is alive
PR_SET_PDEATHSIG = 1

_parent_pid: int | None = None
_progress: Synchronized[int] | None = None  # the shared count of finished trajectories, set in each worker
_in_task = False


def _on_sigterm(signum: int, frame: object) -> None:
    # once only: a dead parent sends two (PR_SET_PDEATHSIG and the watchdog), and a second Interrupted raised inside
    # the first one's finally blocks left a shard lock behind (seen under load); the watchdog's os._exit after
    # GRACE_S still ends a worker whose clean-up hangs
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if _in_task:
        raise Interrupted(signum)  # unwinds through the atomic writes, which remove their temporary files
    os._exit(128 + signum)


def _watch_parent(main_ident: int) -> None:
    while os.getppid() == _parent_pid:
        time.sleep(POLL_S)
    # to the main thread, so that a blocking call it is in returns (EINTR) and the handler runs
    signal.pthread_kill(main_ident, signal.SIGTERM)
    time.sleep(GRACE_S)
    for tmp in list(atomic.ACTIVE_TEMPS):  # the main thread is stuck: clean up for it
        try:
            tmp.unlink()
        except OSError:
            pass
    os._exit(128 + signal.SIGTERM)


def _init_worker(parent_pid: int, progress: Synchronized[int]) -> None:
    global _parent_pid, _progress
    _parent_pid, _progress = parent_pid, progress
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # no libc prctl: the watchdog alone notices
            pass
    if os.getppid() != parent_pid:  # the parent died before PR_SET_PDEATHSIG was set
        os._exit(128 + signal.SIGTERM)
    watchdog = threading.Thread(target=_watch_parent, args=(threading.main_thread().ident,), daemon=True)
    # block the signals in the watchdog so that the kernel delivers them to the main thread, which handles them
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGINT})
    try:
        watchdog.start()
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM, signal.SIGINT})


def _tick(k: int) -> None:
    progress = _progress
    if progress is None:  # not in a worker: nobody counts
        return
    lock = progress.get_lock()
    if lock.acquire(timeout=1.0):  # never hang on a lock a killed worker held: progress is only a display
        try:
            progress.get_obj().value += k
        finally:
            lock.release()


def _run(fn: Callable[..., R], args: tuple[Any, ...]) -> R:
    global _in_task
    try:
        _in_task = True  # inside the try: a SIGTERM right after it must still end in os._exit below
        return fn(*args, progress=_tick)
    except Interrupted as exc:
        os._exit(exc.exit_code)  # every finally on the way has run; do not go back for another task
    finally:
        _in_task = False


def _temps_of(pids: list[int], folders: list[Path]) -> list[Path]:
    return [p for folder in folders if folder.is_dir() for pid in pids for p in folder.glob(f".*.tmp-{pid}")]


def stop_workers(pool: ProcessPoolExecutor, folders: list[Path]) -> None:
    """SIGTERM every worker of ``pool``, kill those left after :data:`GRACE_S`, remove their temporary files."""
    procs = list((pool._processes or {}).values())  # private, but the executor offers no other handle on them
    for p in procs:
        if p.is_alive() and p.pid is not None:  # a live process has a pid
            try:
                os.kill(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + GRACE_S
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        if p.is_alive():
            p.kill()
            p.join(1.0)
    for tmp in _temps_of([p.pid for p in procs if p.pid is not None], folders):
        tmp.unlink(missing_ok=True)
    pool.shutdown(wait=True, cancel_futures=True)


def run_parallel(
    fn: Callable[..., R],
    tasks: list[tuple[Any, ...]],
    *,
    workers: int,
    folders: list[Path],
    on_result: Callable[[tuple[Any, ...], R], None],
    on_progress: Callable[[int], None] | None = None,
) -> None:
    """Call ``fn(*task, progress=tick)`` for every task in ``workers`` spawned processes.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled); ``tick(k)`` reports k more finished trajectories.
    folders : list of Path
        Where the workers write, for removing the temporary files of workers that had to be killed.
    on_result : callable
        ``on_result(task, result)``, in this process, as each task finishes.
    on_progress : callable, optional
        ``on_progress(done)`` with the trajectories finished so far, about four times a second.

    Raises
    ------
    WorkerError
        A worker process died; the other workers are stopped.
    Exception
        The first exception a task raised, after the other workers are stopped.
    """
    ctx = mp.get_context("spawn")
    progress = ctx.Value("q", 0)
    pool = ProcessPoolExecutor(
        min(workers, len(tasks)), mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(), progress)
    )
    try:
        pending = {pool.submit(_run, fn, task): task for task in tasks}
        while pending:
            finished, _ = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            for f in finished:
                task = pending.pop(f)
                try:
                    result = f.result()
                except BrokenProcessPool:  # which worker, and so which shard, the executor does not say
                    raise WorkerError(
                        "a worker process died (killed by a signal, out of memory, or crashed); "
                        "rerun the same command to resume"
                    ) from None
                on_result(task, result)
            if on_progress:
                on_progress(progress.get_obj().value)
    except BaseException:
        stop_workers(pool, folders)
        raise
    pool.shutdown(wait=True)
